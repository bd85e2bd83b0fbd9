// Synthetic calibration views for tests/calib: target poses that fill the image from varied
// angles, and detections made by projecting the target's object points with a known camera
// plus Gaussian pixel noise. Geometry (poses) and noise are drawn from separate generators so
// that a noise change does not move the poses.
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "calib/detect.h"
#include "calib/pose.h"
#include "calib/target.h"
#include "camera/camera.h"
#include "core/random.h"

namespace tracemet::test {

struct ViewGeometry {
  int num_views = 12;
  double min_tilt_rad = 0.17;  // angle between the target normal and the optical axis
  double max_tilt_rad = 0.70;
  double max_roll_rad = 0.5;  // rotation about the target normal
  // The target spans about `fill` of the image width at the nominal distance.
  double fill = 0.55;
  double min_distance_factor = 0.8;  // distances in [min, max] x nominal
  double max_distance_factor = 1.3;
  double margin_px = 10;  // every point at least this far inside the image
  // Degenerate sets: every view has the same rotation (tilt = min_tilt_rad about a fixed
  // in-plane axis, no roll); only the position varies.
  bool same_orientation = false;
};

inline Eigen::Vector3d target_centre(const Target& target) {
  const auto pts = object_points(target);
  Eigen::Vector3d lo = pts.front(), hi = pts.front();
  for (const auto& p : pts) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  return 0.5 * (lo + hi);
}

inline double target_extent_mm(const Target& target) {
  const auto pts = object_points(target);
  Eigen::Vector3d lo = pts.front(), hi = pts.front();
  for (const auto& p : pts) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  return (hi - lo).head<2>().maxCoeff();
}

// Poses cam_from_target with every target point projecting inside the image.
inline std::vector<AngleAxisPose> random_poses(const Camera& camera, const Target& target,
                                               const ViewGeometry& g, Rng& rng) {
  const auto pts = object_points(target);
  const Eigen::Vector3d centre = target_centre(target);
  const double f = camera.params[0];
  const double nominal_z = f * target_extent_mm(target) / (g.fill * camera.width);
  std::vector<AngleAxisPose> poses;
  for (int attempt = 0; static_cast<int>(poses.size()) < g.num_views; ++attempt) {
    if (attempt > 100000) throw std::runtime_error("random_poses: cannot place the target");
    double tilt = g.min_tilt_rad + (g.max_tilt_rad - g.min_tilt_rad) * rng.uniform();
    double phi = 2 * M_PI * rng.uniform();
    double roll = g.max_roll_rad * (2 * rng.uniform() - 1);
    if (g.same_orientation) {
      tilt = g.min_tilt_rad;
      phi = 0.7;
      roll = 0;
    }
    const Eigen::Matrix3d r =
        (Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()) *
         Eigen::AngleAxisd(tilt, Eigen::Vector3d(std::cos(phi), std::sin(phi), 0)))
            .toRotationMatrix();
    const double z = nominal_z * (g.min_distance_factor +
                                  (g.max_distance_factor - g.min_distance_factor) * rng.uniform());
    // Target centre on the ray of a random pixel in the central part of the image.
    const double u = camera.width * (0.3 + 0.4 * rng.uniform());
    const double v = camera.height * (0.3 + 0.4 * rng.uniform());
    const auto ray = back_project(camera, Eigen::Vector2d(u, v));
    if (!ray) continue;
    const Eigen::Vector3d c_cam = ray->direction * (z / ray->direction.z());
    Eigen::Isometry3d cam_from_target = Eigen::Isometry3d::Identity();
    cam_from_target.linear() = r;
    cam_from_target.translation() = c_cam - r * centre;
    bool inside = true;
    for (const auto& p : pts) {
      const auto uv = project(camera, cam_from_target * p);
      if (!uv || uv->x() < g.margin_px || uv->y() < g.margin_px ||
          uv->x() > camera.width - 1 - g.margin_px || uv->y() > camera.height - 1 - g.margin_px) {
        inside = false;
        break;
      }
    }
    if (inside) poses.push_back(AngleAxisPose::from_isometry(cam_from_target));
  }
  return poses;
}

// Detections of `target` at `poses`, with N(0, noise_sigma_px²) added to each coordinate.
inline std::vector<TargetDetection> synthesize(const Camera& camera, const Target& target,
                                               const std::vector<AngleAxisPose>& poses,
                                               double noise_sigma_px, double prior_sigma_px,
                                               Rng& noise) {
  const auto pts = object_points(target);
  std::vector<TargetDetection> out;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    TargetDetection d;
    d.image_name = "synthetic_" + std::to_string(i) + ".png";
    d.image_width = camera.width;
    d.image_height = camera.height;
    d.found = true;
    d.sigma_px = prior_sigma_px;
    const Eigen::Isometry3d t = poses[i].isometry();
    for (const auto& p : pts) {
      const auto uv = project(camera, t * p);
      if (!uv) throw std::runtime_error("synthesize: point does not project");
      d.image_points_px.push_back(*uv +
                                  noise_sigma_px * Eigen::Vector2d(noise.normal(), noise.normal()));
    }
    out.push_back(std::move(d));
  }
  return out;
}

inline Target make_target(TargetType type, int rows, int cols, double pitch_mm,
                          const std::string& id = "test_target") {
  Target t;
  t.id = id;
  t.type = type;
  t.rows = rows;
  t.cols = cols;
  t.pitch_mm = pitch_mm;
  t.u_pitch_mm = 0.0;
  t.issuer = "tests/calib";
  t.date = "2025-01-01";
  return t;
}

}  // namespace tracemet::test
