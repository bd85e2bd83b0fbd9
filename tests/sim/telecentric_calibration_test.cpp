// End to end: the telecentric camera calibrated (calib/telecentric.h) from a calibration set
// rendered by the virtual scanner (acquire/sim/calibration_views.h, preset calib_telecentric)
// and detected with calib/detect.h agrees with the camera in the set's truth.json within the
// reported uncertainty. The synthetic-view tests are tests/calib/telecentric_test.cpp.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "acquire/sim/calibration_views.h"
#include "calib/detect.h"
#include "calib/telecentric.h"
#include "core/json_reader.h"
#include "test_util.h"
#include "triangulate/sensor.h"

namespace tracemet::sim {
namespace {

// Every estimated parameter within this many of its reported σ of the truth (issue acceptance).
constexpr double kCalibSigmas = 4.0;
// Blob centroids of the rendered circles sit within RMS 0.0065-0.011 px of the true centres
// (tests/sim/calibration_views_test.cpp, kTelecentricCircleRmsTolPx 0.025 px); the calibration
// residual is that detection noise (measured RMS 0.0080 px), so the same bound applies.
constexpr double kRmsTolPx = 0.025;
// The view tilt, which neither the mirror branch nor OpenCV's choice of the first corner
// changes, against truth.json's tilt_rad: measured max 1.9e-5 rad; bound ~5x.
constexpr double kTiltTolRad = 1e-4;

TEST(TelecentricCalibrationSet, CameraCalibratedFromARenderedSetMatchesTheTruth) {
  CalibrationSetConfig set = preset_calibration_set_config("calib_telecentric");
  const SimConfig sensor = preset_sim_config(set.sensor_preset);
  set.laser_images = false;  // the camera calibration needs the target views only
  set.motion_series = 0;
  const auto out = test::scratch_dir() / "set";
  (void)simulate_calibration_set(sensor, set, test::seed_from_test_name(), out);

  const Json manifest = read_json_file((out / "calibset.json").string());
  const Json& roi = manifest.at("roi");
  // Image pixel (0, 0) is sensor pixel (roi.x, roi.y); the camera model is in sensor pixels.
  const Eigen::Vector2d roi_offset(roi.at("x").get<double>(), roi.at("y").get<double>());
  std::vector<TargetDetection> detections;
  for (const auto& img : manifest.at("images")) {
    if (img.at("kind") != "target") continue;
    TargetDetection d =
        detect_target_in_file((out / img.at("file").get<std::string>()).string(), set.target);
    ASSERT_TRUE(d.found) << d.message;
    for (auto& uv : d.image_points_px) uv += roi_offset;
    d.image_width = manifest.at("image_width").get<int>();
    d.image_height = manifest.at("image_height").get<int>();
    detections.push_back(std::move(d));
  }
  ASSERT_EQ(static_cast<int>(detections.size()), set.view_count);

  const Json truth = read_json_file((out / "truth.json").string());
  const Camera true_camera = sensor_from_json(truth.at("calibration"), "truth.json").camera;
  ASSERT_EQ(true_camera.model, CameraModel::kTelecentric);
  // The truth has k2 = 0 and the distortion centre on the axis: estimate m, u0, v0, k1.
  ASSERT_EQ(true_camera.params[4], 0.0);
  ASSERT_EQ(true_camera.params[5], 0.0);
  ASSERT_EQ(true_camera.params[6], 0.0);
  const TelecentricCalibrationResult r = calibrate_telecentric(set.target, detections);
  EXPECT_THAT(r.summary.termination, ::testing::HasSubstr("CONVERGENCE"));
  EXPECT_TRUE(r.summary.warnings.empty());
  EXPECT_EQ(r.num_views(), set.view_count);
  std::printf("%d views: rms %.4f px, sigma_px %.4f, closed-form rms %.3f px, %d iterations\n",
              r.num_views(), r.rms_px, r.sigma_px, r.summary.initial_rms_px, r.summary.iterations);
  EXPECT_LT(r.rms_px, kRmsTolPx);

  // The certificate's u_pitch (5e-4 relative) dominates σ(m) and σ(k1); the images are rendered
  // with exactly pitch_mm, so the calibration is also checked against its noise-only σ (the same
  // target with u_pitch_mm = 0: identical parameters, covariance without the pitch term).
  Target exact_pitch = set.target;
  exact_pitch.u_pitch_mm = 0;
  const TelecentricCalibrationResult noise_only = calibrate_telecentric(exact_pitch, detections);
  ASSERT_EQ(noise_only.camera.params, r.camera.params);
  const auto& names = param_names(CameraModel::kTelecentric);
  for (const TelecentricCalibrationResult* result : {&r, &noise_only}) {
    const Eigen::VectorXd sigma = result->camera_sigma();
    std::printf(" u_pitch_mm %g:\n", result->target.u_pitch_mm);
    for (int i = 0; i < 7; ++i) {
      const double err = result->camera.params[i] - true_camera.params[i];
      if (sigma[i] == 0) {  // held: k2, xd, yd at the truth's 0
        EXPECT_EQ(err, 0.0) << names[i];
        continue;
      }
      std::printf("  %-12s %+.6e ± %.2e (truth %+.6e, %+.2f σ)\n", names[i].c_str(),
                  result->camera.params[i], sigma[i], true_camera.params[i], err / sigma[i]);
      EXPECT_LE(std::abs(err), kCalibSigmas * sigma[i]) << names[i];
    }
  }

  double worst_tilt = 0;
  for (int v = 0; v < r.num_views(); ++v) {
    const double tilt =
        std::acos(std::min(1.0, std::abs(r.views[v].cam_from_target.rotation()(2, 2))));
    worst_tilt =
        std::max(worst_tilt, std::abs(tilt - truth.at("views")[v].at("tilt_rad").get<double>()));
    EXPECT_TRUE(on_telecentric_branch(r.views[v].cam_from_target.rotation()));
  }
  std::printf("  worst tilt error %.2e rad\n", worst_tilt);
  EXPECT_LE(worst_tilt, kTiltTolRad);
}

}  // namespace
}  // namespace tracemet::sim
