#include "acquire/sim/calib_poses.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "acquire/sim/calib_field.h"
#include "camera/camera.h"
#include "core/error.h"
#include "geometry/plane.h"

namespace tracemet::sim {
namespace {

// cos 75°: steeper views of the print (or laser incidence) are refused.
constexpr double kMinCos = 0.25881904510252074;
constexpr int kOutlinePointsPerEdge = 16;
constexpr double kPi = 3.14159265358979323846;

}  // namespace

void CalibPoseOptions::validate(const std::string& where) const {
  auto in = [&](bool ok, const char* key, const std::string& what) {
    require(ok, calib_field(where, key), what);
  };
  in(std::isfinite(min_tilt_rad) && min_tilt_rad >= 0.0 && min_tilt_rad < 1.4, "min_tilt_rad",
     "must be in [0, 1.4) rad");
  in(std::isfinite(max_tilt_rad) && max_tilt_rad >= min_tilt_rad && max_tilt_rad < 1.4,
     "max_tilt_rad", "must be in [min_tilt_rad, 1.4) rad");
  in(std::isfinite(max_roll_rad) && max_roll_rad >= 0.0 && max_roll_rad < 0.5 * kPi, "max_roll_rad",
     "must be in [0, pi/2) rad (OpenCV numbers the points from the corner "
     "nearest the top left)");
  in(std::isfinite(anchor_region) && anchor_region > 0.0 && anchor_region <= 1.0, "anchor_region",
     "must be in (0, 1]");
  in(std::isfinite(max_offset_fraction) && max_offset_fraction >= 0.0 && max_offset_fraction < 1.0,
     "max_offset_fraction", "must be in [0, 1)");
  in(std::isfinite(depth_min_mm), "depth_range_mm", "must be finite");
  in(std::isfinite(depth_max_mm) && depth_max_mm > depth_min_mm, "depth_range_mm",
     "must be [min, max] with min < max");
  in(std::isfinite(margin_px) && margin_px >= 0.0, "margin_px", "must be finite and >= 0");
  in(std::isfinite(min_fill) && min_fill >= 0.0 && min_fill < 1.0, "min_fill", "must be in [0, 1)");
  in(max_attempts >= 1 && max_attempts <= 10000000, "max_attempts", "must be in 1..1e7");
}

Eigen::Isometry3d moved_by_stage(const SimConfig& sensor, const Eigen::Isometry3d& cam_from_target,
                                 double reading_mm) {
  Eigen::Isometry3d moved = cam_from_target;
  moved.translation() += reading_mm * sensor.stage.direction;
  return moved;
}

PoseCheck check_calibration_pose(const SimConfig& sensor, const Roi& roi,
                                 const TargetPattern& pattern, const CalibPoseOptions& options,
                                 const Eigen::Isometry3d& cam_from_target, bool laser) {
  PoseCheck out;
  const Camera& cam = sensor.camera;
  const Eigen::Vector3d n = cam_from_target.linear().col(2);
  const auto plate = pattern.plate_corners();
  const Eigen::Vector3d centre_cam = cam_from_target * (0.5 * (plate[0] + plate[2]));
  // The printed side (-z of the target) faces the camera.
  const double view_cos = cam.is_telecentric() ? n.z() : n.dot(centre_cam) / centre_cam.norm();
  if (!(view_cos >= kMinCos)) {
    out.reason = "the target is seen at more than 75 degrees or from behind";
    return out;
  }
  if (laser && !(n.dot(sensor.laser.direction) >= kMinCos)) {
    out.reason = "the laser meets the target at more than 75 degrees or from behind";
    return out;
  }
  for (const auto& corner : plate) {
    const double z = (cam_from_target * corner).z();
    if (!(z >= options.depth_min_mm && z <= options.depth_max_mm)) {
      out.reason = "the plate leaves the depth range";
      return out;
    }
  }
  const double lo_u = roi.x - 0.5 + options.margin_px;
  const double hi_u = roi.x + roi.width - 0.5 - options.margin_px;
  const double lo_v = roi.y - 0.5 + options.margin_px;
  const double hi_v = roi.y + roi.height - 0.5 - options.margin_px;
  std::vector<Eigen::Vector2d> outline;
  outline.reserve(4 * kOutlinePointsPerEdge);
  for (int e = 0; e < 4; ++e) {
    for (int k = 0; k < kOutlinePointsPerEdge; ++k) {
      const double f = static_cast<double>(k) / kOutlinePointsPerEdge;
      const Eigen::Vector3d p = (1 - f) * plate[e] + f * plate[(e + 1) % 4];
      const auto uv = project(cam, cam_from_target * p);
      if (!uv || !(uv->x() >= lo_u && uv->x() <= hi_u && uv->y() >= lo_v && uv->y() <= hi_v)) {
        out.reason = "the plate leaves the image";
        return out;
      }
      outline.push_back(*uv);
    }
  }
  double area2 = 0.0;
  for (std::size_t i = 0; i < outline.size(); ++i) {
    const Eigen::Vector2d& a = outline[i];
    const Eigen::Vector2d& b = outline[(i + 1) % outline.size()];
    area2 += a.x() * b.y() - b.x() * a.y();
  }
  out.fill = 0.5 * std::abs(area2) / (static_cast<double>(roi.width) * roi.height);
  if (out.fill < options.min_fill) {
    out.reason = "the plate fills less than min_fill of the image";
    return out;
  }
  if (laser) {
    int positive = 0;
    for (const auto& corner : pattern.pattern_corners())
      positive += sensor.laser.plane.signed_distance(cam_from_target * corner) > 0.0 ? 1 : 0;
    if (positive == 0 || positive == 4) {
      out.reason = "the laser sheet misses the pattern";
      return out;
    }
  }
  out.ok = true;
  return out;
}

PoseDraw draw_calibration_pose(const SimConfig& sensor, const Roi& roi,
                               const TargetPattern& pattern, const CalibPoseOptions& options,
                               bool on_laser_plane, const std::vector<double>& readings_mm,
                               Rng& rng) {
  options.validate("pose_generator");
  const Camera& cam = sensor.camera;
  const auto plate = pattern.plate_corners();
  const Eigen::Vector3d plate_centre = 0.5 * (plate[0] + plate[2]);
  const Eigen::Vector2d half = 0.5 * (plate[2] - plate[0]).head<2>();
  double mid = 0.0;
  if (!readings_mm.empty()) {
    const auto [lo, hi] = std::minmax_element(readings_mm.begin(), readings_mm.end());
    mid = 0.5 * (*lo + *hi);
  }
  std::map<std::string, int> reasons;
  for (int attempt = 1; attempt <= options.max_attempts; ++attempt) {
    // A fixed number of deviates per draw keeps the sequence independent of the branches.
    const double u_tilt = rng.uniform(), u_phi = rng.uniform(), u_roll = rng.uniform();
    const double u_a = rng.uniform(), u_b = rng.uniform(), u_depth = rng.uniform();
    const double u_ox = rng.uniform(), u_oy = rng.uniform();
    PoseDraw d;
    d.attempts = attempt;
    d.tilt_rad = options.min_tilt_rad + (options.max_tilt_rad - options.min_tilt_rad) * u_tilt;
    const double phi = 2.0 * kPi * u_phi;
    d.roll_rad = options.max_roll_rad * (2.0 * u_roll - 1.0);
    const Eigen::Matrix3d r =
        (Eigen::AngleAxisd(d.tilt_rad, Eigen::Vector3d(std::cos(phi), std::sin(phi), 0.0)) *
         Eigen::AngleAxisd(d.roll_rad, Eigen::Vector3d::UnitZ()))
            .toRotationMatrix();
    const Eigen::Vector2d uv(
        roi.x - 0.5 + roi.width * (0.5 + options.anchor_region * (u_a - 0.5)),
        roi.y - 0.5 + roi.height * (0.5 + options.anchor_region * (u_b - 0.5)));
    const auto ray = back_project(cam, uv);
    if (!ray) {
      ++reasons["the anchor pixel cannot be back-projected"];
      continue;
    }
    Eigen::Vector3d anchor;
    if (on_laser_plane) {
      const auto t = intersect(*ray, sensor.laser.plane, 1e-6);
      if (!t || (!cam.is_telecentric() && !(*t > 0.0))) {
        ++reasons["the anchor ray misses the laser sheet"];
        continue;
      }
      anchor = ray->at(*t);
    } else {
      const double z = options.depth_min_mm +
                       (0.25 + 0.5 * u_depth) * (options.depth_max_mm - options.depth_min_mm);
      anchor = ray->at((z - ray->origin.z()) / ray->direction.z());
    }
    const Eigen::Vector3d on_plate =
        plate_centre + Eigen::Vector3d(options.max_offset_fraction * (2.0 * u_ox - 1.0) * half.x(),
                                       options.max_offset_fraction * (2.0 * u_oy - 1.0) * half.y(),
                                       0.0);
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = r;
    pose.translation() = anchor - r * on_plate;
    if (!readings_mm.empty()) pose = moved_by_stage(sensor, pose, -mid);
    bool ok = true;
    if (readings_mm.empty()) {
      const PoseCheck c =
          check_calibration_pose(sensor, roi, pattern, options, pose, on_laser_plane);
      ok = c.ok;
      d.fill = c.fill;
      if (!ok) ++reasons[c.reason];
    } else {
      d.fill = 1.0;
      for (double reading : readings_mm) {
        const PoseCheck c = check_calibration_pose(
            sensor, roi, pattern, options, moved_by_stage(sensor, pose, reading), on_laser_plane);
        if (!c.ok) {
          ok = false;
          ++reasons[c.reason + " at stage reading " + std::to_string(reading) + " mm"];
          break;
        }
        d.fill = std::min(d.fill, c.fill);
      }
    }
    if (!ok) continue;
    d.cam_from_target = pose;
    return d;
  }
  std::string worst;
  int count = 0;
  for (const auto& [reason, n] : reasons) {
    if (n > count) {
      worst = reason;
      count = n;
    }
  }
  throw InputError("pose_generator: no acceptable target pose in " +
                   std::to_string(options.max_attempts) + " draws (most common reason, " +
                   std::to_string(count) + " times: " + worst +
                   "); use a smaller target, a wider depth_range_mm, smaller tilts or a "
                   "smaller min_fill");
}

}  // namespace tracemet::sim
