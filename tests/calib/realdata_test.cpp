// Real data (label realdata): calibrates the camera of shared/data/linelight-calib from its
// 12 images of a 7x7 circle grid (37.5 mm pitch) and compares with OpenCV and with the
// authors' Parameters.xml (shared/data/README.md); then the laser plane from the 12 laser
// images of the same poses, compared with the authors' plane. Skipped when the data is absent.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "calib/detect.h"
#include "calib/intrinsics.h"
#include "calib/laser_plane.h"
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

// ---- Laser plane --------------------------------------------------------------------------
// light_picture/lightN.jpg shows the laser on the target at the pose of calib_picture/calibN.jpg:
// the board is visible in both, so the pairing is checked by detecting it in the laser image.
// The stripe core saturates all three channels of these JPEGs and the red halo is ~15 rows wide
// (the laser is brighter than the white board by far), so the laser image given to the stripe
// extractor is the green channel of lightN minus that of calibN (the same pose without the
// laser): the narrow core on a black background, without the print. The authors' plane
// (Parameters.xml, A x + B y + C z = D) came from a cross-ratio method with their own camera
// calibration: a reference, not the truth (shared/data/README.md).

// The pairing: the board found in every laser image within this RMS of its position in the
// target image of the same index (the laser adds bright pixels across some circles, which
// moves their centroids by up to ~0.5 px; a different pose would be off by tens of px).
constexpr double kPairingRmsPx = 1.0;
// Agreement with the authors' plane. Their 154 stripe feature points (pointcloud.txt) lie on
// their plane with 0.23 mm RMS and span ~220 mm along the line and ~70 mm in depth, so two sound
// estimates from these images, made with different camera calibrations and methods, can differ
// by a tilt of ~0.23 mm / 70 mm ≈ 3 mrad; the bound is ~3x that, 10 mrad. Our own σ (~0.7 mrad,
// from the stripe σ and the camera/pose covariance) does not contain their errors nor the model
// errors of JPEG stripes, so it is not a bound here. The offset: the stripe points are ~510 mm
// from the camera, so a tilt within the angle bound about their centroid moves d by up to
// 510 mm · 10 mrad ≈ 5 mm.
constexpr double kMaxAngleToAuthorsRad = 0.010;
constexpr double kMaxOffsetToAuthorsMm = 5.0;

struct AuthorsPlane {
  Plane plane;
  std::vector<Eigen::Vector3d> points;  // pointcloud.txt
};

AuthorsPlane authors_plane(const std::filesystem::path& dir) {
  AuthorsPlane a;
  cv::FileStorage fs((dir / "Parameters.xml").string(), cv::FileStorage::READ);
  const double fa = fs["Formular_A"].real(), fb = fs["Formular_B"].real(),
               fc = fs["Formular_C"].real(), fd = fs["Formular_D"].real();
  const Eigen::Vector3d n(fa, fb, fc);
  // A x + B y + C z = D  ⇔  n̂·p − D/|n| = 0.
  a.plane.normal = n.normalized();
  a.plane.d = -fd / n.norm();
  std::ifstream in(dir / "pointcloud.txt");
  double x, y, z;
  while (in >> x >> y >> z) a.points.emplace_back(x, y, z);
  return a;
}

TEST(RealData, LinelightLaserPlane) {
  const std::filesystem::path data = test::shared_data_dir();
  const std::filesystem::path dir = data / "linelight-calib";
  if (data.empty() || !std::filesystem::is_directory(dir / "calib_picture") ||
      !std::filesystem::is_directory(dir / "light_picture"))
    GTEST_SKIP() << "shared/data/linelight-calib is absent: real-data laser-plane calibration "
                    "not run";
  const Target target = read_target_certificate(
      std::string(TRACEMET_SOURCE_DIR) + "/artefacts/targets/linelight_circles_7x7_37p5mm.json");
  std::vector<TargetDetection> detections;
  std::vector<LaserImageView> lasers;
  double worst_pairing_px = 0;
  for (int i = 0; i < 12; ++i) {
    const std::string calib =
        (dir / "calib_picture" / ("calib" + std::to_string(i) + ".jpg")).string();
    const std::string light =
        (dir / "light_picture" / ("light" + std::to_string(i) + ".jpg")).string();
    detections.push_back(detect_target_in_file(calib, target));
    ASSERT_TRUE(detections.back().found) << detections.back().message;
    const TargetDetection in_light = detect_target_in_file(light, target);
    ASSERT_TRUE(in_light.found) << in_light.message;
    double sq = 0;
    for (std::size_t k = 0; k < in_light.image_points_px.size(); ++k)
      sq += (in_light.image_points_px[k] - detections.back().image_points_px[k]).squaredNorm();
    const double pairing_rms = std::sqrt(sq / in_light.image_points_px.size());
    worst_pairing_px = std::max(worst_pairing_px, pairing_rms);
    EXPECT_LE(pairing_rms, kPairingRmsPx) << light << " is not at the pose of " << calib;

    const cv::Mat with_laser = cv::imread(light, cv::IMREAD_COLOR);
    const cv::Mat without = cv::imread(calib, cv::IMREAD_COLOR);
    ASSERT_FALSE(with_laser.empty() || without.empty());
    cv::Mat g_on, g_off, diff;
    cv::extractChannel(with_laser, g_on, 1);
    cv::extractChannel(without, g_off, 1);
    cv::subtract(g_on, g_off, diff);  // saturates at 0
    LaserImageView v;
    v.name = light;
    v.target_image = calib;  // the CalibratedView::image_name of the pose
    v.image = diff;
    lasers.push_back(std::move(v));
  }
  const CentralCalibrationResult camera = calibrate_central(target, detections);
  LaserPlaneOptions options;
  // The board's white border reaches ~1 pitch beyond the outer circle centres.
  options.target_margin_pitch = 0.8;
  const LaserPlaneResult r = calibrate_laser_plane(camera, lasers, options);
  const AuthorsPlane authors = authors_plane(dir);

  Plane ours = r.plane_in_cam;
  const Plane& theirs = authors.plane;
  if (ours.normal.dot(theirs.normal) < 0) {
    ours.normal = -ours.normal;
    ours.d = -ours.d;
  }
  const double angle =
      std::atan2(ours.normal.cross(theirs.normal).norm(), ours.normal.dot(theirs.normal));
  const double offset = ours.d - theirs.d;
  double sq = 0;
  for (const auto& p : authors.points) sq += std::pow(ours.signed_distance(p), 2);
  const double their_points_rms = std::sqrt(sq / authors.points.size());
  std::ostringstream report;
  report.precision(5);
  report << "linelight laser plane: " << r.summary.num_views << " views, " << r.summary.num_points
         << " points (" << r.summary.rejected_outliers << " outliers), rms " << r.summary.rms_mm
         << " mm (stripe sigma predicts " << r.summary.expected_rms_stripe_mm
         << " mm); board pairing worst rms " << worst_pairing_px << " px\n"
         << "  ours:    n = (" << ours.normal.transpose() << "), d = " << ours.d << " mm, u_normal "
         << r.u_normal_rad() << " rad, u_d " << r.u_d_mm() << " mm\n"
         << "  budget sigma(alpha, beta, d): stripe ("
         << r.covariance_stripe.diagonal().cwiseSqrt().transpose() << "), camera/poses ("
         << r.covariance_camera_poses.diagonal().cwiseSqrt().transpose() << ")\n"
         << "  authors: n = (" << theirs.normal.transpose() << "), d = " << theirs.d << " mm\n"
         << "  angle between normals " << angle << " rad (" << angle * 180 / M_PI
         << " deg), offset difference " << offset << " mm; authors' 154 points to our plane: rms "
         << their_points_rms << " mm\n";
  for (const auto& v : r.views)
    report << "  " << std::filesystem::path(v.name).filename().string() << ": " << v.num_points
           << " of " << v.stripe_points << " points (" << v.rejected_outside_target
           << " off the board, " << v.rejected_outliers << " outliers), rms " << v.rms_mm
           << " mm\n";
  for (const auto& w : r.summary.warnings) report << "  warning: " << w << "\n";
  std::cout << report.str();
  RecordProperty("laser_plane_normal_angle_to_authors_rad", std::to_string(angle));
  RecordProperty("laser_plane_offset_minus_authors_mm", std::to_string(offset));
  RecordProperty("laser_plane_u_normal_rad", std::to_string(r.u_normal_rad()));
  RecordProperty("laser_plane_u_d_mm", std::to_string(r.u_d_mm()));
  RecordProperty("laser_plane_rms_mm", std::to_string(r.summary.rms_mm));
  RecordProperty("authors_points_rms_to_our_plane_mm", std::to_string(their_points_rms));

  EXPECT_EQ(r.summary.num_views, 12);
  EXPECT_LE(angle, kMaxAngleToAuthorsRad);
  EXPECT_LE(std::abs(offset), kMaxOffsetToAuthorsMm);
}

}  // namespace
}  // namespace tracemet
