// End to end: the stage direction calibrated (calib/stage_direction.h) from the stage-motion
// series of a calibration set rendered by the virtual scanner (acquire/sim/calibration_views.h,
// images/motion_SS_K.png), with the camera first calibrated from the same set's target views
// (as tests/sim/calibration_views_test.cpp and telecentric_calibration_test.cpp do), agrees with
// the stage direction in the set's truth.json within 4 reported σ. The synthetic-detection tests
// are tests/calib/stage_direction_test.cpp. Each test renders its preset's set (15 views and 2
// series at 0, 1, 2 mm, no laser images): 24-29 s each on 2 cores, almost all rendering.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "acquire/sim/calibration_views.h"
#include "calib/detect.h"
#include "calib/intrinsics.h"
#include "calib/stage_direction.h"
#include "calib/telecentric.h"
#include "core/json_reader.h"
#include "test_util.h"
#include "triangulate/sensor.h"

namespace tracemet::sim {
namespace {

// Each tangent component of n̂ − n_truth within this many of its reported σ (brief).
constexpr double kDirectionSigmas = 4.0;
// Residual of the motion fit: the detection noise of the rendered targets (chessboard corners
// RMS 0.030-0.066 px, circle centroids 0.0065-0.011 px against the truth:
// calibration_views_test.cpp, whose bounds are reused) plus the camera's own error.
constexpr double kChessboardRmsTolPx = 0.10;
constexpr double kCircleRmsTolPx = 0.025;

struct RenderedSet {
  CalibrationSetConfig set;
  SimConfig sensor;
  std::filesystem::path out;
  Json manifest;
  Eigen::Vector2d roi_offset;
  Eigen::Vector3d true_direction;
};

RenderedSet render(const std::string& preset) {
  RenderedSet s;
  s.set = preset_calibration_set_config(preset);
  s.sensor = preset_sim_config(s.set.sensor_preset);
  s.set.laser_images = false;  // target views and stage series only
  s.out = test::scratch_dir() / "set";
  (void)simulate_calibration_set(s.sensor, s.set, test::seed_from_test_name(), s.out);
  s.manifest = read_json_file((s.out / "calibset.json").string());
  const Json& roi = s.manifest.at("roi");
  s.roi_offset = Eigen::Vector2d(roi.at("x").get<double>(), roi.at("y").get<double>());
  const Json truth = read_json_file((s.out / "truth.json").string());
  s.true_direction =
      sensor_from_json(truth.at("calibration"), "truth.json").stage_direction_in_cam;
  return s;
}

// A detection in full-sensor pixels (image pixel (0, 0) is sensor pixel (roi.x, roi.y)).
TargetDetection detect(const RenderedSet& s, const std::string& file) {
  TargetDetection d = detect_target_in_file((s.out / file).string(), s.set.target);
  for (auto& uv : d.image_points_px) uv += s.roi_offset;
  d.image_width = s.manifest.at("image_width").get<int>();
  d.image_height = s.manifest.at("image_height").get<int>();
  return d;
}

std::vector<TargetDetection> target_views(const RenderedSet& s) {
  std::vector<TargetDetection> out;
  for (const auto& img : s.manifest.at("images"))
    if (img.at("kind") == "target") out.push_back(detect(s, img.at("file").get<std::string>()));
  return out;
}

std::vector<StageSeries> motion_series(const RenderedSet& s) {
  std::vector<StageSeries> out;
  for (const auto& m : s.manifest.at("motion_series")) {
    StageSeries series;
    series.name = "motion_" + std::to_string(m.at("series").get<int>());
    for (std::size_t k = 0; k < m.at("files").size(); ++k) {
      StageCapture c;
      c.detection = detect(s, m.at("files")[k].get<std::string>());
      c.stage_reading_mm = m.at("readings_mm")[k].get<double>();
      series.captures.push_back(std::move(c));
    }
    out.push_back(std::move(series));
  }
  return out;
}

// Prints the result against the truth and returns the normalised tangent errors.
Eigen::Vector2d compare(const std::string& label, const StageDirectionResult& r,
                        const Eigen::Vector3d& truth) {
  const Eigen::Vector2d err = r.tangent_basis.transpose() * (r.direction_in_cam - truth);
  const Eigen::Vector2d z(err[0] / std::sqrt(r.tangent_covariance(0, 0)),
                          err[1] / std::sqrt(r.tangent_covariance(1, 1)));
  const Eigen::Vector3d sigma = r.direction_sigma();
  std::printf("%s: n = (%+.6f %+.6f %+.6f) ± (%.1e %.1e %.1e), truth (%+.6f %+.6f %+.6f)\n"
              "   tangent errors %+.2e %+.2e = %+.2f σ %+.2f σ (σ images %.1e %.1e, camera "
              "%.1e %.1e); rms %.4f px, %d captures, %d iterations\n",
              label.c_str(), r.direction_in_cam.x(), r.direction_in_cam.y(),
              r.direction_in_cam.z(), sigma.x(), sigma.y(), sigma.z(), truth.x(), truth.y(),
              truth.z(), err[0], err[1], z[0], z[1], std::sqrt(r.tangent_covariance_images(0, 0)),
              std::sqrt(r.tangent_covariance_images(1, 1)),
              std::sqrt(r.tangent_covariance_camera(0, 0)),
              std::sqrt(r.tangent_covariance_camera(1, 1)), r.rms_px, r.num_captures,
              r.summary.iterations);
  for (const auto& w : r.summary.warnings) std::printf("   warning: %s\n", w.c_str());
  return z;
}

TEST(StageDirectionCalibrationSet, PinholeStageDirectionMatchesTheTruth) {
  const RenderedSet s = render("calib_pinhole");
  CentralCalibrationOptions o;
  o.estimate_k3 = false;  // f = 7246 px: k3 is not observable (calibration_views_test.cpp)
  const CentralCalibrationResult camera = calibrate_central(s.set.target, target_views(s), o);
  std::printf("camera: rms %.4f px over %d views\n", camera.rms_px, camera.num_views());
  const std::vector<StageSeries> series = motion_series(s);
  const StageDirectionResult r = calibrate_stage_direction(camera, s.set.target, series);
  EXPECT_THAT(r.summary.termination, ::testing::HasSubstr("CONVERGENCE"));
  EXPECT_EQ(r.num_captures, 6);
  EXPECT_EQ(r.depth_source, "images");
  EXPECT_LT(r.rms_px, kChessboardRmsTolPx);
  const Eigen::Vector2d z = compare("pinhole", r, s.true_direction);
  EXPECT_LE(std::abs(z[0]), kDirectionSigmas);
  EXPECT_LE(std::abs(z[1]), kDirectionSigmas);
}

TEST(StageDirectionCalibrationSet, ScheimpflugStageDirectionMatchesTheTruth) {
  const RenderedSet s = render("calib_scheimpflug");
  CentralCalibrationOptions o;
  o.model = CameraModel::kScheimpflug;
  o.estimate_k3 = false;
  const CentralCalibrationResult camera = calibrate_central(s.set.target, target_views(s), o);
  std::printf("camera: rms %.4f px over %d views\n", camera.rms_px, camera.num_views());
  const StageDirectionResult r =
      calibrate_stage_direction(camera, s.set.target, motion_series(s));
  EXPECT_LT(r.rms_px, kChessboardRmsTolPx);
  const Eigen::Vector2d z = compare("scheimpflug", r, s.true_direction);
  EXPECT_LE(std::abs(z[0]), kDirectionSigmas);
  EXPECT_LE(std::abs(z[1]), kDirectionSigmas);
}

TEST(StageDirectionCalibrationSet, TelecentricStageDirectionMatchesTheTruth) {
  const RenderedSet s = render("calib_telecentric");
  const std::vector<TargetDetection> views = target_views(s);
  const std::vector<StageSeries> series = motion_series(s);
  StageDirectionOptions o;
  // The sign of n_z is set-up knowledge (seed 000: the part moves away from the camera), which
  // the images cannot give; the sim's stage moves the part away (n_z > 0).
  ASSERT_GT(s.true_direction.z(), 0.0);
  o.depth_sign = +1;
  // The certificate's u_pitch (5e-4 relative) reaches n_d through the magnification; the images
  // are rendered with the exact pitch, so also check against the noise-only σ (target with
  // u_pitch_mm = 0), as telecentric_calibration_test.cpp does for the camera.
  Target exact_pitch = s.set.target;
  exact_pitch.u_pitch_mm = 0;
  for (const Target* target : std::initializer_list<const Target*>{&s.set.target, &exact_pitch}) {
    const TelecentricCalibrationResult camera = calibrate_telecentric(*target, views);
    std::printf("camera (u_pitch_mm %g): rms %.4f px over %d views\n", target->u_pitch_mm,
                camera.rms_px, camera.num_views());
    const StageDirectionResult r = calibrate_stage_direction(camera, *target, series, o);
    EXPECT_THAT(r.summary.termination, ::testing::HasSubstr("CONVERGENCE"));
    EXPECT_EQ(r.depth_source, "unit_norm");
    EXPECT_LT(r.rms_px, kCircleRmsTolPx);
    const Eigen::Vector2d z =
        compare(target->u_pitch_mm > 0 ? "telecentric" : "telecentric, noise-only σ", r,
                s.true_direction);
    EXPECT_LE(std::abs(z[0]), kDirectionSigmas);
    EXPECT_LE(std::abs(z[1]), kDirectionSigmas);
  }
}

}  // namespace
}  // namespace tracemet::sim
