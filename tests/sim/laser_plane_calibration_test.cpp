// End to end: the laser plane calibrated (calib/laser_plane.h) from a calibration set rendered
// by the virtual scanner (acquire/sim/calibration_views.h: target views and laser images of the
// same poses), with the camera calibrated from the target views as the camera-calibration sim
// tests do, agrees with the sheet in the set's truth.json within the reported uncertainty. The
// synthetic tests are tests/calib/laser_plane_test.cpp.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "acquire/sim/calibration_views.h"
#include "calib/detect.h"
#include "calib/intrinsics.h"
#include "calib/laser_plane.h"
#include "calib/telecentric.h"
#include "core/json_reader.h"
#include "test_util.h"
#include "triangulate/sensor.h"

namespace tracemet::sim {
namespace {

// The normal (two tangent angles) and d within this many of their reported σ of the truth (the
// brief's acceptance; 3 values per preset: a false failure ~2e-4).
constexpr double kSigmas = 4.0;
// Telecentric poses resolved by the laser lines: depth within 5σ (15 views compared), and the
// target normal of the resolved branch within 0.01 of the truth (the other branch is off by
// 2·sin(tilt) >= 0.34 at the preset's 10° minimum tilt).
constexpr double kDepthSigmas = 5.0;
constexpr double kBranchNormalTol = 0.01;

Eigen::Isometry3d pose_of(const Json& j) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) t.linear()(i, k) = j.at("rotation")[i][k].get<double>();
  for (int i = 0; i < 3; ++i) t.translation()[i] = j.at("translation_mm")[i].get<double>();
  return t;
}

// The truth pose in the numbering OpenCV chose (calib/target.h: the 180° turn of the grid, i.e.
// object point k ↔ N−1−k, is the same physical target): the candidate nearest to `estimate`.
Eigen::Isometry3d truth_in_detected_numbering(const Eigen::Isometry3d& truth, const Target& t,
                                              const Eigen::Isometry3d& estimate) {
  Eigen::Isometry3d turned = Eigen::Isometry3d::Identity();
  turned.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  turned.translation() = object_points(t).back();
  const Eigen::Isometry3d alt = truth * turned;
  return (alt.linear() - estimate.linear()).norm() < (truth.linear() - estimate.linear()).norm()
             ? alt
             : truth;
}

struct Case {
  std::string preset;
};

class LaserPlaneCalibrationSet : public ::testing::TestWithParam<Case> {};

TEST_P(LaserPlaneCalibrationSet, PlaneFromRenderedLaserImagesMatchesTheTruth) {
  const auto t0 = std::chrono::steady_clock::now();
  CalibrationSetConfig set = preset_calibration_set_config(GetParam().preset);
  const SimConfig sensor = preset_sim_config(set.sensor_preset);
  set.motion_series = 0;  // the stage series belong to the stage-direction calibration
  const auto out = test::scratch_dir() / "set";
  (void)simulate_calibration_set(sensor, set, test::seed_from_test_name(), out);
  const double render_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // ---- Camera calibration from the target views (as tests/sim/telecentric_calibration_test).
  const Json manifest = read_json_file((out / "calibset.json").string());
  const Json& roi_json = manifest.at("roi");
  const Roi roi{roi_json.at("x").get<int>(), roi_json.at("y").get<int>(),
                roi_json.at("width").get<int>(), roi_json.at("height").get<int>()};
  const Eigen::Vector2d roi_offset(roi.x, roi.y);
  std::map<int, std::string> target_image_of_view;
  std::vector<TargetDetection> detections;
  std::vector<LaserImageView> laser_images;
  for (const auto& img : manifest.at("images")) {
    const std::string path = (out / img.at("file").get<std::string>()).string();
    if (img.at("kind") == "target") {
      const int view = img.at("view").get<int>();
      TargetDetection d = detect_target_in_file(path, set.target);
      ASSERT_TRUE(d.found) << d.message;
      for (auto& uv : d.image_points_px) uv += roi_offset;
      d.image_width = manifest.at("image_width").get<int>();
      d.image_height = manifest.at("image_height").get<int>();
      target_image_of_view[view] = d.image_name;
      detections.push_back(std::move(d));
    }
  }
  for (const auto& img : manifest.at("images"))
    if (img.at("kind") == "laser")
      laser_images.push_back(read_laser_image((out / img.at("file").get<std::string>()).string(),
                                              target_image_of_view.at(img.at("view").get<int>()),
                                              roi));
  ASSERT_EQ(static_cast<int>(laser_images.size()), set.view_count);

  const Json truth = read_json_file((out / "truth.json").string());
  const SheetOfLightSensor true_sensor = sensor_from_json(truth.at("calibration"), "truth.json");
  CameraCalibrationResult camera;
  if (sensor.camera.is_telecentric()) {
    camera = calibrate_telecentric(set.target, detections);
  } else {
    CentralCalibrationOptions o;
    o.model = sensor.camera.model;
    o.estimate_k3 = false;  // f = 7246 px: not observable (calibration_views_test)
    o.estimate_tangential = false;
    // Scheimpflug: start from the mount's design tilt (intrinsics.h), tangential terms off.
    if (o.model == CameraModel::kScheimpflug) o.initial_tau_x = 0.05;
    camera = calibrate_central(set.target, detections, o);
  }
  EXPECT_EQ(camera.num_views(), set.view_count);

  // ---- Laser plane from the laser images, with the sensor's noise model.
  LaserPlaneOptions options;
  // The manifest's read_noise_dn includes the quantisation and the background shot noise.
  options.stripe.noise.read_noise_dn = manifest.at("noise").at("read_noise_dn").get<double>();
  options.stripe.noise.dn_per_electron = manifest.at("noise").at("dn_per_electron").get<double>();
  const LaserPlaneResult r = calibrate_laser_plane(camera, laser_images, options);
  const double total_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const Plane& est = r.plane_in_cam;
  Plane tru = true_sensor.laser_plane_in_cam;
  if (tru.normal.dot(est.normal) < 0) {
    tru.normal = -tru.normal;
    tru.d = -tru.d;
  }
  const double angle = std::atan2(est.normal.cross(tru.normal).norm(), est.normal.dot(tru.normal));
  const double c = est.normal.dot(tru.normal);
  const Eigen::Vector3d err(-r.tangent_basis.col(0).dot(tru.normal) / c,
                            -r.tangent_basis.col(1).dot(tru.normal) / c, est.d - tru.d);
  std::printf(
      "%s: %d views, %d points (%d outliers), camera rms %.4f px; render %.1f s, total %.1f s\n"
      "  normal (%.6f, %.6f, %.6f), truth (%.6f, %.6f, %.6f): angle %.3e rad, u_normal %.3e "
      "rad\n  d %.5f mm, truth %.5f mm: error %+.5f mm, u_d %.5f mm\n"
      "  normalised errors α %+.2f β %+.2f d %+.2f\n"
      "  budget σ(α) stripe %.2e camera/poses %.2e pitch %.2e; σ(d) stripe %.2e camera/poses "
      "%.2e pitch %.2e\n  rms %.4f mm (stripe σ predicts %.4f mm), eq 9 / first fit %.2e rad "
      "off\n",
      GetParam().preset.c_str(), r.summary.num_views, r.summary.num_points,
      r.summary.rejected_outliers, camera.rms_px, render_s, total_s, est.normal.x(), est.normal.y(),
      est.normal.z(), tru.normal.x(), tru.normal.y(), tru.normal.z(), angle, r.u_normal_rad(),
      est.d, tru.d, est.d - tru.d, r.u_d_mm(), err[0] / std::sqrt(r.covariance(0, 0)),
      err[1] / std::sqrt(r.covariance(1, 1)), r.u_d_mm() > 0 ? err[2] / r.u_d_mm() : 0.0,
      std::sqrt(r.covariance_stripe(0, 0)), std::sqrt(r.covariance_camera_poses(0, 0)),
      std::sqrt(r.covariance_pitch(0, 0)), std::sqrt(r.covariance_stripe(2, 2)),
      std::sqrt(r.covariance_camera_poses(2, 2)), std::sqrt(r.covariance_pitch(2, 2)),
      r.summary.rms_mm, r.summary.expected_rms_stripe_mm, r.summary.closed_form_angle_rad);
  for (const auto& w : r.summary.warnings) std::printf("  warning: %s\n", w.c_str());
  EXPECT_EQ(r.summary.num_views, set.view_count);
  EXPECT_TRUE(r.summary.warnings.empty());
  EXPECT_LE(std::abs(err[0]), kSigmas * std::sqrt(r.covariance(0, 0)));
  EXPECT_LE(std::abs(err[1]), kSigmas * std::sqrt(r.covariance(1, 1)));

  if (!sensor.camera.is_telecentric()) {
    EXPECT_LE(std::abs(err[2]), kSigmas * r.u_d_mm());
    // The images are rendered with exactly pitch_mm, so d is also within 4σ of its noise-only
    // σ (stripe + camera/poses, without the certificate's u_pitch term, which dominates σ(d)).
    const double u_d_noise = std::sqrt(r.covariance_stripe(2, 2) + r.covariance_camera_poses(2, 2));
    EXPECT_LE(std::abs(err[2]), kSigmas * u_d_noise);
    return;
  }
  // Telecentric: truth.json's sheet is in the same depth convention (d = 0), and every view's
  // branch and depth come back.
  EXPECT_EQ(tru.d, 0.0);
  EXPECT_EQ(est.d, 0.0);
  int mirrored = 0;
  for (const auto& v : r.views) {
    const int view = v.calibration_view;  // = the set's view index (all views were used)
    const Eigen::Isometry3d estimate = v.calibrated_view.cam_from_target.isometry();
    const Eigen::Isometry3d t = truth_in_detected_numbering(
        pose_of(truth.at("views")[view].at("cam_from_target")), set.target, estimate);
    const double normal_err = (estimate.linear().col(2) - t.linear().col(2)).norm();
    const double dz = estimate.translation().z() - t.translation().z();
    const double u_tz = std::sqrt(v.calibrated_view.pose_covariance(5, 5));
    mirrored += v.mirrored ? 1 : 0;
    std::printf(
        "  %s: %s, branch margin %.3f rad, target normal error %.1e, tz %+.4f mm "
        "(truth %+.4f, error %+.1e = %+.2f σ)\n",
        std::filesystem::path(v.name).filename().c_str(), v.mirrored ? "mirrored" : "as calibrated",
        v.branch_margin_rad, normal_err, estimate.translation().z(), t.translation().z(), dz,
        dz / u_tz);
    EXPECT_FALSE(v.branch_ambiguous) << v.name;
    EXPECT_LT(normal_err, kBranchNormalTol) << v.name;
    EXPECT_LE(std::abs(dz), kDepthSigmas * u_tz) << v.name;
  }
  std::printf("  %d of %zu views were on the other mirror branch\n", mirrored, r.views.size());
}

INSTANTIATE_TEST_SUITE_P(Presets, LaserPlaneCalibrationSet,
                         ::testing::Values(Case{"calib_pinhole"}, Case{"calib_telecentric"},
                                           Case{"calib_scheimpflug"}),
                         [](const auto& info) { return info.param.preset; });

}  // namespace
}  // namespace tracemet::sim
