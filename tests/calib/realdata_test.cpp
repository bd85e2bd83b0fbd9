// Real data (label realdata): calibrates the camera of shared/data/linelight-calib from its
// 12 images of a 7x7 circle grid (37.5 mm pitch) and compares with OpenCV and with the
// authors' Parameters.xml (shared/data/README.md). Skipped when the data is absent.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "calib/detect.h"
#include "calib/intrinsics.h"
#include "calib/target.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "test_util.h"

namespace tracemet {
namespace {

// Issue 3 acceptance: RMS reprojection error <= 0.15 px (plain cv::calibrateCamera reaches
// 0.099 px on this set).
constexpr double kMaxRmsPx = 0.15;
// The refinement minimises the same cost from OpenCV's optimum, so it may only differ from
// OpenCV's RMS by rounding (OpenCV works on float copies of the points: ~1e-5 px at 1000 px).
constexpr double kOpenCvRmsSlackPx = 1e-4;
// Authors' fx (shared/data/README.md, Parameters.xml cameraMatrix[0][0]) and the 0.5 %.
constexpr double kAuthorsFx = 1144.4393086789801;
constexpr double kFxRelTol = 0.005;

TEST(RealData, LinelightCameraCalibration) {
  const std::filesystem::path data = test::shared_data_dir();
  const std::filesystem::path pictures = data / "linelight-calib" / "calib_picture";
  if (data.empty() || !std::filesystem::is_directory(pictures))
    GTEST_SKIP() << "shared/data/linelight-calib is absent: real-data calibration not run";

  const Target target = read_target_certificate(
      std::string(TRACEMET_SOURCE_DIR) + "/artefacts/targets/linelight_circles_7x7_37p5mm.json");
  std::vector<TargetDetection> detections;
  for (int i = 0; i < 12; ++i) {
    const std::string path = (pictures / ("calib" + std::to_string(i) + ".jpg")).string();
    detections.push_back(detect_target_in_file(path, target));
    // Dark circles on a white board: the default (automatic polarity) finds all 12.
    EXPECT_TRUE(detections.back().found) << detections.back().message;
    EXPECT_EQ(detections.back().image_width, 1920);
    EXPECT_EQ(detections.back().image_height, 1080);
  }

  const CentralCalibrationResult r = calibrate_central(target, detections);
  const Eigen::VectorXd s = r.camera_sigma();
  const Eigen::VectorXd& p = r.camera.params;
  std::printf(
      "linelight-calib: %d views, %d points, rms %.4f px (OpenCV %.4f px), "
      "sigma %.4f px, %d iterations, %.2f s\n",
      r.num_views(), r.num_points, r.rms_px, r.summary.initial_rms_px, r.sigma_px,
      r.summary.iterations, r.summary.solve_time_s);
  std::printf("  fx %.3f ± %.3f  fy %.3f ± %.3f  (authors 1144.439, 1142.488)\n", p[0], s[0], p[1],
              s[1]);
  std::printf("  cx %.3f ± %.3f  cy %.3f ± %.3f  (authors 916.059, 522.050)\n", p[2], s[2], p[3],
              s[3]);
  std::printf(
      "  k1 %.5f ± %.5f  k2 %.5f ± %.5f  p1 %.6f ± %.6f  p2 %.6f ± %.6f  "
      "k3 %.5f ± %.5f\n",
      p[4], s[4], p[5], s[5], p[6], s[6], p[7], s[7], p[8], s[8]);
  std::printf("  (authors k1 -0.02961 k2 -0.00034 p1 0.007891 p2 -0.000394 k3 0.04591)\n");

  EXPECT_TRUE(r.summary.warnings.empty());
  EXPECT_EQ(r.num_views(), 12);
  EXPECT_LE(r.rms_px, kMaxRmsPx);
  EXPECT_LE(r.rms_px, r.summary.initial_rms_px + kOpenCvRmsSlackPx);
  EXPECT_NEAR(p[0] / kAuthorsFx, 1.0, kFxRelTol);
  for (int i = 0; i < s.size(); ++i) EXPECT_GT(s[i], 0.0) << param_names(r.camera.model)[i];

  // The calibration file can be written and its camera read back.
  const Json j = to_json(r);
  const std::string out = (test::scratch_dir() / "linelight_camera.json").string();
  write_file_atomic(out, dump_json(j));
  const Json back = read_json_file(out);
  EXPECT_EQ(camera_from_json(back.at("camera"), out).params, p);
  EXPECT_EQ(back.at("views").size(), 12u);
  EXPECT_EQ(back.at("views")[0].at("sha256").get<std::string>().size(), 64u);
  EXPECT_EQ(back.at("target").at("id"), "linelight_circles_7x7_37p5mm");
}

}  // namespace
}  // namespace tracemet
