// Tests of the laser-plane calibration (calib/laser_plane.h) on synthetic data: exact recovery,
// estimates within the reported σ of truth, Monte Carlo checks of that σ that redo the camera
// calibration in every draw (so that the camera, pose and pitch covariances are exercised, not
// only the stripe noise), finite-difference checks of the propagation, the telecentric branch
// and depth handling, the image path, and each bad-input case. The end-to-end test on images
// rendered by the virtual scanner is tests/sim/laser_plane_calibration_test.cpp.
#include "calib/laser_plane.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "calib/intrinsics.h"
#include "calib/telecentric.h"
#include "calib_synth.h"
#include "core/error.h"
#include "core/json_reader.h"
#include "test_util.h"

namespace tracemet {
namespace {

using test::make_target;
using ::testing::HasSubstr;

// ---- Tolerances -----------------------------------------------------------------------------
// Exact data (true camera and poses, noise-free stripe): the brief's bound. Measured: normal
// ~1e-14, d ~1e-12 mm (back-projection converges to 1e-10 px ≈ 1e-12 mm at 60 mm).
constexpr double kExactTol = 1e-9;
// Estimates within this many of their own σ (3 values compared: a false failure ~2e-4).
constexpr double kMaxNormalisedError = 4.0;
// Monte Carlo acceptance band of the std of the normalised errors (the brief's). With 50
// draws the sample std of a standard normal is 1 ± 0.10, so the band is > 3σ wide.
constexpr double kMcStdMin = 0.7;
constexpr double kMcStdMax = 1.4;
constexpr int kMcDraws = 50;
// Finite differences against the propagated covariance: the steps (1e-5 rad, 1e-3 mm, 0.1 % of
// the focal length, 0.05 px) leave second-order errors ~1e-5 relative; 1e-4 relative agreement
// still catches a wrong chain rule (which is off by O(1)).
constexpr double kFiniteDifferenceRelTol = 1e-4;

// ---- Scenarios ------------------------------------------------------------------------------

// The virtual scanner's geometry (acquire/sim pinhole_step_master): 25 mm lens on 3.45 µm
// pixels, the laser sheet at ~30° to the optical axis crossing it at 60 mm.
Camera pinhole_camera() {
  return make_pinhole_camera(2456, 2058, 7246.4, 7248.1, 1230.2, 1019.6, -0.08, 0.3);
}
// Seed 000's telecentric system (tests/calib/telecentric_test.cpp), sheet through the origin.
Camera telecentric_camera() {
  return make_telecentric_camera(2456, 2058, 0.4269 / 0.00345, 1241.3, 1019.8, -3e-5);
}
Plane true_plane(bool telecentric) {
  Plane p;
  p.normal = Eigen::Vector3d(-0.009819975966129232, -0.8624078893023942, 0.5061187613011534);
  p.normal.normalize();
  p.d = telecentric ? 0.0 : -30.367125678069204;
  return p;
}

struct Scene {
  Camera camera;
  Target target;
  Plane plane;
  std::vector<AngleAxisPose> poses;  // truth
};

// Poses cam_from_target whose target centre lies on the laser sheet (so that the laser line
// crosses the target) and whose points all project inside the image.
std::vector<AngleAxisPose> poses_on_sheet(const Camera& camera, const Target& target,
                                          const Plane& plane, int count, Rng& rng,
                                          double min_tilt = 0.17, double max_tilt = 0.70) {
  const auto pts = object_points(target);
  const Eigen::Vector3d centre = test::target_centre(target);
  const Eigen::Vector3d& n = plane.normal;
  std::vector<AngleAxisPose> poses;
  for (int attempt = 0; static_cast<int>(poses.size()) < count; ++attempt) {
    if (attempt > 100000) throw std::runtime_error("poses_on_sheet: cannot place the target");
    const double tilt = min_tilt + (max_tilt - min_tilt) * rng.uniform();
    const double phi = 2 * M_PI * rng.uniform();
    const double roll = 0.5 * (2 * rng.uniform() - 1);
    const Eigen::Matrix3d r =
        (Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()) *
         Eigen::AngleAxisd(tilt, Eigen::Vector3d(std::cos(phi), std::sin(phi), 0)))
            .toRotationMatrix();
    const double u = camera.width * (0.3 + 0.4 * rng.uniform());
    Eigen::Vector3d c;
    if (camera.is_telecentric()) {
      const double v = camera.height * (0.3 + 0.4 * rng.uniform());
      const double x = (u - camera.params[1]) / camera.params[0];
      const double y = (v - camera.params[2]) / camera.params[0];
      c = Eigen::Vector3d(x, y, -(n.x() * x + n.y() * y + plane.d) / n.z());
    } else {
      const double z = 52 + 16 * rng.uniform();
      const double x = (u - camera.params[2]) / camera.params[0] * z;
      c = Eigen::Vector3d(x, -(n.x() * x + n.z() * z + plane.d) / n.y(), z);
    }
    Eigen::Isometry3d cam_from_target = Eigen::Isometry3d::Identity();
    cam_from_target.linear() = r;
    cam_from_target.translation() = c - r * centre;
    bool inside = true;
    for (const auto& p : pts) {
      const auto uv = project(camera, cam_from_target * p);
      if (!uv || uv->x() < 10 || uv->y() < 10 || uv->x() > camera.width - 11 ||
          uv->y() > camera.height - 11) {
        inside = false;
        break;
      }
    }
    if (inside) poses.push_back(AngleAxisPose::from_isometry(cam_from_target));
  }
  return poses;
}

Scene pinhole_scene(int views, std::uint64_t seed) {
  Scene s;
  s.camera = pinhole_camera();
  s.target = make_target(TargetType::kChessboard, 6, 7, 1.5);  // the sim's calib_pinhole board
  s.plane = true_plane(false);
  Rng rng(seed);
  s.poses = poses_on_sheet(s.camera, s.target, s.plane, views, rng);
  return s;
}

Scene telecentric_scene(int views, std::uint64_t seed) {
  Scene s;
  s.camera = telecentric_camera();
  s.target = make_target(TargetType::kChessboard, 8, 11, 1.0);
  s.plane = true_plane(true);
  Rng rng(seed);
  s.poses = poses_on_sheet(s.camera, s.target, s.plane, views, rng);
  return s;
}

// The laser line of a pose: sheet ∩ target plane (point nearest the origin, unit direction).
struct Line3 {
  Eigen::Vector3d point, direction;
};
Line3 laser_line(const Plane& sheet, const Eigen::Isometry3d& cam_from_target) {
  const Eigen::Vector3d n_t = cam_from_target.linear().col(2);
  Eigen::Matrix<double, 2, 3> a;
  a << sheet.normal.transpose(), n_t.transpose();
  const Eigen::Vector2d b(-sheet.d, n_t.dot(cam_from_target.translation()));
  return {a.transpose() * (a * a.transpose()).inverse() * b, sheet.normal.cross(n_t).normalized()};
}

// Row v where the image of the line crosses column u, by Newton on the line parameter.
std::optional<double> line_v_at_u(const Camera& cam, const Line3& line, double u, double* t,
                                  Eigen::Vector3d* point) {
  for (int it = 0; it < 50; ++it) {
    Eigen::Matrix<double, 2, 3> j;
    const Eigen::Vector3d p = line.point + *t * line.direction;
    const auto uv = project(cam, p, &j);
    if (!uv) return std::nullopt;
    const double f = uv->x() - u;
    if (std::abs(f) < 1e-11) {
      *point = p;
      return uv->y();
    }
    const double slope = j.row(0).dot(line.direction);
    if (std::abs(slope) < 1e-12) return std::nullopt;
    *t -= f / slope;
  }
  return std::nullopt;
}

struct StripeSynth {
  double noise_px = 0.0;           // N(0, σ²) added to v
  double sigma_px = 0.0;           // what the points claim
  double margin_mm = 0.0;          // beyond the grid's bounding box (on the target plane)
  bool background_beyond = false;  // columns beyond the margin see the stripe on a wall 20 mm
                                   // behind the target (must be rejected as off the target)
};

// Stripe points (every column where the true line lies on the target) of each pose.
std::vector<LaserStripeView> synth_stripes(const Scene& s, const std::vector<AngleAxisPose>& poses,
                                           const StripeSynth& o, Rng& noise,
                                           const std::string& prefix = "synthetic_") {
  const auto pts = object_points(s.target);
  Eigen::Vector2d lo = pts.front().head<2>(), hi = lo;
  for (const auto& p : pts) {
    lo = lo.cwiseMin(p.head<2>());
    hi = hi.cwiseMax(p.head<2>());
  }
  std::vector<LaserStripeView> out;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const Eigen::Isometry3d pose = poses[i].isometry();
    const Line3 line = laser_line(s.plane, pose);
    LaserStripeView v;
    v.name = prefix + std::to_string(i) + "_laser.png";
    v.target_image = prefix + std::to_string(i) + ".png";
    v.image_width = s.camera.width;
    v.image_height = s.camera.height;
    double t = 0;
    for (int u = 0; u < s.camera.width; ++u) {
      Eigen::Vector3d p;
      const auto vv = line_v_at_u(s.camera, line, u, &t, &p);
      if (!vv || *vv < 0 || *vv > s.camera.height - 1) continue;
      const Eigen::Vector2d xy = (pose.inverse() * p).head<2>();
      const bool on_grid = (xy.array() >= lo.array() - o.margin_mm).all() &&
                           (xy.array() <= hi.array() + o.margin_mm).all();
      double v_px = *vv;
      if (!on_grid) {
        if (!o.background_beyond) continue;
        // The sheet on a wall 20 mm behind the target along the viewing ray's depth.
        Plane wall;
        wall.normal = Eigen::Vector3d::UnitZ();
        wall.d = -(p.z() + 20.0);
        Line3 wl;
        wl.direction = s.plane.normal.cross(wall.normal).normalized();
        Eigen::Matrix<double, 2, 3> a;
        a << s.plane.normal.transpose(), wall.normal.transpose();
        wl.point =
            a.transpose() * (a * a.transpose()).inverse() * Eigen::Vector2d(-s.plane.d, -wall.d);
        double tw = 0;
        Eigen::Vector3d pw;
        const auto vw = line_v_at_u(s.camera, wl, u, &tw, &pw);
        if (!vw || *vw < 0 || *vw > s.camera.height - 1) continue;
        // Skip wall points hidden behind the plate (their ray meets the plate first).
        const auto ray = back_project(s.camera, Eigen::Vector2d(u, *vw));
        const Eigen::Vector3d n_t = pose.linear().col(2);
        const double along = n_t.dot(pose.translation() - ray->origin) / n_t.dot(ray->direction);
        const Eigen::Vector2d xy_w = (pose.inverse() * ray->at(along)).head<2>();
        if ((xy_w.array() >= lo.array() - o.margin_mm).all() &&
            (xy_w.array() <= hi.array() + o.margin_mm).all())
          continue;
        v_px = *vw;
      }
      StripePoint sp;
      sp.u = u;
      sp.v = v_px + o.noise_px * noise.normal();
      sp.sigma_px = o.sigma_px;
      sp.width_px = 1.0;
      sp.peak_dn = 100;
      v.points.push_back(sp);
    }
    out.push_back(std::move(v));
  }
  return out;
}

// A camera calibration that holds the truth, with zero covariance (exact tests). Telecentric
// poses are given as the calibration reports them: documented branch, tz = 0.
CameraCalibrationResult exact_calibration(const Scene& s,
                                          const std::string& prefix = "synthetic_") {
  CameraCalibrationResult r;
  r.camera = s.camera;
  const int n = num_params(s.camera.model);
  r.camera_covariance = Eigen::MatrixXd::Zero(n, n);
  r.target = s.target;
  for (std::size_t i = 0; i < s.poses.size(); ++i) {
    CalibratedView v;
    v.image_name = prefix + std::to_string(i) + ".png";
    v.cam_from_target = s.poses[i];
    if (s.camera.is_telecentric()) {
      if (!on_telecentric_branch(v.cam_from_target.rotation()))
        v.cam_from_target = mirror_telecentric_pose(v.cam_from_target);
      v.cam_from_target.translation_mm.z() = 0;
    }
    v.camera_pose_covariance = Eigen::MatrixXd::Zero(n, 6);
    r.views.push_back(v);
  }
  return r;
}

// Normalised errors (α, β, d) of an estimate against the truth, in the estimate's tangent basis.
Eigen::Vector3d normalised_errors(const LaserPlaneResult& r, const Plane& truth_in) {
  Plane truth = truth_in;
  if (truth.normal.dot(r.plane_in_cam.normal) < 0) {
    truth.normal = -truth.normal;
    truth.d = -truth.d;
  }
  const Eigen::Vector3d& n = r.plane_in_cam.normal;
  // truth = normalise(n + α e1 + β e2): α = e1·n_t / (n·n_t); the error is est − truth = −α.
  const double c = n.dot(truth.normal);
  Eigen::Vector3d e(-r.tangent_basis.col(0).dot(truth.normal) / c,
                    -r.tangent_basis.col(1).dot(truth.normal) / c, r.plane_in_cam.d - truth.d);
  for (int i = 0; i < 3; ++i) {
    const double sigma = std::sqrt(r.covariance(i, i));
    e[i] = sigma > 0 ? e[i] / sigma : 0.0;
  }
  return e;
}

double angle_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), std::abs(a.dot(b)));
}

LaserPlaneOptions no_outliers() {
  LaserPlaneOptions o;
  o.outlier_threshold = 0;
  return o;
}

// Detections of the target with the real pitch `pitch_mm` (the certificate says s.target's).
std::vector<TargetDetection> detections(const Scene& s, double pitch_mm, double noise_px,
                                        Rng& rng) {
  Target actual = s.target;
  actual.pitch_mm = pitch_mm;
  auto d = test::synthesize(s.camera, actual, s.poses, noise_px, 0.1, rng);
  for (std::size_t i = 0; i < d.size(); ++i)
    d[i].image_name = "synthetic_" + std::to_string(i) + ".png";
  return d;
}

// Noise levels of the noisy scenarios: detection 0.1 px (OpenCV corners on good images),
// stripe 0.05 px (tests/sim measured 0.04-0.06 px on rendered stripes), pitch 2e-4 relative.
constexpr double kDetectionNoisePx = 0.1;
constexpr double kStripeNoisePx = 0.05;
constexpr double kRelUPitch = 2e-4;

CameraCalibrationResult calibrate(const Scene& s, const std::vector<TargetDetection>& d) {
  Target certified = s.target;
  certified.u_pitch_mm = kRelUPitch * s.target.pitch_mm;
  if (s.camera.is_telecentric()) return calibrate_telecentric(certified, d);
  CentralCalibrationOptions o;
  o.estimate_k3 = false;
  o.estimate_tangential = false;
  return calibrate_central(certified, d, o);
}

// ---- (a) Exact data -------------------------------------------------------------------------

TEST(LaserPlane, ExactDataRecoverThePlanePinhole) {
  const Scene s = pinhole_scene(6, test::seed_from_test_name());
  Rng rng(1);
  StripeSynth o;
  o.margin_mm = 1.0;  // beyond the 0.5-pitch (0.75 mm) margin: some points are dropped
  o.background_beyond = true;
  const auto stripes = synth_stripes(s, s.poses, o, rng);
  const LaserPlaneResult r = calibrate_laser_plane(exact_calibration(s), stripes, no_outliers());
  std::printf(
      "pinhole exact: %d views, %d points, rms %.2e mm, normal error %.2e rad, d error "
      "%.2e mm\n",
      r.summary.num_views, r.summary.num_points, r.summary.rms_mm,
      angle_between(r.plane_in_cam.normal, s.plane.normal), r.plane_in_cam.d - s.plane.d);
  EXPECT_EQ(r.summary.termination, "solved");
  EXPECT_EQ(r.summary.num_views, 6);
  EXPECT_TRUE(r.summary.warnings.empty()) << r.summary.warnings.front();
  EXPECT_LT((r.plane_in_cam.normal - s.plane.normal).norm(), kExactTol);
  EXPECT_NEAR(r.plane_in_cam.d, s.plane.d, kExactTol);
  EXPECT_LT(r.summary.rms_mm, kExactTol);
  EXPECT_EQ(r.covariance, Eigen::Matrix3d::Zero());
  int outside = 0;
  for (const auto& v : r.views) {
    outside += v.rejected_outside_target;
    EXPECT_GT(v.num_points, 100) << v.name;
    // The measured line is the true line.
    const Line3 truth = laser_line(s.plane, s.poses[v.calibration_view].isometry());
    EXPECT_LT(angle_between(v.line_direction_in_cam, truth.direction), kExactTol);
    EXPECT_LT((v.line_point_in_cam - truth.point).cross(truth.direction).norm(), kExactTol);
  }
  EXPECT_GT(outside, 0) << "the background points beyond the target must be dropped";
}

// ---- (b) Noisy data, camera calibrated from noisy detections ---------------------------------

struct NoisyRun {
  LaserPlaneResult result;
  CameraCalibrationResult calibration;
};

NoisyRun noisy_run(const Scene& s, std::uint64_t seed) {
  Rng rng(seed);
  const double actual_pitch = s.target.pitch_mm * (1 + kRelUPitch * rng.normal());
  NoisyRun run;
  run.calibration = calibrate(s, detections(s, actual_pitch, kDetectionNoisePx, rng));
  StripeSynth o;
  o.noise_px = o.sigma_px = kStripeNoisePx;
  run.result = calibrate_laser_plane(run.calibration, synth_stripes(s, s.poses, o, rng));
  return run;
}

void print_budget(const char* name, const LaserPlaneResult& r) {
  const auto sd = [](const Eigen::Matrix3d& c, int i) { return std::sqrt(c(i, i)); };
  std::printf(
      "%s: σ(α) %.2e rad = stripe %.2e + camera/poses %.2e + pitch %.2e (in quadrature); "
      "σ(β) %.2e rad; σ(d) %.2e mm = %.2e + %.2e + %.2e; rms %.4f mm (stripe σ "
      "predicts %.4f)\n",
      name, sd(r.covariance, 0), sd(r.covariance_stripe, 0), sd(r.covariance_camera_poses, 0),
      sd(r.covariance_pitch, 0), sd(r.covariance, 1), sd(r.covariance, 2),
      sd(r.covariance_stripe, 2), sd(r.covariance_camera_poses, 2), sd(r.covariance_pitch, 2),
      r.summary.rms_mm, r.summary.expected_rms_stripe_mm);
}

TEST(LaserPlane, NoisyPinholeWithinReportedSigma) {
  const Scene s = pinhole_scene(12, test::seed_from_test_name());
  const NoisyRun run = noisy_run(s, test::seed_from_test_name() + 1);
  const LaserPlaneResult& r = run.result;
  print_budget("pinhole", r);
  const Eigen::Vector3d e = normalised_errors(r, s.plane);
  std::printf("pinhole normalised errors: α %+.2f β %+.2f d %+.2f\n", e[0], e[1], e[2]);
  for (int i = 0; i < 3; ++i) EXPECT_LE(std::abs(e[i]), kMaxNormalisedError) << i;
  // The per-view correlated errors dominate (the brief's premise): camera/poses > stripe.
  EXPECT_GT(r.covariance_camera_poses.trace(), r.covariance_stripe.trace());
  // The 4x4 covariance is the 3x3 mapped through the tangent basis: rank 3, n̂ in its null space.
  EXPECT_LT((r.covariance_normal_d.topLeftCorner<3, 3>() * r.plane_in_cam.normal).norm(),
            1e-12 * r.covariance_normal_d.norm());
  EXPECT_NEAR(r.covariance_normal_d(3, 3), r.covariance(2, 2), 1e-15);
  const double normal_trace = r.covariance_normal_d.topLeftCorner<3, 3>().trace();
  EXPECT_NEAR(normal_trace, r.covariance(0, 0) + r.covariance(1, 1), 1e-15);
}

TEST(LaserPlane, NoisyTelecentricWithinReportedSigma) {
  const Scene s = telecentric_scene(12, test::seed_from_test_name());
  const NoisyRun run = noisy_run(s, test::seed_from_test_name() + 1);
  const LaserPlaneResult& r = run.result;
  print_budget("telecentric", r);
  const Eigen::Vector3d e = normalised_errors(r, s.plane);
  std::printf("telecentric normalised errors: α %+.2f β %+.2f\n", e[0], e[1]);
  EXPECT_LE(std::abs(e[0]), kMaxNormalisedError);
  EXPECT_LE(std::abs(e[1]), kMaxNormalisedError);
  EXPECT_EQ(r.plane_in_cam.d, 0.0);
  EXPECT_EQ(r.u_d_mm(), 0.0);
  // Every view on its true branch, at its true depth within 5σ (12 views compared).
  for (const auto& v : r.views) {
    const AngleAxisPose& truth = s.poses[v.calibration_view];
    EXPECT_FALSE(v.branch_ambiguous) << v.name;
    const Eigen::Vector3d n_est = v.calibrated_view.cam_from_target.rotation().col(2);
    EXPECT_LT((n_est - truth.rotation().col(2)).norm(), 0.01) << v.name;
    const double tz = v.calibrated_view.cam_from_target.translation_mm.z();
    const double u_tz = std::sqrt(v.calibrated_view.pose_covariance(5, 5));
    EXPECT_LE(std::abs(tz - truth.translation_mm.z()), 5 * u_tz)
        << v.name << ": tz " << tz << " truth " << truth.translation_mm.z() << " σ " << u_tz;
  }
}

// Monte Carlo: in every draw new detection noise, a new actual pitch, a new camera calibration
// and new stripe noise; each draw's errors are normalised by that draw's own σ (what a user
// gets). Central: α, β, d. Telecentric: α, β and the tz of every view (d = 0 by convention).
void monte_carlo(const Scene& s, const char* name, std::uint64_t seed) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<double> sq(4, 0.0);
  int tz_count = 0;
  for (int k = 0; k < kMcDraws; ++k) {
    const NoisyRun run = noisy_run(s, seed + 1000 * k);
    const Eigen::Vector3d e = normalised_errors(run.result, s.plane);
    for (int i = 0; i < 3; ++i) sq[i] += e[i] * e[i];
    if (s.camera.is_telecentric()) {
      for (const auto& v : run.result.views) {
        const double tz = v.calibrated_view.cam_from_target.translation_mm.z();
        const double u_tz = std::sqrt(v.calibrated_view.pose_covariance(5, 5));
        const double err = (tz - s.poses[v.calibration_view].translation_mm.z()) / u_tz;
        sq[3] += err * err;
        ++tz_count;
      }
    }
  }
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double sa = std::sqrt(sq[0] / kMcDraws), sb = std::sqrt(sq[1] / kMcDraws);
  std::printf("%s Monte Carlo (%d draws, %.1f s): std of normalised errors α %.3f β %.3f", name,
              kMcDraws, elapsed, sa, sb);
  EXPECT_GE(sa, kMcStdMin);
  EXPECT_LE(sa, kMcStdMax);
  EXPECT_GE(sb, kMcStdMin);
  EXPECT_LE(sb, kMcStdMax);
  if (s.camera.is_telecentric()) {
    const double st = std::sqrt(sq[3] / tz_count);
    std::printf(" tz %.3f (%d values)\n", st, tz_count);
    EXPECT_GE(st, kMcStdMin);
    EXPECT_LE(st, kMcStdMax);
  } else {
    const double sd = std::sqrt(sq[2] / kMcDraws);
    std::printf(" d %.3f\n", sd);
    EXPECT_GE(sd, kMcStdMin);
    EXPECT_LE(sd, kMcStdMax);
  }
}

TEST(LaserPlaneMonteCarlo, PinholeNormalisedErrorsHaveUnitSpread) {
  monte_carlo(pinhole_scene(12, test::seed_from_test_name()), "pinhole",
              test::seed_from_test_name() + 7);
}

TEST(LaserPlaneMonteCarlo, TelecentricNormalisedErrorsHaveUnitSpread) {
  monte_carlo(telecentric_scene(12, test::seed_from_test_name()), "telecentric",
              test::seed_from_test_name() + 7);
}

// ---- The propagation against finite differences ---------------------------------------------

// One input at a time gets the variance step²; the reported covariance must then equal
// (step · d(α, β, d or tz)/d(input))², which is compared with the central difference of the
// estimate over ±step. Exact data (zero residuals), so the Gauss-Newton form is exact to first
// order.
struct Probe {
  std::string name;
  double step;
  std::function<void(CameraCalibrationResult*, std::vector<LaserStripeView>*, double)> apply;
  std::function<void(CameraCalibrationResult*, std::vector<LaserStripeView>*, double)> variance;
};

void finite_difference_check(const Scene& s, const std::vector<Probe>& probes) {
  Rng rng(3);
  const auto stripes = synth_stripes(s, s.poses, StripeSynth{}, rng);
  const CameraCalibrationResult exact = exact_calibration(s);
  const LaserPlaneResult base = calibrate_laser_plane(exact, stripes, no_outliers());
  const bool tele = s.camera.is_telecentric();
  // The estimate as (α, β, d or tz of view 0) in the base's tangent basis.
  const auto params = [&](const LaserPlaneResult& r) {
    const Eigen::Vector3d& n0 = base.plane_in_cam.normal;
    Eigen::Vector3d n = r.plane_in_cam.normal;
    if (n.dot(n0) < 0) n = -n;
    return Eigen::Vector3d(
        base.tangent_basis.col(0).dot(n) / n0.dot(n), base.tangent_basis.col(1).dot(n) / n0.dot(n),
        tele ? r.views[0].calibrated_view.cam_from_target.translation_mm.z() : r.plane_in_cam.d);
  };
  for (const Probe& p : probes) {
    CameraCalibrationResult plus = exact, minus = exact;
    auto sp = stripes, sm = stripes;
    p.apply(&plus, &sp, p.step);
    p.apply(&minus, &sm, -p.step);
    const Eigen::Vector3d fd = (params(calibrate_laser_plane(plus, sp, no_outliers())) -
                                params(calibrate_laser_plane(minus, sm, no_outliers()))) /
                               2.0;
    CameraCalibrationResult var = exact;
    auto sv = stripes;
    p.variance(&var, &sv, p.step * p.step);
    const LaserPlaneResult r = calibrate_laser_plane(var, sv, no_outliers());
    const Eigen::Vector3d diag(
        r.covariance(0, 0), r.covariance(1, 1),
        tele ? r.views[0].calibrated_view.pose_covariance(5, 5) : r.covariance(2, 2));
    for (int i = 0; i < 3; ++i) {
      const double expected = fd[i] * fd[i];
      std::printf("  %s [%d]: propagated %.6e, finite difference %.6e\n", p.name.c_str(), i,
                  diag[i], expected);
      EXPECT_NEAR(diag[i], expected, kFiniteDifferenceRelTol * expected + 1e-30)
          << p.name << " [" << i << "]";
    }
  }
}

std::vector<Probe> standard_probes(const Scene& s) {
  std::vector<Probe> probes;
  // Pose entries of view 1 (not tz for telecentric: it is not a calibration parameter).
  for (int j : {0, 2, 4}) {
    probes.push_back({"view 1 pose[" + std::to_string(j) + "]", j < 3 ? 1e-5 : 1e-3,
                      [j](CameraCalibrationResult* c, std::vector<LaserStripeView>*, double h) {
                        Vector6d p = c->views[1].cam_from_target.to_vector();
                        p[j] += h;
                        c->views[1].cam_from_target = AngleAxisPose::from_vector(p);
                      },
                      [j](CameraCalibrationResult* c, std::vector<LaserStripeView>*, double v) {
                        c->views[1].pose_covariance(j, j) = v;
                      }});
  }
  // Camera parameters: the focal length / magnification and the first radial term.
  const bool tele = s.camera.is_telecentric();
  const int k1 = tele ? 3 : 4;
  for (int j : {0, k1}) {
    const double step = j == 0 ? 1e-3 * s.camera.params[0] : (tele ? 1e-7 : 1e-4);
    probes.push_back({"camera[" + std::to_string(j) + "]", step,
                      [j](CameraCalibrationResult* c, std::vector<LaserStripeView>*, double h) {
                        c->camera.params[j] += h;
                      },
                      [j](CameraCalibrationResult* c, std::vector<LaserStripeView>*, double v) {
                        c->camera_covariance(j, j) = v;
                      }});
  }
  // One stripe point of view 0 (σ along v).
  probes.push_back({"stripe point", 0.05,
                    [](CameraCalibrationResult*, std::vector<LaserStripeView>* s, double h) {
                      (*s)[0].points[40].v += h;
                    },
                    [](CameraCalibrationResult*, std::vector<LaserStripeView>* s, double v) {
                      (*s)[0].points[40].sigma_px = std::sqrt(v);
                    }});
  return probes;
}

TEST(LaserPlanePropagation, PinholeCovarianceMatchesFiniteDifferences) {
  const Scene s = pinhole_scene(5, test::seed_from_test_name());
  finite_difference_check(s, standard_probes(s));
}

TEST(LaserPlanePropagation, TelecentricCovarianceMatchesFiniteDifferences) {
  const Scene s = telecentric_scene(5, test::seed_from_test_name());
  finite_difference_check(s, standard_probes(s));
}

// Correlated poses: two views whose pose errors are fully correlated through one camera
// parameter must add coherently. With camera_pose_covariance the propagated variance equals
// that of the combined finite difference.
TEST(LaserPlanePropagation, CrossViewCorrelationThroughTheCameraIsRebuilt) {
  const Scene s = pinhole_scene(5, test::seed_from_test_name());
  Rng rng(3);
  const auto stripes = synth_stripes(s, s.poses, StripeSynth{}, rng);
  const CameraCalibrationResult exact = exact_calibration(s);
  // θ = fx moves, and with it ω_x of views 1 and 2 by g per unit fx (a block-arrow covariance:
  // cov = σ² g gᵀ with g over (fx, ω1x, ω2x)).
  const Eigen::Vector3d g(1.0, 2e-4, -3e-4);
  const auto apply = [&](CameraCalibrationResult* c, double h) {
    c->camera.params[0] += g[0] * h;
    for (int k = 0; k < 2; ++k) {
      Vector6d p = c->views[1 + k].cam_from_target.to_vector();
      p[0] += g[1 + k] * h;
      c->views[1 + k].cam_from_target = AngleAxisPose::from_vector(p);
    }
  };
  constexpr double kH = 1e-2;  // fx by 0.01 px
  CameraCalibrationResult plus = exact, minus = exact;
  apply(&plus, kH);
  apply(&minus, -kH);
  const LaserPlaneResult rp = calibrate_laser_plane(plus, stripes, no_outliers());
  const LaserPlaneResult rm = calibrate_laser_plane(minus, stripes, no_outliers());
  const LaserPlaneResult base = calibrate_laser_plane(exact, stripes, no_outliers());
  const double fd_d = (rp.plane_in_cam.d - rm.plane_in_cam.d) / (2 * kH);
  const double fd_a =
      base.tangent_basis.col(0).dot(rp.plane_in_cam.normal - rm.plane_in_cam.normal) / (2 * kH);
  CameraCalibrationResult var = exact;
  var.camera_covariance(0, 0) = g[0] * g[0];
  for (int k = 0; k < 2; ++k) {
    var.views[1 + k].pose_covariance(0, 0) = g[1 + k] * g[1 + k];
    var.views[1 + k].camera_pose_covariance(0, 0) = g[0] * g[1 + k];
  }
  const LaserPlaneResult r = calibrate_laser_plane(var, stripes, no_outliers());
  std::printf("correlated: var(d) %.6e vs fd %.6e; var(α) %.6e vs fd %.6e\n", r.covariance(2, 2),
              fd_d * fd_d, r.covariance(0, 0), fd_a * fd_a);
  EXPECT_NEAR(r.covariance(2, 2), fd_d * fd_d, kFiniteDifferenceRelTol * fd_d * fd_d);
  EXPECT_NEAR(r.covariance(0, 0), fd_a * fd_a, kFiniteDifferenceRelTol * fd_a * fd_a);
}

// ---- (c) Telecentric branches and depth -----------------------------------------------------

TEST(LaserPlaneTelecentric, ExactDataResolveBranchesDepthsAndThePlane) {
  const Scene s = telecentric_scene(8, test::seed_from_test_name());
  Rng rng(1);
  const auto stripes = synth_stripes(s, s.poses, StripeSynth{}, rng);
  const CameraCalibrationResult cal = exact_calibration(s);
  int off_branch = 0;
  for (const auto& p : s.poses) off_branch += on_telecentric_branch(p.rotation()) ? 0 : 1;
  ASSERT_GT(off_branch, 0) << "the scenario must contain views on the other branch";
  ASSERT_LT(off_branch, 8) << "and views on the documented one";
  const LaserPlaneResult r = calibrate_laser_plane(cal, stripes, no_outliers());
  std::printf(
      "telecentric exact: %d of 8 views off the documented branch; normal error %.2e, "
      "eq 9 closed form %.2e rad off\n",
      off_branch, angle_between(r.plane_in_cam.normal, s.plane.normal),
      r.summary.closed_form_angle_rad);
  EXPECT_LT((r.plane_in_cam.normal - s.plane.normal).norm(), kExactTol);
  EXPECT_EQ(r.plane_in_cam.d, 0.0);
  EXPECT_THAT(r.summary.depth_convention, HasSubstr("d = 0"));
  EXPECT_LT(r.summary.closed_form_angle_rad, kExactTol);
  EXPECT_LT(r.summary.hint_angle_rad, r.summary.hint_angle_mirrored_rad);
  ASSERT_EQ(r.views.size(), 8u);
  for (const auto& v : r.views) {
    const AngleAxisPose& truth = s.poses[v.calibration_view];
    EXPECT_EQ(v.mirrored, !on_telecentric_branch(truth.rotation())) << v.name;
    EXPECT_FALSE(v.branch_ambiguous) << v.name;
    // The resolved pose is the true pose: branch and depth.
    EXPECT_LT((v.calibrated_view.cam_from_target.to_vector() - truth.to_vector()).norm(), 1e-8)
        << v.name;
  }
  // The other mirror hint returns the mirror image of the whole scene: D·n, every view on the
  // other branch, tz negated.
  LaserPlaneOptions o = no_outliers();
  o.telecentric_sheet_direction_hint = Eigen::Vector3d(0, 1, -1);
  const LaserPlaneResult m = calibrate_laser_plane(cal, stripes, o);
  const Eigen::Vector3d mirrored(s.plane.normal.x(), s.plane.normal.y(), -s.plane.normal.z());
  EXPECT_LT(std::min((m.plane_in_cam.normal - mirrored).norm(),
                     (m.plane_in_cam.normal + mirrored).norm()),
            kExactTol);
  for (std::size_t i = 0; i < m.views.size(); ++i) {
    EXPECT_NE(m.views[i].mirrored, r.views[i].mirrored);
    EXPECT_NEAR(m.views[i].calibrated_view.cam_from_target.translation_mm.z(),
                -r.views[i].calibrated_view.cam_from_target.translation_mm.z(), 1e-9);
  }
}

TEST(LaserPlaneTelecentric, TwoPosesCannotFixTheBranch) {
  const Scene s = telecentric_scene(2, test::seed_from_test_name());
  Rng rng(1);
  try {
    (void)calibrate_laser_plane(exact_calibration(s),
                                synth_stripes(s, s.poses, StripeSynth{}, rng));
    ADD_FAILURE() << "no NumericalError for two telecentric poses";
  } catch (const NumericalError& e) {
    EXPECT_THAT(e.what(), HasSubstr("at least 3 distinct target poses"));
  }
}

TEST(LaserPlaneTelecentric, ParallelLinesAreDegenerate) {
  // Every target plane parallel (same rotation, other positions): for a telecentric camera all
  // lines have one direction and the plane's normal is not fixed.
  Scene s = telecentric_scene(1, test::seed_from_test_name());
  for (int k = 1; k < 4; ++k) {
    AngleAxisPose p = s.poses[0];
    p.translation_mm += Eigen::Vector3d(0.3 * k, 0, 0);
    // Keep the target centre on the sheet.
    const Eigen::Vector3d c = p.isometry() * test::target_centre(s.target);
    p.translation_mm.z() -= s.plane.signed_distance(c) / s.plane.normal.z();
    s.poses.push_back(p);
  }
  Rng rng(1);
  try {
    (void)calibrate_laser_plane(exact_calibration(s),
                                synth_stripes(s, s.poses, StripeSynth{}, rng));
    ADD_FAILURE() << "no NumericalError for parallel laser lines";
  } catch (const NumericalError& e) {
    EXPECT_THAT(e.what(), HasSubstr("nearly parallel"));
  }
}

// ---- The image path -------------------------------------------------------------------------

// A 16-bit laser image of a stripe: Gaussian profile (σ = 1.2 px, 3000 DN over 200 DN) about the
// given points, columns without a point stay background.
cv::Mat render_stripe_16u(const LaserStripeView& v) {
  cv::Mat img(v.image_height, v.image_width, CV_16UC1, cv::Scalar(200));
  for (const StripePoint& p : v.points) {
    const int u = static_cast<int>(std::lround(p.u));
    for (int r = std::max(0, static_cast<int>(p.v) - 10);
         r <= std::min(v.image_height - 1, static_cast<int>(p.v) + 10); ++r) {
      // Pixel-integrated Gaussian.
      const double a = (r - 0.5 - p.v) / (std::sqrt(2.0) * 1.2),
                   b = (r + 0.5 - p.v) / (std::sqrt(2.0) * 1.2);
      const double w = 0.5 * (std::erf(b) - std::erf(a)) * std::sqrt(2 * M_PI) * 1.2;
      img.at<std::uint16_t>(r, u) = static_cast<std::uint16_t>(std::lround(200 + 3000 * w));
    }
  }
  return img;
}

TEST(LaserPlaneImages, SixteenBitImagesGiveThePlaneAndEmptyOnesAreSkippedByName) {
  const Scene s = pinhole_scene(4, test::seed_from_test_name());
  Rng rng(1);
  const auto stripes = synth_stripes(s, s.poses, StripeSynth{}, rng);
  std::vector<LaserImageView> images;
  for (const auto& v : stripes) {
    LaserImageView img;
    img.name = v.name;
    img.target_image = v.target_image;
    img.image = render_stripe_16u(v);
    images.push_back(img);
  }
  // A fifth laser image of pose 0 without any stripe (the laser was off).
  LaserImageView dark = images[0];
  dark.name = "dark_laser.png";
  dark.image = cv::Mat(s.camera.height, s.camera.width, CV_16UC1, cv::Scalar(200));
  images.push_back(dark);
  LaserPlaneOptions o;
  o.stripe.bit_depth = 12;
  o.stripe.noise.read_noise_dn = 2.0;  // the image is noise-free; give the σ model a floor
  const LaserPlaneResult r = calibrate_laser_plane(exact_calibration(s), images, o);
  std::printf("16-bit images: %d points, normal error %.2e rad, d error %.2e mm\n",
              r.summary.num_points, angle_between(r.plane_in_cam.normal, s.plane.normal),
              r.plane_in_cam.d - s.plane.d);
  EXPECT_EQ(r.summary.num_views, 4);
  ASSERT_EQ(r.summary.warnings.size(), 1u);
  EXPECT_THAT(r.summary.warnings[0], HasSubstr("skipped dark_laser.png: no stripe found"));
  // The centroid of a noise-free pixel-integrated Gaussian is exact to ~1e-3 px (stripe.h);
  // at 60 mm with f = 7246 px that is ~1e-5 mm, far below this bound.
  EXPECT_LT(angle_between(r.plane_in_cam.normal, s.plane.normal), 1e-4);
  EXPECT_NEAR(r.plane_in_cam.d, s.plane.d, 1e-3);
  EXPECT_GT(r.covariance_stripe(2, 2), 0.0);

  // 8-bit-only types are refused by name.
  LaserImageView bad = images[1];
  bad.image.convertTo(bad.image, CV_32F);
  try {
    (void)calibrate_laser_plane(exact_calibration(s), std::vector<LaserImageView>{bad}, o);
    ADD_FAILURE() << "no InputError for a float image";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr(bad.name));
    EXPECT_THAT(e.what(), HasSubstr("16-bit grey"));
  }
}

TEST(LaserPlaneImages, RoiOffsetGivesTheSameResultAsFullSensorPixels) {
  const Scene s = pinhole_scene(4, test::seed_from_test_name());
  Rng rng(1);
  StripeSynth o;
  o.noise_px = o.sigma_px = 0.05;
  auto full = synth_stripes(s, s.poses, o, rng);
  // The same points in a 2000 x 1800 ROI at (300, 200): image pixels = sensor pixels − offset.
  auto roi = full;
  for (auto& v : roi) {
    v.roi = Roi{300, 200, 2000, 1800};
    v.image_width = 2000;
    v.image_height = 1800;
    std::vector<StripePoint> kept;
    for (StripePoint p : v.points) {
      p.u -= 300;
      p.v -= 200;
      if (p.u >= 0 && p.v >= 0 && p.u <= 1999 && p.v <= 1799) kept.push_back(p);
    }
    v.points = kept;
  }
  for (std::size_t i = 0; i < full.size(); ++i) {  // the same point set on both sides
    std::vector<StripePoint> kept;
    for (const StripePoint& p : full[i].points)
      if (p.u >= 300 && p.v >= 200 && p.u <= 2299 && p.v <= 1999) kept.push_back(p);
    full[i].points = kept;
  }
  const auto cal = exact_calibration(s);
  const LaserPlaneResult a = calibrate_laser_plane(cal, full);
  const LaserPlaneResult b = calibrate_laser_plane(cal, roi);
  EXPECT_EQ(a.summary.num_points, b.summary.num_points);
  EXPECT_LT((a.plane_in_cam.normal - b.plane_in_cam.normal).norm(), 1e-12);
  EXPECT_NEAR(a.plane_in_cam.d, b.plane_in_cam.d, 1e-10);
}

// ---- (e) Bad input --------------------------------------------------------------------------

template <typename E, typename Fn>
void expect_error(Fn fn, std::initializer_list<const char*> parts) {
  try {
    fn();
    ADD_FAILURE() << "expected an error";
  } catch (const E& e) {
    for (const char* p : parts) EXPECT_THAT(e.what(), HasSubstr(p));
  }
}

struct BadInputFixture : ::testing::Test {
  void SetUp() override {
    scene = pinhole_scene(4, 17);
    Rng rng(1);
    stripes = synth_stripes(scene, scene.poses, StripeSynth{}, rng);
    calibration = exact_calibration(scene);
  }
  Scene scene;
  std::vector<LaserStripeView> stripes;
  CameraCalibrationResult calibration;
};

TEST_F(BadInputFixture, ViewWithoutStripeIsSkippedWithAWarningNamingIt) {
  stripes[2].points.clear();
  const LaserPlaneResult r = calibrate_laser_plane(calibration, stripes);
  EXPECT_EQ(r.summary.num_views, 3);
  ASSERT_EQ(r.summary.warnings.size(), 1u);
  EXPECT_THAT(r.summary.warnings[0], HasSubstr("skipped synthetic_2_laser.png: no stripe found"));
}

TEST_F(BadInputFixture, TooFewUsableViewsNameTheSkippedOnes) {
  stripes[0].points.clear();
  stripes[1].points.clear();
  stripes[2].points.resize(5);
  expect_error<InputError>([&] { (void)calibrate_laser_plane(calibration, stripes); },
                           {"too few laser views: 1 of 4", "synthetic_0_laser.png (no stripe",
                            "synthetic_2_laser.png (only 5 usable", "min_views"});
}

TEST_F(BadInputFixture, StripeOffTheTargetIsNotUsed) {
  // View 3's stripe 1000 px (~8 mm on the target) lower: its points miss the target region.
  std::vector<StripePoint> moved;
  for (StripePoint p : stripes[3].points) {
    p.v += 1000;
    if (p.v < scene.camera.height - 1) moved.push_back(p);
  }
  stripes[3].points = moved;
  const LaserPlaneResult r = calibrate_laser_plane(calibration, stripes);
  EXPECT_EQ(r.summary.num_views, 3);
  EXPECT_THAT(r.summary.warnings.at(0), HasSubstr("off the target"));
}

TEST_F(BadInputFixture, ViewWithoutCameraPoseIsNamed) {
  stripes[1].target_image = "view_99.png";
  expect_error<InputError>(
      [&] { (void)calibrate_laser_plane(calibration, stripes); },
      {"synthetic_1_laser.png", "'view_99.png' has no camera pose", "synthetic_0.png"});
}

TEST_F(BadInputFixture, ImageSizeMismatchAndBadRoiAreNamed) {
  stripes[2].image_width = 1920;
  stripes[2].image_height = 1080;
  expect_error<InputError>([&] { (void)calibrate_laser_plane(calibration, stripes); },
                           {"synthetic_2_laser.png", "1920x1080 px", "2456x2058 px", "Roi"});
  stripes[2].roi = Roi{1000, 1000, 1920, 1080};
  expect_error<InputError>([&] { (void)calibrate_laser_plane(calibration, stripes); },
                           {"synthetic_2_laser.png", "not inside the 2456x2058 px sensor"});
  stripes[2].roi = Roi{0, 0, 1000, 1000};
  expect_error<InputError>([&] { (void)calibrate_laser_plane(calibration, stripes); },
                           {"synthetic_2_laser.png", "its ROI is 1000x1000 px"});
}

TEST_F(BadInputFixture, BadPointsAreNamed) {
  stripes[1].points[3].v = std::nan("");
  expect_error<InputError>([&] { (void)calibrate_laser_plane(calibration, stripes); },
                           {"synthetic_1_laser.png: stripe point 3", "non-finite"});
  stripes[1].points[3].v = 5000;
  expect_error<InputError>([&] { (void)calibrate_laser_plane(calibration, stripes); },
                           {"synthetic_1_laser.png: stripe point 3", "outside"});
}

TEST_F(BadInputFixture, OneLineOnlyIsDegenerate) {
  // Two laser images of the same pose: one line, the plane may rotate about it.
  stripes[1] = stripes[0];
  stripes[1].name = "again_laser.png";
  stripes.resize(2);
  expect_error<NumericalError>([&] { (void)calibrate_laser_plane(calibration, stripes); },
                               {"nearly on one line", "min_spread_ratio"});
}

TEST_F(BadInputFixture, InvalidOptionsAndCalibrationNameTheField) {
  LaserPlaneOptions o;
  o.min_views = 1;
  expect_error<InputError>([&] { (void)calibrate_laser_plane(calibration, stripes, o); },
                           {"laser plane options", "min_views"});
  o = {};
  o.outlier_threshold = 1.0;
  expect_error<InputError>([&] { (void)calibrate_laser_plane(calibration, stripes, o); },
                           {"outlier_threshold"});
  o = {};
  o.stripe.min_snr = -1;
  expect_error<InputError>([&] { (void)calibrate_laser_plane(calibration, stripes, o); },
                           {"laser plane options", "stripe options"});
  o = {};
  o.telecentric_sheet_direction_hint = Eigen::Vector3d::Zero();
  expect_error<InputError>([&] { (void)calibrate_laser_plane(calibration, stripes, o); },
                           {"telecentric_sheet_direction_hint"});
  CameraCalibrationResult bad = calibration;
  bad.camera_covariance.resize(3, 3);
  expect_error<InputError>([&] { (void)calibrate_laser_plane(bad, stripes); },
                           {"camera_covariance", "9x9"});
  bad = calibration;
  bad.views.clear();
  expect_error<InputError>([&] { (void)calibrate_laser_plane(bad, stripes); }, {"no views"});
}

TEST_F(BadInputFixture, OutliersAreRejectedAndJsonHoldsTheResult) {
  // 10 gross outliers (a reflection 8 px off the line) in view 0.
  for (int k = 0; k < 10; ++k) stripes[0].points[100 + 7 * k].v += 8.0;
  const LaserPlaneResult r = calibrate_laser_plane(calibration, stripes);
  EXPECT_EQ(r.summary.rejected_outliers, 10);
  EXPECT_EQ(r.views[0].rejected_outliers, 10);
  EXPECT_LT((r.plane_in_cam.normal - scene.plane.normal).norm(), kExactTol);
  const Json j = to_json(r);
  EXPECT_EQ(j.at("schema"), "tracemet.laser_plane_calibration/1");
  EXPECT_EQ(j.at("laser_plane").at("d_mm").get<double>(), r.plane_in_cam.d);
  EXPECT_EQ(j.at("covariance_normal_d").size(), 4u);
  EXPECT_EQ(j.at("views").size(), 4u);
  EXPECT_EQ(j.at("views")[0].at("rejected").at("outliers"), 10);
  EXPECT_EQ(j.at("options").at("outlier_threshold"), 5.0);
}

}  // namespace
}  // namespace tracemet
