// Tests of the telecentric camera calibration (calib/telecentric.h) on synthetic views: exact
// recovery without noise, parameters within their reported σ of truth with noise and a Monte
// Carlo check of those σ, the closed-form initialisation, the mirror ambiguity, the pitch
// uncertainty, the JSON output and each bad-input case. The end-to-end test on images rendered
// by the virtual scanner is tests/sim/telecentric_calibration_test.cpp.
#include "calib/telecentric.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include "calib_synth.h"
#include "core/error.h"
#include "core/json_reader.h"
#include "test_util.h"

namespace tracemet {
namespace {

using test::make_target;
using test::synthesize;
using test::ViewGeometry;
using ::testing::HasSubstr;

// ---- Tolerances -----------------------------------------------------------------------------
// Noise-free views: the brief's bound. Measured: 5e-14 (m), 7e-11 (u0, v0), 2e-11 (k1),
// 2e-9 (k2, the least observable) relative.
constexpr double kNoiseFreeRelTol = 1e-6;
// Noise-free poses (rad, mm): measured worst 7.4e-10 (the solver stops at 1e-12 relative cost).
constexpr double kNoiseFreePoseTol = 1e-8;
// Every estimated parameter within this many of its own σ (issue acceptance; with <= 7
// parameters and Gaussian errors a false failure has probability ~7 · 6e-5).
constexpr double kMaxNormalisedError = 4.0;
// Poses: 5 values x 14 views are compared, so 5σ for the same false-failure rate.
constexpr double kMaxNormalisedPoseError = 5.0;
// The a-posteriori σ from ~2400 residuals: relative standard error 1/sqrt(2·dof) ≈ 1.5 %
// (measured ratio 0.996).
constexpr double kSigmaRatioTol = 0.10;
// Monte Carlo: the brief's acceptance band for the std of the normalised errors. With 30
// trials the sample std of standard-normal errors is 1 ± 0.13, so the band is only -2.3σ/+3σ
// wide (a ~1 % false failure per parameter; the first seed tried gave 0.64 for u0, while 300
// trials of the same set gave 1.00 / 0.95 / 0.99 for m / u0 / v0). 60 trials (1 ± 0.09, band
// > 3.3σ) cost 1.6 s; measured 1.01 / 0.93 / 1.09.
constexpr double kMcStdMin = 0.7;
constexpr double kMcStdMax = 1.4;
constexpr int kMcTrials = 60;
// Closed form without distortion and noise is exact (rounding only); the bound leaves room
// for other compilers.
constexpr double kClosedFormExactTol = 1e-10;
// Closed form on distorted views: it has no distortion, so its errors are bounded by what the
// distortion does at the target point farthest from the axis, r_max (from the truth, in the
// test): the local scale of r(1 + k1 r²) is 1 + 3 k1 r² radially and 1 + k1 r² tangentially,
// so |Δm|/m <= 3|k1|·r_max²; their difference 2|k1|·r_max² looks like a change of cos(tilt),
// so the rotation error <= 2|k1|·r_max² / sin(min tilt); (tx, ty) are off by the start of
// (u0, v0) at the image centre, |Δ(u0, v0)|/m, plus the distortion displacement |k1|·r_max³.
// 0.05 px of noise adds < 1e-5 to each. Measured values are printed next to the bounds.
// Mirror: the two branches project to the same pixels up to rounding of R(ω).
constexpr double kMirrorImageTolPx = 1e-9;

// ---- Scenario -------------------------------------------------------------------------------

// The seed 000 system: IGV-B2520M (2456 x 2058, 3.45 µm) behind a 0.4269x telecentric lens,
// m = 0.4269 / 0.00345 px/mm, with the axis off the image centre and a barrel distortion of
// about 0.3 % at 10 mm from the axis (2.9 px); k2 adds 0.05 px there.
Camera truth_camera() {
  return make_telecentric_camera(2456, 2058, 0.4269 / 0.00345, 1241.3, 1019.8, -3e-5, 3e-9);
}

// 8 x 11 chessboard corners at 1 mm pitch: a 10 x 7 mm target in the 19.8 x 16.6 mm field.
Target small_board() { return make_target(TargetType::kChessboard, 8, 11, 1.0); }

ViewGeometry telecentric_geometry(int num_views) {
  ViewGeometry g;
  g.num_views = num_views;
  g.min_tilt_rad = 0.17;  // 10°..40°, as the virtual scanner's calibration preset
  g.max_tilt_rad = 0.70;
  g.max_roll_rad = 0.5;
  g.margin_px = 10;
  return g;
}

// Poses cam_from_target for a telecentric camera (calib_synth.h's random_poses places targets
// on rays through the projection centre, which a telecentric camera does not have): the target
// centre on the back-projected ray of a random pixel in the central 70 % of the image, so that
// the views cover the field (the distortion, and through it (u0, v0), is seen), at a random
// depth (which the image does not depend on). `fill` and the distance factors are unused.
std::vector<AngleAxisPose> telecentric_poses(const Camera& camera, const Target& target,
                                             const ViewGeometry& g, Rng& rng) {
  const auto pts = object_points(target);
  const Eigen::Vector3d centre = test::target_centre(target);
  std::vector<AngleAxisPose> poses;
  for (int attempt = 0; static_cast<int>(poses.size()) < g.num_views; ++attempt) {
    if (attempt > 100000) throw std::runtime_error("telecentric_poses: cannot place the target");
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
    const double u = camera.width * (0.15 + 0.7 * rng.uniform());
    const double v = camera.height * (0.15 + 0.7 * rng.uniform());
    const double z = 5 * (2 * rng.uniform() - 1);
    const auto ray = back_project(camera, Eigen::Vector2d(u, v));
    if (!ray) continue;
    Eigen::Isometry3d cam_from_target = Eigen::Isometry3d::Identity();
    cam_from_target.linear() = r;
    cam_from_target.translation() = ray->origin + z * ray->direction - r * centre;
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

// The truth pose as the calibration reports it: on the documented branch, tz = 0.
AngleAxisPose reported_form(const AngleAxisPose& truth) {
  AngleAxisPose p =
      on_telecentric_branch(truth.rotation()) ? truth : mirror_telecentric_pose(truth);
  p.translation_mm.z() = 0;
  return p;
}

struct Views {
  std::vector<AngleAxisPose> poses;
  std::vector<TargetDetection> detections;
};

Views make_views(const Camera& camera, const Target& target, const ViewGeometry& g, double noise_px,
                 std::uint64_t seed) {
  Rng geometry_rng(seed);
  Rng noise_rng(seed ^ 0x9e3779b97f4a7c15ULL);
  Views v;
  v.poses = telecentric_poses(camera, target, g, geometry_rng);
  v.detections = synthesize(camera, target, v.poses, noise_px, 0.05, noise_rng);
  return v;
}

TelecentricCalibrationOptions estimate_k1_k2() {
  TelecentricCalibrationOptions o;
  o.estimate_k2 = true;
  return o;
}

template <typename E>
std::string error_message(const std::function<void()>& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected exception not thrown";
  return "";
}

// ---- (a) Noise-free recovery ----------------------------------------------------------------

TEST(TelecentricCalibration, NoiseFreeViewsRecoverTheTruth) {
  const Camera truth = truth_camera();
  const Target target = small_board();
  const Views v =
      make_views(truth, target, telecentric_geometry(10), 0.0, test::seed_from_test_name());
  const TelecentricCalibrationResult r =
      calibrate_telecentric(target, v.detections, estimate_k1_k2());
  EXPECT_THAT(r.summary.termination, HasSubstr("CONVERGENCE"));
  EXPECT_TRUE(r.summary.warnings.empty());
  ASSERT_EQ(r.num_views(), 10);
  EXPECT_EQ(r.camera.model, CameraModel::kTelecentric);
  EXPECT_EQ(r.camera.width, truth.width);
  // 4 intrinsics (m, u0, v0, k1, k2: xd, yd held) + 5 per view.
  EXPECT_EQ(r.num_free_params, 5 + 5 * 10);
  const auto& names = param_names(CameraModel::kTelecentric);
  for (int i = 0; i < 7; ++i) {
    if (truth.params[i] == 0) {  // xd, yd: held at 0
      EXPECT_EQ(r.camera.params[i], 0.0) << names[i];
      continue;
    }
    const double rel = std::abs(r.camera.params[i] / truth.params[i] - 1);
    std::printf("  %-12s true %+.10e est %+.10e rel %.1e\n", names[i].c_str(), truth.params[i],
                r.camera.params[i], rel);
    EXPECT_LE(rel, kNoiseFreeRelTol) << names[i];
  }
  double worst = 0;
  for (int i = 0; i < r.num_views(); ++i) {
    const Vector6d err =
        r.views[i].cam_from_target.to_vector() - reported_form(v.poses[i]).to_vector();
    worst = std::max(worst, err.cwiseAbs().maxCoeff());
    EXPECT_EQ(r.views[i].cam_from_target.translation_mm.z(), 0.0);
    EXPECT_TRUE(on_telecentric_branch(r.views[i].cam_from_target.rotation()));
  }
  std::printf("  worst pose error %.1e, rms %.1e px, %d iterations\n", worst, r.rms_px,
              r.summary.iterations);
  EXPECT_LE(worst, kNoiseFreePoseTol);
}

// ---- (b) Noise: parameters within their σ, and the σ checked by Monte Carlo -----------------

TEST(TelecentricCalibration, NoisyViewsParametersWithinReportedSigmaOfTruth) {
  const Camera truth = truth_camera();
  const Target target = small_board();
  constexpr double kNoisePx = 0.05;
  const Views v =
      make_views(truth, target, telecentric_geometry(14), kNoisePx, test::seed_from_test_name());
  const TelecentricCalibrationResult r =
      calibrate_telecentric(target, v.detections, estimate_k1_k2());
  const Eigen::VectorXd sigma = r.camera_sigma();
  const auto& names = param_names(CameraModel::kTelecentric);
  std::printf("%d views, rms %.4f px, sigma %.4f px (injected %.3f), initial rms %.3f px, %d it\n",
              r.num_views(), r.rms_px, r.sigma_px, kNoisePx, r.summary.initial_rms_px,
              r.summary.iterations);
  for (int i = 0; i < 7; ++i) {
    const double err = r.camera.params[i] - truth.params[i];
    if (sigma[i] == 0) {
      EXPECT_EQ(err, 0.0) << names[i];
      continue;
    }
    std::printf("  %-12s true %+.6e est %+.6e sigma %.3e err/sigma %+.2f\n", names[i].c_str(),
                truth.params[i], r.camera.params[i], sigma[i], err / sigma[i]);
    EXPECT_LE(std::abs(err) / sigma[i], kMaxNormalisedError) << names[i];
  }
  EXPECT_NEAR(r.sigma_px / kNoisePx, 1.0, kSigmaRatioTol);
  double worst_pose = 0;
  for (int i = 0; i < r.num_views(); ++i) {
    const Vector6d err =
        r.views[i].cam_from_target.to_vector() - reported_form(v.poses[i]).to_vector();
    for (int k = 0; k < 5; ++k) {
      const double s = std::sqrt(r.views[i].pose_covariance(k, k));
      ASSERT_GT(s, 0);
      worst_pose = std::max(worst_pose, std::abs(err[k]) / s);
    }
    // tz is not a parameter: zero row and column.
    EXPECT_EQ(r.views[i].pose_covariance.row(5).norm(), 0.0);
    EXPECT_EQ(r.views[i].pose_covariance.col(5).norm(), 0.0);
    EXPECT_EQ(r.views[i].camera_pose_covariance.col(5).norm(), 0.0);
  }
  std::printf("  worst pose error %.2f sigma\n", worst_pose);
  EXPECT_LE(worst_pose, kMaxNormalisedPoseError);
}

// The reported σ of m, u0, v0 against their spread over noise draws (same poses, 30 seeds).
TEST(TelecentricCalibration, MonteCarloNormalisedErrorsHaveUnitSpread) {
  const Camera truth = truth_camera();
  const Target target = small_board();
  constexpr double kNoisePx = 0.05;
  Rng geometry_rng(test::seed_from_test_name());
  const auto poses = telecentric_poses(truth, target, telecentric_geometry(12), geometry_rng);
  const int params[] = {0, 1, 2};  // m, u0, v0
  double sum[3] = {0, 0, 0}, sum_sq[3] = {0, 0, 0};
  for (int trial = 0; trial < kMcTrials; ++trial) {
    Rng noise_rng(test::seed_from_test_name() + 1 + trial);
    const auto detections = synthesize(truth, target, poses, kNoisePx, 0.05, noise_rng);
    const TelecentricCalibrationResult r =
        calibrate_telecentric(target, detections, estimate_k1_k2());
    const Eigen::VectorXd sigma = r.camera_sigma();
    for (int k = 0; k < 3; ++k) {
      const int i = params[k];
      const double z = (r.camera.params[i] - truth.params[i]) / sigma[i];
      sum[k] += z;
      sum_sq[k] += z * z;
    }
  }
  for (int k = 0; k < 3; ++k) {
    const double mean = sum[k] / kMcTrials;
    const double std_dev = std::sqrt((sum_sq[k] - kMcTrials * mean * mean) / (kMcTrials - 1));
    std::printf("  %-12s normalised error: mean %+.3f std %.3f over %d trials\n",
                param_names(CameraModel::kTelecentric)[params[k]].c_str(), mean, std_dev,
                kMcTrials);
    EXPECT_GE(std_dev, kMcStdMin);
    EXPECT_LE(std_dev, kMcStdMax);
  }
}

// ---- (c) Closed form ------------------------------------------------------------------------

TEST(TelecentricClosedForm, ExactWithoutDistortionAndNoise) {
  const Camera truth = make_telecentric_camera(2456, 2058, 0.4269 / 0.00345, 1227.5, 1028.5);
  const Target target = small_board();
  const Views v =
      make_views(truth, target, telecentric_geometry(6), 0.0, test::seed_from_test_name());
  const TelecentricClosedForm cf = telecentric_closed_form(target, v.detections);
  EXPECT_LE(std::abs(cf.camera.params[0] / truth.params[0] - 1), kClosedFormExactTol);
  // The truth (u0, v0) is the image centre, where the closed form puts it.
  EXPECT_EQ(cf.camera.params[1], truth.params[1]);
  EXPECT_EQ(cf.camera.params[2], truth.params[2]);
  ASSERT_EQ(cf.views.size(), 6u);
  for (std::size_t i = 0; i < cf.views.size(); ++i) {
    const AngleAxisPose expected = reported_form(v.poses[i]);
    EXPECT_LE((cf.views[i].cam_from_target.angle_axis - expected.angle_axis).norm(),
              kClosedFormExactTol);
    EXPECT_LE((cf.views[i].cam_from_target.translation_mm - expected.translation_mm).norm(),
              kClosedFormExactTol * 10);  // mm; |t| ~ 10 mm
    const double true_tilt = std::acos(v.poses[i].rotation()(2, 2));
    EXPECT_NEAR(cf.views[i].tilt_rad, true_tilt, kClosedFormExactTol);
    EXPECT_LE(cf.views[i].affine_rms_px, 1e-9);
  }
  EXPECT_LE(cf.rms_px, 1e-9);
}

TEST(TelecentricClosedForm, CloseToTruthOnDistortedNoisyViews) {
  const Camera truth = truth_camera();
  const Target target = small_board();
  const Views v =
      make_views(truth, target, telecentric_geometry(14), 0.05, test::seed_from_test_name());
  const TelecentricClosedForm cf = telecentric_closed_form(target, v.detections);
  // r_max: the farthest target point from the distortion centre (the axis), mm.
  double r_max = 0;
  for (const auto& pose : v.poses)
    for (const auto& p : object_points(target))
      r_max = std::max(r_max, (pose.isometry() * p).head<2>().norm());
  const double k1 = std::abs(truth.params[3]);
  const double m = truth.params[0];
  const double m_tol = 3 * k1 * r_max * r_max;
  const double rot_tol = 2 * k1 * r_max * r_max / std::sin(telecentric_geometry(14).min_tilt_rad);
  const Eigen::Vector2d start_offset_px(truth.params[1] - cf.camera.params[1],
                                        truth.params[2] - cf.camera.params[2]);
  const double trans_tol = start_offset_px.norm() / m + k1 * r_max * r_max * r_max;
  const double m_rel = std::abs(cf.camera.params[0] / m - 1);
  double rot = 0, trans = 0;
  for (std::size_t i = 0; i < cf.views.size(); ++i) {
    const AngleAxisPose expected = reported_form(v.poses[i]);
    EXPECT_TRUE(on_telecentric_branch(cf.views[i].cam_from_target.rotation()));
    EXPECT_EQ(cf.views[i].cam_from_target.translation_mm.z(), 0.0);
    rot = std::max(rot, (cf.views[i].cam_from_target.angle_axis - expected.angle_axis).norm());
    trans = std::max(trans,
                     (cf.views[i].cam_from_target.translation_mm - expected.translation_mm).norm());
  }
  std::printf(
      "closed form (r_max %.2f mm): |dm|/m %.2e (bound %.2e), max rotation error "
      "%.2e rad (bound %.2e), max translation error %.3f mm (bound %.3f), rms %.3f px\n",
      r_max, m_rel, m_tol, rot, rot_tol, trans, trans_tol, cf.rms_px);
  EXPECT_LE(m_rel, m_tol);
  EXPECT_LE(rot, rot_tol);
  EXPECT_LE(trans, trans_tol);
  // And the refinement starts from it: its initial RMS is the closed form's.
  const TelecentricCalibrationResult r =
      calibrate_telecentric(target, v.detections, estimate_k1_k2());
  EXPECT_DOUBLE_EQ(r.summary.initial_rms_px, cf.rms_px);
  EXPECT_LT(r.rms_px, cf.rms_px);
}

// ---- (d) Mirror ambiguity -------------------------------------------------------------------

TEST(TelecentricMirror, PlusAndMinusTiltGiveTheSameImagesAndTheDocumentedBranch) {
  const Camera truth = truth_camera();
  const Target target = small_board();
  const Views v =
      make_views(truth, target, telecentric_geometry(8), 0.0, test::seed_from_test_name());
  // One view explicitly: tilted by +θ about the x axis, and by −θ.
  const double theta = 0.4;
  Eigen::Isometry3d plus = Eigen::Isometry3d::Identity();
  plus.linear() = Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitY()).toRotationMatrix();
  plus.translation() = Eigen::Vector3d(-4.0, -2.5, 3.0);
  Eigen::Isometry3d minus = plus;
  minus.linear() = Eigen::AngleAxisd(-theta, Eigen::Vector3d::UnitY()).toRotationMatrix();
  minus.translation().z() = -3.0;
  const AngleAxisPose p_plus = AngleAxisPose::from_isometry(plus);
  const AngleAxisPose p_minus = AngleAxisPose::from_isometry(minus);
  // The library's mirror of +θ is −θ.
  EXPECT_LE((mirror_telecentric_pose(p_plus).to_vector() - p_minus.to_vector()).norm(), 1e-15);
  Rng no_noise(1);
  const auto img_plus = synthesize(truth, target, {p_plus}, 0.0, 0.05, no_noise);
  const auto img_minus = synthesize(truth, target, {p_minus}, 0.0, 0.05, no_noise);
  double worst = 0;
  for (int k = 0; k < target.num_points(); ++k)
    worst = std::max(
        worst,
        (img_plus[0].image_points_px[k] - img_minus[0].image_points_px[k]).cwiseAbs().maxCoeff());
  EXPECT_LE(worst, kMirrorImageTolPx);
  // Rotating +θ about y: the target normal leans to +x, the documented branch; −θ is not.
  EXPECT_TRUE(on_telecentric_branch(p_plus.rotation()));
  EXPECT_FALSE(on_telecentric_branch(p_minus.rotation()));

  // Calibrating with either image of that pose (and the same other views) gives the same
  // result, on the +θ branch.
  auto with_plus = v.detections, with_minus = v.detections;
  with_plus.push_back(img_plus[0]);
  with_minus.push_back(img_minus[0]);
  const auto a = calibrate_telecentric(target, with_plus, estimate_k1_k2());
  const auto b = calibrate_telecentric(target, with_minus, estimate_k1_k2());
  EXPECT_LE((a.camera.params - b.camera.params).norm(), 1e-9 * a.camera.params.norm());
  const AngleAxisPose got = b.views.back().cam_from_target;
  EXPECT_LE((got.angle_axis - p_plus.angle_axis).norm(), kNoiseFreePoseTol);
  EXPECT_LE((got.translation_mm.head<2>() - p_plus.translation_mm.head<2>()).norm(),
            kNoiseFreePoseTol);
  // Every view, whatever the sign of its true tilt, is on the documented branch.
  int mirrored_truths = 0;
  for (int i = 0; i < a.num_views(); ++i) {
    EXPECT_TRUE(on_telecentric_branch(a.views[i].cam_from_target.rotation())) << i;
    if (i < static_cast<int>(v.poses.size()) && !on_telecentric_branch(v.poses[i].rotation()))
      ++mirrored_truths;
  }
  EXPECT_GT(mirrored_truths, 0) << "the test must include views whose truth is the other branch";

  // mirror_telecentric_view: an exact involution; the covariance follows ω ↦ (−ωx, −ωy, ωz).
  const CalibratedView& view = a.views.front();
  const CalibratedView m = mirror_telecentric_view(view);
  EXPECT_FALSE(on_telecentric_branch(m.cam_from_target.rotation()));
  EXPECT_EQ(m.pose_covariance.diagonal(), view.pose_covariance.diagonal());
  EXPECT_EQ(m.pose_covariance(0, 2), -view.pose_covariance(0, 2));
  EXPECT_EQ(m.pose_covariance(0, 1), view.pose_covariance(0, 1));
  EXPECT_EQ(m.camera_pose_covariance.col(0), -view.camera_pose_covariance.col(0));
  const CalibratedView back = mirror_telecentric_view(m);
  EXPECT_EQ(back.cam_from_target.to_vector(), view.cam_from_target.to_vector());
  EXPECT_EQ(back.pose_covariance, view.pose_covariance);
}

// ---- Pitch uncertainty ----------------------------------------------------------------------

// The images do not change when the target is scaled by s and m, k1, k2, (xd, yd), (tx, ty) by
// 1/s, 1/s², 1/s⁴, s, s: the rank-one covariance term must follow exactly that direction.
TEST(TelecentricCalibration, PitchUncertaintyFollowsTheScaleInvariance) {
  const Camera truth = truth_camera();
  const Target target = small_board();
  const Views v =
      make_views(truth, target, telecentric_geometry(8), 0.05, test::seed_from_test_name());
  Target uncertain = target;
  uncertain.u_pitch_mm = 2e-4;  // 2e-4 relative
  const auto a = calibrate_telecentric(target, v.detections, estimate_k1_k2());
  const auto b = calibrate_telecentric(uncertain, v.detections, estimate_k1_k2());
  EXPECT_EQ(a.camera.params, b.camera.params);
  // A calibration with the pitch scaled by (1 + ε) moves the parameters along g·ε.
  constexpr double kEps = 1e-4;
  Target scaled = target;
  scaled.pitch_mm *= 1 + kEps;
  const auto c = calibrate_telecentric(scaled, v.detections, estimate_k1_k2());
  const Eigen::VectorXd g = (c.camera.params - a.camera.params) / kEps;
  // Expected g = [−m, 0, 0, −2 k1, −4 k2, 0, 0] to first order in ε.
  EXPECT_NEAR(g[0] / -a.camera.params[0], 1.0, 1e-3);
  EXPECT_NEAR(g[1], 0.0, 1e-6);
  EXPECT_NEAR(g[3] / (-2 * a.camera.params[3]), 1.0, 1e-3);
  EXPECT_NEAR(g[4] / (-4 * a.camera.params[4]), 1.0, 1e-3);
  const Eigen::MatrixXd added = b.camera_covariance - a.camera_covariance;
  const Eigen::MatrixXd expected = 4e-8 * g * g.transpose();
  EXPECT_LE((added - expected).norm(), 2e-3 * expected.norm());
  // (u0, v0) and the rotations do not depend on the pitch.
  EXPECT_EQ(added(1, 1), 0.0);
  EXPECT_EQ(added(2, 2), 0.0);
  for (int i = 0; i < a.num_views(); ++i) {
    const Eigen::Matrix<double, 6, 6> dp = b.views[i].pose_covariance - a.views[i].pose_covariance;
    EXPECT_EQ((dp.topLeftCorner<3, 3>().norm()), 0.0);
    const Eigen::Vector2d t = a.views[i].cam_from_target.translation_mm.head<2>();
    EXPECT_LE((dp.block<2, 2>(3, 3) - 4e-8 * t * t.transpose()).norm(), 1e-12 * t.squaredNorm());
    const Eigen::Vector2d dt =
        (c.views[i].cam_from_target.translation_mm - a.views[i].cam_from_target.translation_mm)
            .head<2>() /
        kEps;
    EXPECT_LE((dt - t).norm(), 1e-3 * t.norm());
  }
}

// ---- Options and JSON -----------------------------------------------------------------------

// fix_principal_point: (u0, v0) at the image centre, the distortion centre estimated instead.
// The two parametrisations describe the same camera: the image of the distortion centre
// (u0, v0) + m·(xd, yd) agrees, and so do m and k1.
TEST(TelecentricCalibration, FixedPrincipalPointEstimatesTheDistortionCentreInstead) {
  const Camera truth = truth_camera();
  const Target target = small_board();
  const Views v =
      make_views(truth, target, telecentric_geometry(10), 0.0, test::seed_from_test_name());
  TelecentricCalibrationOptions o = estimate_k1_k2();
  o.fix_principal_point = true;
  const auto r = calibrate_telecentric(target, v.detections, o);
  const Eigen::VectorXd& p = r.camera.params;
  EXPECT_EQ(p[1], (2456 - 1) * 0.5);
  EXPECT_EQ(p[2], (2058 - 1) * 0.5);
  EXPECT_NEAR(p[1] + p[0] * p[5], truth.params[1], 1e-6);
  EXPECT_NEAR(p[2] + p[0] * p[6], truth.params[2], 1e-6);
  EXPECT_NEAR(p[0] / truth.params[0], 1.0, kNoiseFreeRelTol);
  EXPECT_NEAR(p[3] / truth.params[3], 1.0, kNoiseFreeRelTol);
  EXPECT_EQ(r.camera_covariance.row(1).norm(), 0.0);
  EXPECT_EQ(r.num_free_params, 5 + 5 * 10);  // m, k1, k2, xd, yd
}

TEST(TelecentricCalibration, JsonHoldsTheTelecentricModelAndPoseConvention) {
  const Camera truth = truth_camera();
  const Target target = small_board();
  auto v = make_views(truth, target, telecentric_geometry(6), 0.05, test::seed_from_test_name());
  for (std::size_t i = 0; i < v.detections.size(); ++i)
    v.detections[i].image_sha256 = std::string(63, 'a') + std::to_string(i);
  const auto r = calibrate_telecentric(target, v.detections);
  const Json j = parse_json(dump_json(to_json(r)), "calibration");
  EXPECT_EQ(j.at("schema"), "tracemet.camera_calibration/1");
  const Camera back = camera_from_json(j.at("camera"), "calibration: camera");
  EXPECT_EQ(back.model, CameraModel::kTelecentric);
  EXPECT_EQ(back.params, r.camera.params);
  EXPECT_EQ(j.at("param_names").get<std::vector<std::string>>(),
            param_names(CameraModel::kTelecentric));
  EXPECT_EQ(j.at("camera_covariance").size(), 7u);
  EXPECT_EQ(j.at("camera_sigma").at("m_px_per_mm").get<double>(), r.camera_sigma()[0]);
  EXPECT_EQ(j.at("options").at("model"), "telecentric");
  EXPECT_EQ(j.at("options").at("min_tilt_rad").get<double>(), 0.05);
  EXPECT_EQ(j.at("pose_convention").at("tz_mm").get<double>(), 0.0);
  EXPECT_EQ(j.at("pose_convention").at("tz_observable"), false);
  EXPECT_EQ(j.at("num_free_params"), 4 + 5 * 6);  // default: m, u0, v0, k1
  EXPECT_EQ(j.at("views")[2].at("sha256"), v.detections[2].image_sha256);
  EXPECT_EQ(j.at("views")[2].at("cam_from_target").at("translation_mm")[2].get<double>(), 0.0);
  for (int k = 0; k < 6; ++k)
    EXPECT_EQ(j.at("views")[2].at("pose_covariance")[5][k].get<double>(), 0.0);
  EXPECT_GT(j.at("summary").at("initial_rms_px").get<double>(), 0.0);
  // The id hashes the content, not the date.
  TelecentricCalibrationResult later = r;
  later.date_utc = "2099-01-01T00:00:00Z";
  EXPECT_EQ(to_json(later).at("id"), j.at("id"));
  later.camera.params[0] += 1e-9;
  EXPECT_NE(to_json(later).at("id"), j.at("id"));
}

// ---- (f) Bad input --------------------------------------------------------------------------

std::vector<TargetDetection> good_views(int num_views, std::uint64_t seed) {
  return make_views(truth_camera(), small_board(), telecentric_geometry(num_views), 0.05, seed)
      .detections;
}

TEST(TelecentricInput, TooFewViewsNamesTheMissingImages) {
  auto views = good_views(5, test::seed_from_test_name());
  views[1].found = false;
  views[1].image_points_px.clear();
  views[3].found = false;
  views[3].image_points_px.clear();
  const std::string msg =
      error_message<InputError>([&] { (void)calibrate_telecentric(small_board(), views); });
  EXPECT_THAT(msg, HasSubstr("too few calibration views"));
  EXPECT_THAT(msg, HasSubstr("found in 3 of 5"));
  EXPECT_THAT(msg, HasSubstr("min_views"));
  EXPECT_THAT(msg, HasSubstr(views[1].image_name));
  EXPECT_THAT(msg, HasSubstr(views[3].image_name));
}

TEST(TelecentricInput, ViewWithoutTargetIsSkippedWithWarning) {
  auto views = good_views(6, test::seed_from_test_name());
  views[2].found = false;
  views[2].image_points_px.clear();
  views[2].message = views[2].image_name + ": target 'test_target' not found";
  const auto r = calibrate_telecentric(small_board(), views);
  EXPECT_EQ(r.num_views(), 5);
  ASSERT_EQ(r.summary.warnings.size(), 1u);
  EXPECT_THAT(r.summary.warnings[0], HasSubstr("skipped " + views[2].image_name));
  for (const auto& v : r.views) EXPECT_NE(v.image_name, views[2].image_name);
}

TEST(TelecentricInput, WrongPointCountIsRejected) {
  auto views = good_views(5, test::seed_from_test_name());
  views[2].image_points_px.pop_back();
  const std::string msg =
      error_message<InputError>([&] { (void)calibrate_telecentric(small_board(), views); });
  EXPECT_THAT(msg, HasSubstr(views[2].image_name + ": detection has 87 points"));
  EXPECT_THAT(msg, HasSubstr("has 88"));
}

TEST(TelecentricInput, ImagesOfDifferentSizesAreRejected) {
  auto views = good_views(5, test::seed_from_test_name());
  views[4].image_width = 1280;
  views[4].image_height = 1024;
  const std::string msg =
      error_message<InputError>([&] { (void)calibrate_telecentric(small_board(), views); });
  EXPECT_THAT(msg, HasSubstr("different sizes"));
  EXPECT_THAT(msg, HasSubstr(views[0].image_name + " is 2456x2058"));
  EXPECT_THAT(msg, HasSubstr(views[4].image_name + " is 1280x1024"));
}

TEST(TelecentricInput, NonTelecentricModelAndInvalidOptionsNameTheField) {
  const auto views = good_views(5, test::seed_from_test_name());
  TelecentricCalibrationOptions o;
  o.model = CameraModel::kPinhole;
  EXPECT_THAT(
      error_message<InputError>([&] { (void)calibrate_telecentric(small_board(), views, o); }),
      HasSubstr("model must be telecentric"));
  o = {};
  o.estimate_k1 = false;
  EXPECT_THAT(
      error_message<InputError>([&] { (void)calibrate_telecentric(small_board(), views, o); }),
      HasSubstr("fix_principal_point must be true"));
  o = {};
  o.min_views = 0;
  EXPECT_THAT(
      error_message<InputError>([&] { (void)calibrate_telecentric(small_board(), views, o); }),
      HasSubstr("min_views must be >= 1"));
  o = {};
  o.min_tilt_rad = 0;
  EXPECT_THAT(
      error_message<InputError>([&] { (void)telecentric_closed_form(small_board(), views, o); }),
      HasSubstr("min_tilt_rad"));
  o = {};
  o.parameter_tolerance = 2;
  EXPECT_THAT(
      error_message<InputError>([&] { (void)calibrate_telecentric(small_board(), views, o); }),
      HasSubstr("parameter_tolerance"));
}

// All views fronto-parallel: the out-of-plane rotation of every view is unobservable.
TEST(TelecentricInput, FrontoParallelViewsAreDegenerate) {
  ViewGeometry g = telecentric_geometry(6);
  g.same_orientation = true;
  g.min_tilt_rad = 0.01;  // below the default min_tilt_rad 0.05
  const auto views =
      make_views(truth_camera(), small_board(), g, 0.05, test::seed_from_test_name()).detections;
  const std::string msg =
      error_message<NumericalError>([&] { (void)calibrate_telecentric(small_board(), views); });
  EXPECT_THAT(msg, HasSubstr("only 0 of 6 views are tilted"));
  EXPECT_THAT(msg, HasSubstr("out-of-plane rotation"));
  EXPECT_THAT(msg, HasSubstr("not observable"));
  EXPECT_THAT(msg, HasSubstr(views[3].image_name));
}

// One nearly fronto-parallel view among tilted ones is skipped with a warning naming it.
TEST(TelecentricInput, NearlyFrontoParallelViewIsSkippedWithWarning) {
  const Camera truth = truth_camera();
  const Target target = small_board();
  auto views = good_views(6, test::seed_from_test_name());
  AngleAxisPose flat;
  flat.angle_axis = Eigen::Vector3d(0.02, -0.01, 0.3);  // tilt 0.022 rad
  flat.translation_mm = Eigen::Vector3d(-5, -3, 0);
  Rng noise(test::seed_from_test_name());
  auto extra = synthesize(truth, target, {flat}, 0.05, 0.05, noise);
  extra[0].image_name = "flat.png";
  views.push_back(extra[0]);
  const auto r = calibrate_telecentric(target, views);
  EXPECT_EQ(r.num_views(), 6);
  ASSERT_EQ(r.summary.warnings.size(), 1u);
  EXPECT_THAT(r.summary.warnings[0], HasSubstr("skipped flat.png"));
  EXPECT_THAT(r.summary.warnings[0], HasSubstr("fronto-parallel"));
}

// Unlike the central case, parallel but tilted target planes are not degenerate for a
// telecentric camera (m = σ_max of each view's affine map): the calibration succeeds and m is
// within its σ of truth.
TEST(TelecentricInput, ParallelTiltedPlanesAreNotDegenerate) {
  ViewGeometry g = telecentric_geometry(8);
  g.same_orientation = true;
  g.min_tilt_rad = 0.4;
  const Camera truth = truth_camera();
  const auto views =
      make_views(truth, small_board(), g, 0.05, test::seed_from_test_name()).detections;
  const auto r = calibrate_telecentric(small_board(), views);
  const Eigen::VectorXd sigma = r.camera_sigma();
  std::printf("parallel planes: m %.6f ± %.2e (truth %.6f)\n", r.camera.params[0], sigma[0],
              truth.params[0]);
  EXPECT_LE(std::abs(r.camera.params[0] - truth.params[0]), kMaxNormalisedError * sigma[0]);
  EXPECT_LT(sigma[0] / truth.params[0], 1e-4);
}

// Without distortion the image of the axis cannot be told from the target positions: with
// (u0, v0) free the covariance is rank-deficient, reported as a NumericalError, not a number.
TEST(TelecentricInput, PrincipalPointWithoutDistortionIsNotObservable) {
  const Camera no_distortion =
      make_telecentric_camera(2456, 2058, 0.4269 / 0.00345, 1241.3, 1019.8);
  const auto views = make_views(no_distortion, small_board(), telecentric_geometry(6), 0.0,
                                test::seed_from_test_name())
                         .detections;
  const std::string msg =
      error_message<NumericalError>([&] { (void)calibrate_telecentric(small_board(), views); });
  EXPECT_THAT(msg, HasSubstr("not observable"));
  EXPECT_THAT(msg, HasSubstr("fix_principal_point"));
  // With the principal point fixed the same views calibrate (m exactly).
  TelecentricCalibrationOptions o;
  o.fix_principal_point = true;
  o.estimate_k1 = false;
  const auto r = calibrate_telecentric(small_board(), views, o);
  EXPECT_NEAR(r.camera.params[0] / no_distortion.params[0], 1.0, kNoiseFreeRelTol);
}

TEST(TelecentricInput, NonConvergenceNamesTheOption) {
  const auto views = good_views(6, test::seed_from_test_name());
  TelecentricCalibrationOptions o = estimate_k1_k2();
  o.max_iterations = 1;
  const std::string msg =
      error_message<NumericalError>([&] { (void)calibrate_telecentric(small_board(), views, o); });
  EXPECT_THAT(msg, HasSubstr("did not converge"));
  EXPECT_THAT(msg, HasSubstr("max_iterations"));
}

TEST(TelecentricInput, CollapsedImagePointsAreADegenerateAffineMap) {
  auto views = good_views(5, test::seed_from_test_name());
  for (auto& uv : views[1].image_points_px) uv = Eigen::Vector2d(100, 200);
  const std::string msg =
      error_message<NumericalError>([&] { (void)calibrate_telecentric(small_board(), views); });
  EXPECT_THAT(msg, HasSubstr(views[1].image_name + ": the affine map"));
}

}  // namespace
}  // namespace tracemet
