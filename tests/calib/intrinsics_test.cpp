// Tests of the central-camera calibration (calib/intrinsics.h) on synthetic views: parameter
// recovery against truth within the reported σ, honesty of the a-posteriori σ, the JSON
// output, and each bad-input case of the issue.
#include "calib/intrinsics.h"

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
using test::random_poses;
using test::synthesize;
using test::ViewGeometry;
using ::testing::HasSubstr;

// Every estimated parameter within this many of its own reported σ of truth (issue 3
// acceptance). With ≤ 11 parameters and Gaussian errors the chance of a false failure is
// ~11 · 6e-5.
constexpr double kMaxNormalisedError = 4.0;
// Poses: 6 values per view x 12-15 views are compared, so the bound is wider for the same
// false-failure rate (90 · 6e-7 at 5σ).
constexpr double kMaxNormalisedPoseError = 5.0;
// The a-posteriori σ is an estimate from ~1000-2000 residuals: its relative standard error is
// 1/sqrt(2·dof) < 3 %, so 20 % (issue bound) leaves a wide margin for model nonlinearity.
constexpr double kSigmaRatioTol = 0.20;

struct Scenario {
  std::string name;
  Camera camera;
  Target target;
  ViewGeometry geometry;
  CentralCalibrationOptions options;
  double noise_px = 0.1;
};

// 25 mm lens on a 3.45 µm sensor (2448 x 2048): fx = 25 / 0.00345 = 7246.4 px, weak
// perspective, mild barrel distortion. k3 is estimated (OpenCV's default model) although it
// is barely observable at this field angle: the covariance must say so, not fail.
Scenario pinhole_25mm() {
  Scenario s;
  s.name = "pinhole_25mm";
  s.camera =
      make_pinhole_camera(2448, 2048, 7246.4, 7248.1, 1230.2, 1019.6, -0.08, 0.3, 2e-4, -1e-4, 0.0);
  s.target = make_target(TargetType::kChessboard, 8, 11, 10.0);
  s.geometry.num_views = 14;
  s.noise_px = 0.1;
  return s;
}

// 4 mm wide-angle lens on a 3 µm sensor (1920 x 1200), strong barrel distortion with all
// five Brown terms non-zero.
Scenario wide_angle() {
  Scenario s;
  s.name = "wide_angle";
  s.camera = make_pinhole_camera(1920, 1200, 1105.3, 1104.1, 962.4, 597.8, -0.28, 0.09, 5e-4, -3e-4,
                                 -0.012);
  s.target = make_target(TargetType::kSymmetricCircles, 7, 9, 30.0);
  s.geometry.num_views = 12;
  s.geometry.max_tilt_rad = 0.8;
  s.noise_px = 0.05;
  return s;
}

// Scheimpflug camera as in seed 003 (sensor tilted mostly about y), with enough radial
// distortion for the tilt to be observable (see intrinsics.h). Tangential terms are not
// estimated: with a tilted sensor they are nearly collinear with tau.
Scenario scheimpflug() {
  Scenario s;
  s.name = "scheimpflug";
  s.camera =
      make_scheimpflug_camera(2448, 2048, 5012.0, 5008.5, 1221.0, 1030.5, 0.06, -0.17, -0.3, 0.2);
  s.target = make_target(TargetType::kAsymmetricCircles, 11, 4, 8.0);
  s.geometry.num_views = 15;
  s.noise_px = 0.08;
  s.options.model = CameraModel::kScheimpflug;
  s.options.estimate_tangential = false;
  s.options.estimate_k3 = false;
  return s;
}

// The virtual scanner's Scheimpflug camera (acquire/sim/configs/scheimpflug_step_master.json):
// 25 mm lens, weak distortion (k1 = -0.08, 6 px at the corners), sensor tilted 0.05 rad, with
// the default options: k1, k2, k3 and the tilt estimated, the tangential terms not (they and
// the tilt have the same first-order effect, intrinsics.h). 8 views as the coverage test.
Scenario scheimpflug_narrow() {
  Scenario s;
  s.name = "scheimpflug_narrow";
  s.camera = make_scheimpflug_camera(2456, 2058, 7246.376811594203, 7246.376811594203, 1227.5,
                                     1028.5, 0.05, 0.0, -0.08);
  s.target = make_target(TargetType::kChessboard, 6, 7, 1.5);
  s.geometry.num_views = 8;
  s.noise_px = 0.05;
  s.options.model = CameraModel::kScheimpflug;
  return s;
}

class CalibrationAccuracy : public ::testing::TestWithParam<Scenario (*)()> {};

TEST_P(CalibrationAccuracy, ParametersWithinReportedSigmaOfTruth) {
  const Scenario s = GetParam()();
  Rng geometry_rng(test::seed_from_test_name());
  Rng noise_rng(test::seed_from_test_name() ^ 0x9e3779b97f4a7c15ULL);
  const auto poses = random_poses(s.camera, s.target, s.geometry, geometry_rng);
  const auto detections = synthesize(s.camera, s.target, poses, s.noise_px, 0.1, noise_rng);

  const CentralCalibrationResult r = calibrate_central(s.target, detections, s.options);
  ASSERT_EQ(r.num_views(), s.geometry.num_views);
  EXPECT_THAT(r.summary.termination, HasSubstr("CONVERGENCE"));
  EXPECT_TRUE(r.summary.warnings.empty());

  const auto& names = param_names(s.camera.model);
  const Eigen::VectorXd sigma = r.camera_sigma();
  std::printf(
      "%s: %d views, %d points, rms %.4f px, sigma %.4f px (injected %.3f), "
      "OpenCV rms %.4f px, %d iterations, %.3f s\n",
      s.name.c_str(), r.num_views(), r.num_points, r.rms_px, r.sigma_px, s.noise_px,
      r.summary.initial_rms_px, r.summary.iterations, r.summary.solve_time_s);
  for (int i = 0; i < num_params(s.camera.model); ++i) {
    const double err = r.camera.params[i] - s.camera.params[i];
    if (sigma[i] == 0) {  // fixed: stays at its (true) initial value
      EXPECT_EQ(err, 0.0) << names[i];
      continue;
    }
    std::printf("  %-6s true %+.6e est %+.6e sigma %.3e  err/sigma %+.2f\n", names[i].c_str(),
                s.camera.params[i], r.camera.params[i], sigma[i], err / sigma[i]);
    EXPECT_LE(std::abs(err) / sigma[i], kMaxNormalisedError) << names[i];
  }
  EXPECT_NEAR(r.sigma_px / s.noise_px, 1.0, kSigmaRatioTol);
  // RMS over points of a 2D error: sqrt(2) σ, reduced by the fitted parameters.
  const double expected_rms =
      s.noise_px * std::sqrt(2.0 * (r.num_residuals - r.num_free_params) / r.num_residuals);
  EXPECT_NEAR(r.rms_px / expected_rms, 1.0, kSigmaRatioTol);

  double worst_pose = 0;
  for (std::size_t v = 0; v < poses.size(); ++v) {
    const Vector6d err = r.views[v].cam_from_target.to_vector() - poses[v].to_vector();
    for (int i = 0; i < 6; ++i) {
      const double s_i = std::sqrt(r.views[v].pose_covariance(i, i));
      ASSERT_GT(s_i, 0);
      worst_pose = std::max(worst_pose, std::abs(err[i]) / s_i);
    }
  }
  std::printf("  worst pose error %.2f sigma\n", worst_pose);
  EXPECT_LE(worst_pose, kMaxNormalisedPoseError);
}

INSTANTIATE_TEST_SUITE_P(Cameras, CalibrationAccuracy,
                         ::testing::Values(&pinhole_25mm, &wide_angle, &scheimpflug,
                                           &scheimpflug_narrow),
                         [](const auto& info) { return info.param().name; });

// ---------------------------------------------------------------------------------------
// Bad input: each case is an error naming its cause, and no result.

// A small, fast, well-posed set to perturb.
std::vector<TargetDetection> good_views(const Scenario& s, int num_views, std::uint64_t seed) {
  ViewGeometry g = s.geometry;
  g.num_views = num_views;
  Rng geometry_rng(seed);
  Rng noise_rng(seed + 1);
  return synthesize(s.camera, s.target, random_poses(s.camera, s.target, g, geometry_rng),
                    s.noise_px, 0.1, noise_rng);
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

TEST(CalibrationInput, TooFewViewsNamesTheMissingImages) {
  const Scenario s = wide_angle();
  auto views = good_views(s, 5, test::seed_from_test_name());
  views[1].found = false;
  views[1].image_points_px.clear();
  views[3].found = false;
  views[3].image_points_px.clear();
  const std::string msg =
      error_message<InputError>([&] { (void)calibrate_central(s.target, views, s.options); });
  EXPECT_THAT(msg, HasSubstr("too few calibration views"));
  EXPECT_THAT(msg, HasSubstr("found in 3 of 5"));
  EXPECT_THAT(msg, HasSubstr("min_views"));
  EXPECT_THAT(msg, HasSubstr(views[1].image_name));
  EXPECT_THAT(msg, HasSubstr(views[3].image_name));
}

TEST(CalibrationInput, ViewWithoutTargetIsSkippedWithWarning) {
  const Scenario s = wide_angle();
  auto views = good_views(s, 8, test::seed_from_test_name());
  views[2].found = false;
  views[2].image_points_px.clear();
  views[2].message = views[2].image_name + ": target 'test_target' not found";
  const CentralCalibrationResult r = calibrate_central(s.target, views, s.options);
  EXPECT_EQ(r.num_views(), 7);
  ASSERT_EQ(r.summary.warnings.size(), 1u);
  EXPECT_THAT(r.summary.warnings[0], HasSubstr("skipped " + views[2].image_name));
  for (const auto& v : r.views) EXPECT_NE(v.image_name, views[2].image_name);
}

TEST(CalibrationInput, ParallelTargetPlanesAreDegenerate) {
  Scenario s = wide_angle();
  s.geometry.same_orientation = true;
  s.geometry.min_tilt_rad = 0.4;
  const auto views = good_views(s, 8, test::seed_from_test_name());
  const std::string msg =
      error_message<NumericalError>([&] { (void)calibrate_central(s.target, views, s.options); });
  EXPECT_THAT(msg, HasSubstr("nearly parallel"));
  EXPECT_THAT(msg, HasSubstr("focal length is not observable"));
}

TEST(CalibrationInput, FrontoParallelViewsAreDegenerate) {
  Scenario s = pinhole_25mm();
  s.geometry.same_orientation = true;
  s.geometry.min_tilt_rad = 0.0;
  const auto views = good_views(s, 6, test::seed_from_test_name());
  const std::string msg =
      error_message<NumericalError>([&] { (void)calibrate_central(s.target, views, s.options); });
  EXPECT_THAT(msg, HasSubstr("parallel"));
}

TEST(CalibrationInput, ImagesOfDifferentSizesAreRejected) {
  const Scenario s = wide_angle();
  auto views = good_views(s, 6, test::seed_from_test_name());
  views[4].image_width = 1280;
  views[4].image_height = 1024;
  const std::string msg =
      error_message<InputError>([&] { (void)calibrate_central(s.target, views, s.options); });
  EXPECT_THAT(msg, HasSubstr("different sizes"));
  EXPECT_THAT(msg, HasSubstr(views[0].image_name + " is 1920x1200"));
  EXPECT_THAT(msg, HasSubstr(views[4].image_name + " is 1280x1024"));
}

TEST(CalibrationInput, WrongPointCountIsRejected) {
  const Scenario s = wide_angle();
  auto views = good_views(s, 6, test::seed_from_test_name());
  views[2].image_points_px.pop_back();
  const std::string msg =
      error_message<InputError>([&] { (void)calibrate_central(s.target, views, s.options); });
  EXPECT_THAT(msg, HasSubstr(views[2].image_name + ": detection has 62 points"));
}

TEST(CalibrationInput, InvalidOptionsNameTheField) {
  const Scenario s = wide_angle();
  const auto views = good_views(s, 6, test::seed_from_test_name());
  CentralCalibrationOptions o;
  o.model = CameraModel::kTelecentric;
  EXPECT_THAT(error_message<InputError>([&] { (void)calibrate_central(s.target, views, o); }),
              HasSubstr("model must be pinhole or scheimpflug"));
  o = {};
  o.min_views = 2;
  EXPECT_THAT(error_message<InputError>([&] { (void)calibrate_central(s.target, views, o); }),
              HasSubstr("min_views must be >= 3"));
  o = {};
  o.function_tolerance = 0;
  EXPECT_THAT(error_message<InputError>([&] { (void)calibrate_central(s.target, views, o); }),
              HasSubstr("function_tolerance"));
}

TEST(CalibrationInput, NonConvergenceNamesTheOption) {
  Scenario s = scheimpflug();
  s.options.max_iterations = 2;  // the full problem needs ~20 from the pinhole start
  const auto views = good_views(s, 12, test::seed_from_test_name());
  const std::string msg =
      error_message<NumericalError>([&] { (void)calibrate_central(s.target, views, s.options); });
  EXPECT_THAT(msg, HasSubstr("did not converge"));
  EXPECT_THAT(msg, HasSubstr("max_iterations"));
}

// Without lens distortion the tilt is exactly a change of K and pose (intrinsics.h), so the
// problem is rank-deficient: the calibration must refuse rather than report a number.
TEST(CalibrationInput, TiltWithoutDistortionIsNotObservable) {
  Scenario s = scheimpflug();
  s.camera.params.segment(4, 5).setZero();
  s.options.estimate_k1 = s.options.estimate_k2 = false;
  s.noise_px = 0;
  const auto views = good_views(s, 12, test::seed_from_test_name());
  const std::string msg =
      error_message<NumericalError>([&] { (void)calibrate_central(s.target, views, s.options); });
  EXPECT_THAT(msg, HasSubstr("not observable"));
}

// The tangential terms with a free tilt, on the narrow-field camera: they and the tilt are
// told apart only by second-order effects (a pinhole fit with p1, p2 reproduces this tilted
// camera's exact images to 0.0002 px RMS), so the calibration must refuse to report a
// covariance: the linearisation check names the tilt, the tangential term and the principal
// point coordinate that trade off (tau_x, p1, cy for a tilt about x).
TEST(CalibrationInput, TiltWithTangentialTermsIsNotObservable) {
  Scenario s = scheimpflug_narrow();
  s.options.estimate_tangential = true;
  const auto views = good_views(s, 8, test::seed_from_test_name());
  const std::string msg =
      error_message<NumericalError>([&] { (void)calibrate_central(s.target, views, s.options); });
  EXPECT_THAT(msg, HasSubstr("not separately observable"));
  EXPECT_THAT(msg, HasSubstr("tau_x"));
  EXPECT_THAT(msg, HasSubstr("p1"));
  EXPECT_THAT(msg, HasSubstr("estimate_tangential = false"));
}

TEST(CalibrationOptions, TangentialTermsDefaultToOffOnlyWithAFreeTilt) {
  CentralCalibrationOptions o;
  EXPECT_TRUE(o.tangential_estimated());  // pinhole
  o.model = CameraModel::kScheimpflug;
  EXPECT_FALSE(o.tangential_estimated());
  o.fix_tilt = true;
  EXPECT_TRUE(o.tangential_estimated());
  o.estimate_tangential = false;
  EXPECT_FALSE(o.tangential_estimated());
  o.fix_tilt = false;
  o.estimate_tangential = true;
  EXPECT_TRUE(o.tangential_estimated());
}

// Fixed parameters stay at their fixed values, with zero rows in the covariance, and the
// degrees of freedom count only the free ones.
TEST(CalibrationOptions, FixFlagsHoldParameters) {
  Scenario s = scheimpflug();
  const auto views = good_views(s, 10, test::seed_from_test_name());
  s.options.fix_principal_point = true;
  s.options.fix_tilt = true;
  s.options.initial_tau_x = 0.06;  // the true tilt, as a mount design value would give it
  s.options.initial_tau_y = -0.17;
  const CentralCalibrationResult r = calibrate_central(s.target, views, s.options);
  EXPECT_EQ(r.camera.params[2], (2448 - 1) * 0.5);
  EXPECT_EQ(r.camera.params[3], (2048 - 1) * 0.5);
  EXPECT_EQ(r.camera.params[9], 0.06);
  EXPECT_EQ(r.camera.params[10], -0.17);
  for (int i : {2, 3, 6, 7, 8, 9, 10}) {
    EXPECT_EQ(r.camera_covariance.row(i).norm(), 0.0) << i;
    EXPECT_EQ(r.camera_covariance.col(i).norm(), 0.0) << i;
  }
  EXPECT_EQ(r.num_free_params, 4 + 6 * 10);  // fx, fy, k1, k2 and the poses
  EXPECT_GT(r.camera_sigma()[0], 0.0);
}

// ---------------------------------------------------------------------------------------
// Pitch uncertainty and JSON.

// The images do not depend on a common scale of target and translations, so u_pitch leaves
// the intrinsics' covariance unchanged and adds (u/p)² t tᵀ to each translation block.
TEST(CalibrationResult, PitchUncertaintyEntersOnlyTheTranslations) {
  const Scenario s = wide_angle();
  const auto views = good_views(s, 8, test::seed_from_test_name());
  Target uncertain = s.target;
  uncertain.u_pitch_mm = 0.006;  // 2e-4 relative
  const auto a = calibrate_central(s.target, views, s.options);
  const auto b = calibrate_central(uncertain, views, s.options);
  EXPECT_EQ(a.camera.params, b.camera.params);
  EXPECT_EQ(a.camera_covariance, b.camera_covariance);
  for (int v = 0; v < a.num_views(); ++v) {
    const Eigen::Vector3d t = a.views[v].cam_from_target.translation_mm;
    const Eigen::Matrix3d added = b.views[v].pose_covariance.bottomRightCorner<3, 3>() -
                                  a.views[v].pose_covariance.bottomRightCorner<3, 3>();
    EXPECT_LT((added - 4e-8 * t * t.transpose()).norm(), 1e-12 * t.squaredNorm());
    const Eigen::Matrix3d rot_a = a.views[v].pose_covariance.topLeftCorner<3, 3>();
    const Eigen::Matrix3d rot_b = b.views[v].pose_covariance.topLeftCorner<3, 3>();
    EXPECT_EQ(rot_a, rot_b) << (rot_a - rot_b).norm();
  }
}

TEST(CalibrationResult, JsonHoldsCameraCovarianceAndProvenance) {
  const Scenario s = scheimpflug();
  auto views = good_views(s, 10, test::seed_from_test_name());
  for (std::size_t i = 0; i < views.size(); ++i)
    views[i].image_sha256 = std::string(63, '0') + std::to_string(i % 10);
  const CentralCalibrationResult r = calibrate_central(s.target, views, s.options);
  const Json j = parse_json(dump_json(to_json(r)), "calibration");  // through the file form

  EXPECT_EQ(j.at("schema"), "tracemet.camera_calibration/1");
  // The camera member is exactly what camera_from_json reads (sensor.h's calibration).
  const Camera back = camera_from_json(j.at("camera"), "calibration: camera");
  EXPECT_EQ(back.model, CameraModel::kScheimpflug);
  EXPECT_EQ(back.width, 2448);
  EXPECT_EQ(back.params, r.camera.params);  // nlohmann round-trips doubles exactly

  const auto& names = param_names(CameraModel::kScheimpflug);
  EXPECT_EQ(j.at("param_names").get<std::vector<std::string>>(), names);
  const Json& cov = j.at("camera_covariance");
  ASSERT_EQ(cov.size(), names.size());
  for (std::size_t a = 0; a < names.size(); ++a) {
    ASSERT_EQ(cov[a].size(), names.size());
    for (std::size_t b = 0; b < names.size(); ++b)
      EXPECT_EQ(cov[a][b].get<double>(), r.camera_covariance(a, b));
  }
  EXPECT_LT((r.camera_covariance - r.camera_covariance.transpose()).norm(),
            1e-12 * r.camera_covariance.norm());
  // Fixed parameters (p1, p2, k3 here) have zero rows.
  EXPECT_EQ(r.camera_covariance.row(6).norm(), 0.0);
  EXPECT_EQ(j.at("camera_sigma").at("fx").get<double>(), r.camera_sigma()[0]);

  EXPECT_EQ(j.at("rms_px").get<double>(), r.rms_px);
  EXPECT_EQ(j.at("num_views"), 10);
  EXPECT_EQ(j.at("num_points"), 10 * 44);
  ASSERT_EQ(j.at("views").size(), 10u);
  EXPECT_EQ(j.at("views")[3].at("sha256"), views[3].image_sha256);
  EXPECT_EQ(j.at("views")[3].at("image"), views[3].image_name);
  EXPECT_EQ(j.at("target").at("id"), "test_target");
  EXPECT_EQ(j.at("software"), std::string("tracemet ") + TRACEMET_VERSION);
  EXPECT_THAT(j.at("date_utc").get<std::string>(),
              ::testing::MatchesRegex("[0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9]{2}:[0-9]{2}:[0-9]{2}Z"));
  EXPECT_EQ(j.at("options").at("model"), "scheimpflug");
  EXPECT_THAT(j.at("summary").at("termination").get<std::string>(), HasSubstr("CONVERGENCE"));

  // The id hashes the content, not the date.
  CentralCalibrationResult later = r;
  later.date_utc = "2099-01-01T00:00:00Z";
  EXPECT_EQ(to_json(later).at("id"), j.at("id"));
  later.camera.params[0] += 1e-9;
  EXPECT_NE(to_json(later).at("id"), j.at("id"));
}

}  // namespace
}  // namespace tracemet
