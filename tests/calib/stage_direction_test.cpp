// Tests of the stage-direction calibration (calib/stage_direction.h) on synthetic detections:
// exact recovery without noise for the pinhole, Scheimpflug and telecentric models; the
// direction within its reported σ with noise and a Monte Carlo check of that σ (image noise
// and camera covariance together); the telecentric depth handling (unit norm with its sign,
// external n_z, motion along the axis unobservable); the gauge-edge estimator of seed 001 eq 14;
// renumbered detections; the JSON; each bad-input case. The end-to-end test on rendered images
// is tests/sim/stage_direction_calibration_test.cpp.
#include "calib/stage_direction.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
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
// Noise-free: the brief's bound on |n̂ − n| (dimensionless, ≈ angle in rad). Measured: see the
// printed figures (~1e-13..1e-11; the solver stops at 1e-14 relative cost change).
constexpr double kExactTol = 1e-9;
// Noise-free residual, px (rounding only).
constexpr double kExactRmsTolPx = 1e-8;
// Single noisy draw: each tangent component within 4 of its reported σ (brief).
constexpr double kMaxNormalisedError = 4.0;
// Monte Carlo band for the std of the normalised tangent errors (brief). With 80 trials the
// sample std of standard-normal errors is 1 ± 0.08, so the band is > 3.7σ wide on both sides.
constexpr double kMcStdMin = 0.7;
constexpr double kMcStdMax = 1.4;
constexpr int kMcTrials = 80;
// Gauge edges: linear model, exact to rounding (measured ~1e-15).
constexpr double kGaugeExactTol = 1e-12;
constexpr int kGaugeMcTrials = 300;
// a-posteriori σ against the simulated noise (see the test).
constexpr double kSigmaRatioTol = 0.10;
// A unit vector's rank-2 covariance: n ᵀ Σ n vanishes to rounding relative to trace Σ.
constexpr double kRankTwoRelTol = 1e-9;

// ---- Scenario -------------------------------------------------------------------------------

// A 1280 x 1024 camera with an 8 mm-class lens at ~85 mm and visible distortion.
Camera pinhole_truth() {
  return make_pinhole_camera(1280, 1024, 1800, 1795, 645.5, 508.2, -0.12, 0.08, 2e-4, -1e-4, 0);
}
Camera scheimpflug_truth() {
  return make_scheimpflug_camera(1280, 1024, 1800, 1795, 645.5, 508.2, 0.05, -0.03, -0.12, 0.08,
                                 2e-4, -1e-4, 0);
}
// The seed 000 telecentric system (tests/calib/telecentric_test.cpp): m = 0.4269 / 3.45 µm.
Camera telecentric_truth() {
  return make_telecentric_camera(2456, 2058, 0.4269 / 0.00345, 1241.3, 1019.8, -3e-5);
}
// Seed 000 Table 1's calibrated n_d (the virtual scanner's default): n_z > 0, so the part moves
// away from the camera as the reading increases (depth_sign = +1).
const Eigen::Vector3d kSeedDirection =
    Eigen::Vector3d(-0.02641, -0.86659, 0.49832).normalized();
// A central set-up with a visible depth component.
const Eigen::Vector3d kCentralDirection = Eigen::Vector3d(0.15, 0.95, 0.30).normalized();

Target board_for(const Camera& c) {
  return c.is_telecentric() ? make_target(TargetType::kSymmetricCircles, 7, 9, 1.0)
                            : make_target(TargetType::kChessboard, 7, 9, 3.0);
}
std::vector<double> readings_for(const Camera& c) {
  return c.is_telecentric() ? std::vector<double>{0, 1, 2, 3} : std::vector<double>{0, 2, 4, 6};
}

// A base pose (reading 0) whose target stays inside the image (10 px margin) at every reading:
// tilt 10-40°, the target centre at the mid reading on the ray of a random pixel in the central
// 40 % of the image, central cameras at 0.9-1.2 x 85 mm.
Eigen::Isometry3d draw_series_pose(const Camera& camera, const Target& target,
                                   const Eigen::Vector3d& n, const std::vector<double>& readings,
                                   Rng& rng) {
  const auto pts = object_points(target);
  const Eigen::Vector3d centre = test::target_centre(target);
  const double mid = 0.5 * (readings.front() + readings.back());
  for (int attempt = 0; attempt < 100000; ++attempt) {
    const double tilt = 0.17 + 0.53 * rng.uniform();
    const double phi = 2 * M_PI * rng.uniform();
    const double roll = 0.5 * (2 * rng.uniform() - 1);
    const Eigen::Matrix3d r =
        (Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()) *
         Eigen::AngleAxisd(tilt, Eigen::Vector3d(std::cos(phi), std::sin(phi), 0)))
            .toRotationMatrix();
    const auto ray = back_project(
        camera, Eigen::Vector2d(camera.width * (0.3 + 0.4 * rng.uniform()),
                                camera.height * (0.3 + 0.4 * rng.uniform())));
    if (!ray) continue;
    const double depth = camera.is_telecentric() ? 4 * (2 * rng.uniform() - 1)
                                                 : 85 * (0.9 + 0.3 * rng.uniform());
    const Eigen::Vector3d c_cam = camera.is_telecentric()
                                      ? Eigen::Vector3d(ray->origin + depth * ray->direction)
                                      : Eigen::Vector3d(ray->direction * (depth / ray->direction.z()));
    Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
    base.linear() = r;
    base.translation() = c_cam - r * centre - mid * n;
    bool inside = true;
    for (double d : readings) {
      for (const auto& p : pts) {
        const auto uv = project(camera, base * p + d * n);
        if (!uv || uv->x() < 10 || uv->y() < 10 || uv->x() > camera.width - 11 ||
            uv->y() > camera.height - 11)
          inside = false;
      }
    }
    if (inside) return base;
  }
  throw std::runtime_error("draw_series_pose: cannot place the target");
}

struct MotionSet {
  std::vector<Eigen::Isometry3d> bases;
  std::vector<StageSeries> series;
};

// Series of detections of `target` moved by d·n (the part moves by +d·n_d, triangulate/sensor.h),
// N(0, noise²) per coordinate; poses from `geometry`, noise from `noise`.
MotionSet motion_set(const Camera& camera, const Target& target, const Eigen::Vector3d& n,
                     int num_series, double noise_px, Rng& geometry, Rng& noise) {
  MotionSet m;
  const std::vector<double> readings = readings_for(camera);
  const auto pts = object_points(target);
  for (int s = 0; s < num_series; ++s) {
    m.bases.push_back(draw_series_pose(camera, target, n, readings, geometry));
    StageSeries series;
    series.name = "motion_0" + std::to_string(s);
    for (std::size_t k = 0; k < readings.size(); ++k) {
      StageCapture c;
      c.stage_reading_mm = readings[k];
      TargetDetection& d = c.detection;
      d.image_name = "motion_0" + std::to_string(s) + "_" + std::to_string(k) + ".png";
      d.image_width = camera.width;
      d.image_height = camera.height;
      d.found = true;
      d.sigma_px = 0.05;
      for (const auto& p : pts)
        d.image_points_px.push_back(*project(camera, m.bases.back() * p + readings[k] * n) +
                                    noise_px * Eigen::Vector2d(noise.normal(), noise.normal()));
      series.captures.push_back(std::move(c));
    }
    m.series.push_back(std::move(series));
  }
  return m;
}

// A calibration result holding exactly `camera` (zero covariance: known camera).
CameraCalibrationResult known_camera(const Camera& camera) {
  CameraCalibrationResult c;
  c.camera = camera;
  c.camera_covariance = Eigen::MatrixXd::Zero(num_params(camera.model), num_params(camera.model));
  return c;
}

StageDirectionOptions options_for(const Camera& camera) {
  StageDirectionOptions o;
  if (camera.is_telecentric()) o.depth_sign = +1;  // kSeedDirection has n_z > 0
  return o;
}

Eigen::Vector3d truth_for(const Camera& camera) {
  return camera.is_telecentric() ? kSeedDirection : kCentralDirection;
}

// The camera covariance of a calibration from 12 synthetic views with `noise_px`: what a real
// calibration hands over (central: calibrate_central, telecentric: calibrate_telecentric).
Eigen::MatrixXd calibrated_camera_covariance(const Camera& truth, double noise_px,
                                             std::uint64_t seed) {
  Rng g(seed), noise(seed ^ 0x9e3779b97f4a7c15ULL);
  const Target target = board_for(truth);
  std::vector<AngleAxisPose> poses;
  for (int v = 0; v < 12; ++v)
    poses.push_back(AngleAxisPose::from_isometry(
        draw_series_pose(truth, target, Eigen::Vector3d::UnitX(), {0.0}, g)));
  const auto detections = test::synthesize(truth, target, poses, noise_px, noise_px, noise);
  if (truth.is_telecentric()) return calibrate_telecentric(target, detections).camera_covariance;
  CentralCalibrationOptions o;
  o.model = truth.model;
  o.estimate_k3 = false;
  return calibrate_central(target, detections, o).camera_covariance;
}

// Draws c ~ N(mean, cov) (cov positive semi-definite: held parameters have zero rows).
Eigen::VectorXd draw_gaussian(const Eigen::VectorXd& mean, const Eigen::MatrixXd& cov, Rng& rng) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(cov);
  Eigen::VectorXd z(mean.size());
  for (int i = 0; i < z.size(); ++i) z[i] = rng.normal();
  return mean +
         es.eigenvectors() * (es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal() * z);
}

// Tangent-space error of n̂ against the truth, in the result's basis, per reported σ.
Eigen::Vector2d normalised_error(const Eigen::Vector3d& n_hat, const Eigen::Matrix<double, 3, 2>& e,
                                 const Eigen::Matrix2d& cov, const Eigen::Vector3d& truth) {
  const Eigen::Vector2d err = e.transpose() * (n_hat - truth);
  return {err[0] / std::sqrt(cov(0, 0)), err[1] / std::sqrt(cov(1, 1))};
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

TEST(StageDirection, NoiseFreeSeriesRecoverTheDirection) {
  for (const Camera& truth : {pinhole_truth(), scheimpflug_truth(), telecentric_truth()}) {
    Rng g(test::seed_from_test_name()), noise(1);
    const Target target = board_for(truth);
    const MotionSet m = motion_set(truth, target, truth_for(truth), 2, 0.0, g, noise);
    const StageDirectionResult r =
        calibrate_stage_direction(known_camera(truth), target, m.series, options_for(truth));
    const double err = (r.direction_in_cam - truth_for(truth)).norm();
    std::printf("%-12s |n - truth| %.2e, rms %.1e px, initial rms %.2e px, %d iterations\n",
                to_string(truth.model).c_str(), err, r.rms_px, r.summary.initial_rms_px,
                r.summary.iterations);
    EXPECT_THAT(r.summary.termination, HasSubstr("CONVERGENCE"));
    EXPECT_TRUE(r.summary.warnings.empty());
    EXPECT_LE(err, kExactTol) << to_string(truth.model);
    EXPECT_LE(r.rms_px, kExactRmsTolPx);
    EXPECT_EQ(r.num_series(), 2);
    EXPECT_EQ(r.num_captures, 8);
    EXPECT_EQ(r.num_free_params, (truth.is_telecentric() ? 5 : 6) * 2 + 2);
    EXPECT_EQ(r.depth_source, truth.is_telecentric() ? "unit_norm" : "images");
    // Base poses: the truth (telecentric: x, y only, tz = 0 by convention; the rotation may be
    // on the other mirror branch, which does not change (x, y) of any point).
    for (int s = 0; s < 2; ++s) {
      const Eigen::Isometry3d est = r.series[s].cam_from_target_at_zero.isometry();
      for (const auto& p : object_points(target)) {
        const Eigen::Vector3d d = est * p - m.bases[s] * p;
        EXPECT_LE((truth.is_telecentric() ? d.head<2>().norm() : d.norm()), 1e-7);
      }
    }
  }
}

// ---- (b) Noise: single draw within 4σ, Monte Carlo of the σ ---------------------------------

struct NoisyScenario {
  Camera truth;
  Eigen::MatrixXd camera_covariance;
  double motion_noise_px;
};

// The camera covariance comes from a calibration with 0.3 px noise and the motion images have
// 0.05 px, so that the camera term is a large part of the total (printed): the Monte Carlo then
// checks the propagation, not only the image-noise term.
NoisyScenario noisy_scenario(const Camera& truth, std::uint64_t seed) {
  return {truth, calibrated_camera_covariance(truth, 0.3, seed), 0.05};
}

TEST(StageDirection, NoisySeriesWithinFourSigmaOfTheTruth) {
  for (const Camera& truth : {pinhole_truth(), telecentric_truth()}) {
    const std::uint64_t seed = test::seed_from_test_name() + static_cast<int>(truth.model);
    const NoisyScenario sc = noisy_scenario(truth, seed);
    Rng g(seed + 1), noise(seed + 2), cam_rng(seed + 3);
    CameraCalibrationResult cal = known_camera(truth);
    cal.camera.params = draw_gaussian(truth.params, sc.camera_covariance, cam_rng);
    cal.camera_covariance = sc.camera_covariance;
    const Target target = board_for(truth);
    const MotionSet m = motion_set(truth, target, truth_for(truth), 2, sc.motion_noise_px, g, noise);
    const StageDirectionResult r =
        calibrate_stage_direction(cal, target, m.series, options_for(truth));
    const Eigen::Vector2d z =
        normalised_error(r.direction_in_cam, r.tangent_basis, r.tangent_covariance, truth_for(truth));
    const Eigen::Vector3d sigma = r.direction_sigma();
    std::printf("%-12s n = (%+.6f %+.6f %+.6f) ± (%.1e %.1e %.1e), errors %+.2f σ %+.2f σ, "
                "sigma_px %.4f, camera part of the tangent variance %.0f %% / %.0f %%\n",
                to_string(truth.model).c_str(), r.direction_in_cam.x(), r.direction_in_cam.y(),
                r.direction_in_cam.z(), sigma.x(), sigma.y(), sigma.z(), z[0], z[1], r.sigma_px,
                100 * r.tangent_covariance_camera(0, 0) / r.tangent_covariance(0, 0),
                100 * r.tangent_covariance_camera(1, 1) / r.tangent_covariance(1, 1));
    EXPECT_LE(std::abs(z[0]), kMaxNormalisedError);
    EXPECT_LE(std::abs(z[1]), kMaxNormalisedError);
    // sigma_px is above the 0.05 px image noise (measured 0.056): the drawn camera's error is
    // part of the residual. Checked with the true camera in the telecentric test below.
    // Rank 2: no variance along n_d itself; the parts add up to the total.
    const Eigen::Vector3d& n = r.direction_in_cam;
    EXPECT_LE(std::abs(n.dot(r.direction_covariance * n)),
              kRankTwoRelTol * r.direction_covariance.trace());
    EXPECT_LE((r.tangent_covariance - r.tangent_covariance_images - r.tangent_covariance_camera)
                  .norm(),
              1e-12 * r.tangent_covariance.norm());
  }
}

TEST(StageDirection, MonteCarloMatchesTheReportedCovariance) {
  for (const Camera& truth : {pinhole_truth(), telecentric_truth()}) {
    const std::uint64_t seed = test::seed_from_test_name() + static_cast<int>(truth.model);
    const NoisyScenario sc = noisy_scenario(truth, seed);
    const Target target = board_for(truth);
    Rng g(seed + 1);
    // One geometry, fresh image noise and a fresh camera draw per trial.
    const MotionSet geometry = [&] {
      Rng no_noise(0);
      return motion_set(truth, target, truth_for(truth), 2, 0.0, g, no_noise);
    }();
    Rng noise(seed + 2), cam_rng(seed + 3);
    Eigen::Vector2d sum_sq = Eigen::Vector2d::Zero(), sum_sq_images_only = Eigen::Vector2d::Zero();
    for (int t = 0; t < kMcTrials; ++t) {
      MotionSet m = geometry;
      for (auto& s : m.series)
        for (auto& c : s.captures)
          for (auto& uv : c.detection.image_points_px)
            uv += sc.motion_noise_px * Eigen::Vector2d(noise.normal(), noise.normal());
      CameraCalibrationResult cal = known_camera(truth);
      cal.camera.params = draw_gaussian(truth.params, sc.camera_covariance, cam_rng);
      cal.camera_covariance = sc.camera_covariance;
      const StageDirectionResult r =
          calibrate_stage_direction(cal, target, m.series, options_for(truth));
      const Eigen::Vector2d z = normalised_error(r.direction_in_cam, r.tangent_basis,
                                                 r.tangent_covariance, truth_for(truth));
      const Eigen::Vector2d z_images = normalised_error(
          r.direction_in_cam, r.tangent_basis, r.tangent_covariance_images, truth_for(truth));
      sum_sq += z.cwiseAbs2();
      sum_sq_images_only += z_images.cwiseAbs2();
    }
    const Eigen::Vector2d std_z = (sum_sq / kMcTrials).cwiseSqrt();
    const Eigen::Vector2d std_images = (sum_sq_images_only / kMcTrials).cwiseSqrt();
    std::printf("%-12s %d trials: std of normalised errors %.3f %.3f (image-noise covariance "
                "alone would give %.2f %.2f)\n",
                to_string(truth.model).c_str(), kMcTrials, std_z[0], std_z[1], std_images[0],
                std_images[1]);
    for (int i = 0; i < 2; ++i) {
      EXPECT_GE(std_z[i], kMcStdMin) << to_string(truth.model) << " component " << i;
      EXPECT_LE(std_z[i], kMcStdMax) << to_string(truth.model) << " component " << i;
    }
  }
}

// ---- (c) Telecentric: what the images cannot see ---------------------------------------------

TEST(StageDirectionTelecentric, DepthComponentComesFromTheOptionsNotTheImages) {
  const Camera truth = telecentric_truth();
  const Target target = board_for(truth);
  Rng g(test::seed_from_test_name()), noise(2);
  const MotionSet m = motion_set(truth, target, kSeedDirection, 2, 0.0, g, noise);
  StageDirectionOptions o;
  // Without a sign the estimate would be a guess: refused.
  EXPECT_THAT(error_message<InputError>(
                  [&] { (void)calibrate_stage_direction(known_camera(truth), target, m.series, o); }),
              HasSubstr("depth_sign"));
  // Either sign fits the images exactly: the same (n_x, n_y), n_z as told.
  o.depth_sign = -1;
  const StageDirectionResult minus = calibrate_stage_direction(known_camera(truth), target, m.series, o);
  EXPECT_LE(minus.rms_px, kExactRmsTolPx);
  EXPECT_LE((minus.direction_in_cam.head<2>() - kSeedDirection.head<2>()).norm(), kExactTol);
  EXPECT_NEAR(minus.direction_in_cam.z(), -kSeedDirection.z(), kExactTol);
  // External n_z: n = normalize(a, b, n_z), its σ from the external σ, the scale reported.
  o.telecentric_depth = TelecentricDepth::kExternal;
  o.external_nz = kSeedDirection.z();
  o.external_nz_sigma = 1e-3;
  const StageDirectionResult ext = calibrate_stage_direction(known_camera(truth), target, m.series, o);
  EXPECT_EQ(ext.depth_source, "external");
  EXPECT_LE((ext.direction_in_cam - kSeedDirection).norm(), kExactTol);
  EXPECT_NEAR(ext.summary.implied_scale, 1.0, kExactTol);
  // No image noise, known camera: only the external term, mapped by the normalisation
  // (dn/dn_z = (I − n nᵀ) e_z at |v| = 1): σ(n_z) = σ_ext (1 − n_z²).
  const double expected_sigma_z = 1e-3 * (1 - kSeedDirection.z() * kSeedDirection.z());
  std::printf("external n_z: sigma(n_z) %.4e (expected %.4e)\n", ext.direction_sigma().z(),
              expected_sigma_z);
  EXPECT_NEAR(ext.direction_sigma().z(), expected_sigma_z, 1e-9);
  EXPECT_LE(ext.tangent_covariance_images.norm(), 1e-20);
}

TEST(StageDirectionTelecentric, UnitNormDepthSigmaFollowsFromTheInImageSigma) {
  // n_z = sqrt(1 − a² − b²): σ(n_z)² = g ᵀ Σ_ab g with g = −(a, b)/n_z (first order).
  const Camera truth = telecentric_truth();
  const Target target = board_for(truth);
  Rng g(test::seed_from_test_name()), noise(3);
  const MotionSet m = motion_set(truth, target, kSeedDirection, 2, 0.05, g, noise);
  const StageDirectionResult r =
      calibrate_stage_direction(known_camera(truth), target, m.series, options_for(truth));
  // With the true camera the a-posteriori σ estimates the simulated 0.05 px (996 residual
  // dof: relative standard error 1/sqrt(2·996) = 2.2 %, so 10 % is > 4 of them).
  EXPECT_NEAR(r.sigma_px / 0.05, 1.0, kSigmaRatioTol);
  const Eigen::Vector3d& n = r.direction_in_cam;
  const Eigen::Vector2d grad = -n.head<2>() / n.z();
  const double expected = grad.dot(r.direction_covariance.topLeftCorner<2, 2>() * grad);
  EXPECT_NEAR(r.direction_covariance(2, 2), expected, 1e-12 * expected);
  std::printf("sigma (a, b) = (%.2e, %.2e), sigma(n_z) = %.2e, sigma_px / 0.05 = %.3f\n",
              r.direction_sigma().x(), r.direction_sigma().y(), r.direction_sigma().z(),
              r.sigma_px / 0.05);
}

TEST(StageDirectionTelecentric, MotionAlongTheOpticalAxisIsNotSeen) {
  // n_d = +z: the telecentric image does not move at all, so the images say nothing.
  const Camera truth = telecentric_truth();
  const Target target = board_for(truth);
  Rng g(test::seed_from_test_name()), noise(4);
  const MotionSet m = motion_set(truth, target, Eigen::Vector3d::UnitZ(), 1, 0.0, g, noise);
  const std::string msg = error_message<NumericalError>([&] {
    (void)calibrate_stage_direction(known_camera(truth), target, m.series, options_for(truth));
  });
  EXPECT_THAT(msg, HasSubstr("series 'motion_00': zero motion observed"));
}

// ---- Renumbered detections, JSON ------------------------------------------------------------

TEST(StageDirection, CaptureNumberedFromTheOtherCornerIsRenumbered) {
  const Camera truth = pinhole_truth();
  const Target target = board_for(truth);
  Rng g(test::seed_from_test_name()), noise(5);
  MotionSet m = motion_set(truth, target, kCentralDirection, 2, 0.0, g, noise);
  auto& pts = m.series[1].captures[2].detection.image_points_px;
  std::reverse(pts.begin(), pts.end());  // 180°: what OpenCV does from the other corner
  const StageDirectionResult r =
      calibrate_stage_direction(known_camera(truth), target, m.series, options_for(truth));
  ASSERT_EQ(r.summary.warnings.size(), 1u);
  EXPECT_THAT(r.summary.warnings[0],
              HasSubstr("renumbered series 'motion_01' capture 2 (motion_01_2.png)"));
  EXPECT_EQ(r.series[1].num_renumbered, 1);
  EXPECT_LE((r.direction_in_cam - kCentralDirection).norm(), kExactTol);

  const Json j = to_json(r);
  EXPECT_EQ(j.at("schema"), "tracemet.stage_direction/1");
  EXPECT_EQ(j.at("depth_source"), "images");
  EXPECT_EQ(j.at("series").size(), 2u);
  EXPECT_EQ(j.at("series")[1].at("num_renumbered"), 1);
  EXPECT_EQ(j.at("direction_covariance").size(), 3u);
  EXPECT_EQ(j.at("summary").at("warnings").size(), 1u);
  EXPECT_NO_THROW((void)dump_json(j));
}

// ---- (e) Gauge edges, seed 001 eq 14 ---------------------------------------------------------

struct EdgeScenario {
  std::vector<GaugeEdge> edges;
};

// Edges with directions `dirs` (scan frame) through offsets spread over ±10 mm, one laser point
// per edge at readings 0, 0.5, ..., 10 mm: p_i = X_k + s_i e_k + d_i n (s_i: where the laser
// sheet y·0.8 + z·0.6 = const crosses the moved edge; any value does, the model does not use it).
EdgeScenario edge_scenario(const std::vector<Eigen::Vector3d>& dirs, const Eigen::Vector3d& n,
                           const Eigen::Matrix3d& cov, double noise_scale, Rng& rng) {
  EdgeScenario sc;
  const Eigen::LLT<Eigen::Matrix3d> llt(cov);
  for (std::size_t k = 0; k < dirs.size(); ++k) {
    GaugeEdge e;
    e.name = "edge_" + std::to_string(k);
    e.direction_in_scan = dirs[k].normalized();
    const Eigen::Vector3d x0(-10 + 20.0 * k / std::max<std::size_t>(1, dirs.size() - 1),
                             0.3 * k, 60 + 0.5 * k);
    for (int i = 0; i <= 20; ++i) {
      const double d = 0.5 * i;
      const double s = -d * 0.9 + 0.1 * k;
      GaugeEdgePoint p;
      p.stage_reading_mm = d;
      p.covariance = cov;
      const Eigen::Vector3d z(rng.normal(), rng.normal(), rng.normal());
      p.p_in_cam = x0 + s * e.direction_in_scan + d * n + noise_scale * Eigen::Vector3d(llt.matrixL() * z);
      e.points.push_back(p);
    }
    sc.edges.push_back(std::move(e));
  }
  return sc;
}

const Eigen::Vector3d kGaugeDirection = Eigen::Vector3d(0.021, 0.9991, -0.034).normalized();

Eigen::Matrix3d anisotropic_cov() {
  // Triangulated points: 2 µm across, 8 µm in depth, correlated.
  Eigen::Matrix3d c;
  c << 4e-6, 1e-6, 2e-6, 1e-6, 9e-6, 3e-6, 2e-6, 3e-6, 64e-6;
  return c;
}

TEST(GaugeEdges, ParallelEdgesReproduceSeedEquation14) {
  Rng rng(test::seed_from_test_name());
  const std::vector<Eigen::Vector3d> y_edges(4, Eigen::Vector3d::UnitY());
  const EdgeScenario sc =
      edge_scenario(y_edges, kGaugeDirection, anisotropic_cov(), 0.0, rng);
  const GaugeEdgeResult r = stage_direction_from_gauge_edges(sc.edges);
  EXPECT_TRUE(r.along_edge_from_unit_norm);
  EXPECT_EQ(r.num_edges, 4);
  EXPECT_EQ(r.num_points, 84);
  EXPECT_LE((r.direction_in_cam - kGaugeDirection).norm(), kGaugeExactTol);
  // Seed 001 eq 14 point by point (edges along Y, our sign convention p = X + d n): the
  // x and z displacements per mm are cos α and cos γ, cos β from eq 11; averaged over all points
  // (the seed's "mean value") on noise-free data they equal the estimate.
  double cos_a = 0, cos_g = 0;
  int count = 0;
  for (const auto& e : sc.edges)
    for (std::size_t i = 1; i < e.points.size(); ++i) {
      const double dl = e.points[i].stage_reading_mm - e.points[0].stage_reading_mm;
      cos_a += (e.points[i].p_in_cam.x() - e.points[0].p_in_cam.x()) / dl;
      cos_g += (e.points[i].p_in_cam.z() - e.points[0].p_in_cam.z()) / dl;
      ++count;
    }
  cos_a /= count;
  cos_g /= count;
  const Eigen::Vector3d seed(cos_a, std::sqrt(1 - cos_a * cos_a - cos_g * cos_g), cos_g);
  std::printf("eq 14: (%.12f %.12f %.12f), estimate (%.12f %.12f %.12f)\n", seed.x(), seed.y(),
              seed.z(), r.direction_in_cam.x(), r.direction_in_cam.y(), r.direction_in_cam.z());
  EXPECT_LE((r.direction_in_cam - seed).norm(), kGaugeExactTol);
  // The other sign of eq 11 on request.
  GaugeEdgeOptions o;
  o.along_edge_sign = -1;
  const GaugeEdgeResult neg = stage_direction_from_gauge_edges(sc.edges, o);
  EXPECT_NEAR(neg.direction_in_cam.y(), -kGaugeDirection.y(), kGaugeExactTol);
  EXPECT_NEAR(neg.direction_in_cam.x(), kGaugeDirection.x(), kGaugeExactTol);
}

TEST(GaugeEdges, EdgesOfSeveralDirectionsObserveAllComponents) {
  Rng rng(test::seed_from_test_name());
  const EdgeScenario sc = edge_scenario(
      {Eigen::Vector3d::UnitY(), Eigen::Vector3d(1, 0.2, 0), Eigen::Vector3d(0.3, 0.5, 0.8)},
      kGaugeDirection, anisotropic_cov(), 0.0, rng);
  GaugeEdgeOptions o;
  o.along_edge_sign = -1;  // ignored: not needed when the edges are not parallel
  const GaugeEdgeResult r = stage_direction_from_gauge_edges(sc.edges, o);
  EXPECT_FALSE(r.along_edge_from_unit_norm);
  EXPECT_LE((r.direction_in_cam - kGaugeDirection).norm(), kGaugeExactTol);
}

TEST(GaugeEdges, MonteCarloMatchesTheReportedCovariance) {
  for (bool parallel : {true, false}) {
    const std::vector<Eigen::Vector3d> dirs =
        parallel ? std::vector<Eigen::Vector3d>(3, Eigen::Vector3d::UnitY())
                 : std::vector<Eigen::Vector3d>{Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitX(),
                                                Eigen::Vector3d(0.3, 0.5, 0.8)};
    Rng rng(test::seed_from_test_name() + parallel);
    Eigen::Vector2d sum_sq = Eigen::Vector2d::Zero();
    for (int t = 0; t < kGaugeMcTrials; ++t) {
      const EdgeScenario sc = edge_scenario(dirs, kGaugeDirection, anisotropic_cov(), 1.0, rng);
      const GaugeEdgeResult r = stage_direction_from_gauge_edges(sc.edges);
      sum_sq += normalised_error(r.direction_in_cam, r.tangent_basis, r.tangent_covariance,
                                 kGaugeDirection)
                    .cwiseAbs2();
    }
    const Eigen::Vector2d std_z = (sum_sq / kGaugeMcTrials).cwiseSqrt();
    std::printf("gauge edges (%s): std of normalised errors %.3f %.3f over %d trials\n",
                parallel ? "parallel" : "3 directions", std_z[0], std_z[1], kGaugeMcTrials);
    for (int i = 0; i < 2; ++i) {
      EXPECT_GE(std_z[i], kMcStdMin);
      EXPECT_LE(std_z[i], kMcStdMax);
    }
  }
}

TEST(GaugeEdges, BadInputIsNamed) {
  Rng rng(test::seed_from_test_name());
  EdgeScenario sc = edge_scenario({Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitY()},
                                  kGaugeDirection, anisotropic_cov(), 0.0, rng);
  {
    auto bad = sc.edges;
    bad[1].direction_in_scan = Eigen::Vector3d(0, 2, 0);
    EXPECT_THAT(error_message<InputError>([&] { (void)stage_direction_from_gauge_edges(bad); }),
                HasSubstr("gauge edge 'edge_1': direction_in_scan must be a finite unit vector"));
  }
  {
    auto bad = sc.edges;
    for (auto& p : bad[0].points) p.stage_reading_mm = 1.0;
    EXPECT_THAT(error_message<InputError>([&] { (void)stage_direction_from_gauge_edges(bad); }),
                HasSubstr("gauge edge 'edge_0': needs points at 2 or more distinct stage readings"));
  }
  {
    auto bad = sc.edges;
    bad[0].points[3].covariance = Eigen::Matrix3d::Zero();
    EXPECT_THAT(error_message<InputError>([&] { (void)stage_direction_from_gauge_edges(bad); }),
                HasSubstr("gauge edge 'edge_0' point 3: covariance"));
  }
  {
    auto bad = sc.edges;
    bad[1].points[0].p_in_cam.x() = NAN;
    EXPECT_THAT(error_message<InputError>([&] { (void)stage_direction_from_gauge_edges(bad); }),
                HasSubstr("gauge edge 'edge_1' point 0: p_in_cam not finite"));
  }
  {
    // Readings in µm instead of mm: 1000x the true motion across the edges per "mm" is > 1.
    auto bad = sc.edges;
    for (auto& e : bad)
      for (auto& p : e.points) p.stage_reading_mm *= 1e-3;
    EXPECT_THAT(error_message<NumericalError>([&] { (void)stage_direction_from_gauge_edges(bad); }),
                HasSubstr(">= 1"));
  }
  GaugeEdgeOptions o;
  o.along_edge_sign = 0;
  EXPECT_THAT(error_message<InputError>([&] { (void)stage_direction_from_gauge_edges(sc.edges, o); }),
              HasSubstr("along_edge_sign"));
}

// ---- (f) Bad input --------------------------------------------------------------------------

struct BadInputFixture {
  Camera camera = pinhole_truth();
  Target target = board_for(camera);
  MotionSet m;
  explicit BadInputFixture(std::uint64_t seed) {
    Rng g(seed), noise(seed + 1);
    m = motion_set(camera, target, kCentralDirection, 2, 0.02, g, noise);
  }
  StageDirectionResult run(const std::vector<StageSeries>& series,
                           const StageDirectionOptions& o = {}) const {
    return calibrate_stage_direction(known_camera(camera), target, series, o);
  }
};

TEST(StageDirectionInput, FewerThanTwoDistinctReadingsIsRejected) {
  const BadInputFixture f(test::seed_from_test_name());
  auto series = f.m.series;
  for (auto& s : series)
    for (auto& c : s.captures) c.stage_reading_mm = 2.0;
  const std::string msg = error_message<InputError>([&] { (void)f.run(series); });
  EXPECT_THAT(msg, HasSubstr("2 or more distinct stage readings"));
  EXPECT_THAT(msg, HasSubstr("series 'motion_00' has 4 usable captures at 1 distinct"));
  EXPECT_THAT(msg, HasSubstr("series 'motion_01'"));
  // One such series among good ones is skipped with a warning.
  series = f.m.series;
  for (auto& c : series[0].captures) c.stage_reading_mm = 2.0;
  const StageDirectionResult r = f.run(series);
  EXPECT_EQ(r.num_series(), 1);
  ASSERT_EQ(r.summary.warnings.size(), 1u);
  EXPECT_THAT(r.summary.warnings[0], HasSubstr("skipped series 'motion_00'"));
}

TEST(StageDirectionInput, NonFiniteReadingNamesTheCapture) {
  const BadInputFixture f(test::seed_from_test_name());
  auto series = f.m.series;
  series[1].captures[3].stage_reading_mm = NAN;
  EXPECT_THAT(error_message<InputError>([&] { (void)f.run(series); }),
              HasSubstr("series 'motion_01' capture 3 (motion_01_3.png): stage reading is not "
                        "finite"));
}

TEST(StageDirectionInput, CaptureWithoutTargetIsSkippedWithWarning) {
  const BadInputFixture f(test::seed_from_test_name());
  auto series = f.m.series;
  TargetDetection& d = series[0].captures[1].detection;
  d.found = false;
  d.image_points_px.clear();
  d.message = "motion_00_1.png: target not found";
  const StageDirectionResult r = f.run(series);
  ASSERT_EQ(r.summary.warnings.size(), 1u);
  EXPECT_THAT(r.summary.warnings[0],
              HasSubstr("skipped series 'motion_00' capture 1 (motion_00_1.png)"));
  EXPECT_EQ(r.num_captures, 7);
  // With the target missing everywhere but once in each series nothing is left.
  for (auto& s : series)
    for (std::size_t k = 1; k < s.captures.size(); ++k) s.captures[k].detection.found = false;
  EXPECT_THAT(error_message<InputError>([&] { (void)f.run(series); }),
              HasSubstr("series 'motion_00' has 1 usable captures"));
}

TEST(StageDirectionInput, ImageSizeDifferentFromTheCameraIsRejected) {
  const BadInputFixture f(test::seed_from_test_name());
  auto series = f.m.series;
  series[0].captures[2].detection.image_width = 640;  // an ROI size, not the sensor's
  EXPECT_THAT(error_message<InputError>([&] { (void)f.run(series); }),
              HasSubstr("series 'motion_00' capture 2 (motion_00_2.png): image is 640x1024 px, "
                        "the calibrated camera 1280x1024 px"));
}

TEST(StageDirectionInput, WrongPointCountAndBadSigmaAreRejected) {
  const BadInputFixture f(test::seed_from_test_name());
  auto series = f.m.series;
  series[1].captures[0].detection.image_points_px.pop_back();
  EXPECT_THAT(error_message<InputError>([&] { (void)f.run(series); }),
              HasSubstr("series 'motion_01' capture 0 (motion_01_0.png): detection has 62 points"));
  series = f.m.series;
  series[1].captures[0].detection.sigma_px = 0;
  EXPECT_THAT(error_message<InputError>([&] { (void)f.run(series); }), HasSubstr("sigma_px"));
}

TEST(StageDirectionInput, ZeroMotionNamesTheSeries) {
  const BadInputFixture f(test::seed_from_test_name());
  auto series = f.m.series;
  // The stage did not move: every capture of series 1 is the image of its first one.
  for (auto& c : series[1].captures)
    c.detection.image_points_px = series[1].captures[0].detection.image_points_px;
  EXPECT_THAT(error_message<NumericalError>([&] { (void)f.run(series); }),
              HasSubstr("series 'motion_01': zero motion observed"));
}

TEST(StageDirectionInput, CameraCovarianceAndOptionsAreChecked) {
  const BadInputFixture f(test::seed_from_test_name());
  CameraCalibrationResult cal = known_camera(f.camera);
  cal.camera_covariance = Eigen::MatrixXd::Zero(3, 3);
  EXPECT_THAT(error_message<InputError>(
                  [&] { (void)calibrate_stage_direction(cal, f.target, f.m.series); }),
              HasSubstr("camera_covariance is 3x3, the camera has 9 parameters"));
  StageDirectionOptions o;
  o.include_camera_covariance = false;  // the image noise only: no camera covariance needed
  EXPECT_NO_THROW((void)calibrate_stage_direction(cal, f.target, f.m.series, o));
  o.min_image_motion_px = -1;
  EXPECT_THAT(error_message<InputError>([&] { (void)f.run(f.m.series, o); }),
              HasSubstr("stage direction options: min_image_motion_px"));
  o = {};
  o.external_nz = 1.5;
  EXPECT_THAT(error_message<InputError>([&] { (void)f.run(f.m.series, o); }),
              HasSubstr("external_nz"));
}

}  // namespace
}  // namespace tracemet
