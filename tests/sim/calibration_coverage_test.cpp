// Is the reported covariance honest? Issue 3 acceptance: over >= 50 calibration sets rendered by
// the virtual scanner with different noise seeds, the normalised errors (estimate - truth) / σ
// of the main parameters (focal length or magnification, principal point, Scheimpflug tilt,
// laser-plane normal, stage direction) have a standard deviation between 0.7 and 1.4.
//
// Each set is drawn like a real one: new image noise, new target poses, and a new actual pitch
// of the target, drawn from the certificate (pitch ± u_pitch), while the calibration is given
// the certificate's nominal pitch and its uncertainty; so the pitch term of the covariance is
// tested too. Smaller sets than the presets (8 views with their laser images, one stage series
// of 3 captures) keep this at ~15 s per set; label `slow` (not in the default test run).
//
// Also the scan-frame point of the image-centre pixel at a stage reading (central cameras),
// which depends on the camera, the laser plane and the stage direction together: it checks the
// cross-covariances of the sensor file, not only the diagonal blocks.
//
// Measured 2026-12-15 (50 sets each): pinhole fx 1.18, fy 1.18, cx 0.89, cy 1.00, plane 0.95 /
// 0.98, d 0.98, stage 0.87 / 1.04, point x/y/z 0.89 / 0.99 / 0.93; telecentric m 0.73, u0 0.96,
// v0 1.04, plane 1.26 / 1.20, stage 0.73 / 0.73; Scheimpflug fx 1.05, fy 1.01, cx 0.97, cy 1.17,
// tau 1.19 / 0.97, plane 0.96 / 1.17, d 1.07, stage 0.96 / 1.19, point 0.97 / 1.17 / 1.03 (all
// 50 converged; 19 min at 2 threads on a loaded machine). (Before the pitch term of the stage
// direction, calib/stage_direction.h step 3, the pinhole stage e2 was 2.22. Before the
// Scheimpflug model left the tangential terms to the tilt, intrinsics.h, 6 of 50 Scheimpflug
// sets did not converge in 200 iterations, 7 of 50 with 15 views.)
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "acquire/sim/calibration_views.h"
#include "acquire/sim/sim_config.h"
#include "calib/calibrate_set.h"
#include "core/json_reader.h"
#include "core/random.h"
#include "test_util.h"
#include "triangulate/sensor.h"
#include "triangulate/triangulate.h"

namespace tracemet::sim {
namespace {

namespace fs = std::filesystem;

constexpr int kSets = 50;               // issue 3: >= 50 repeated simulations
constexpr double kStdMin = 0.7;         // issue 3 acceptance band for std(normalised error)
constexpr double kStdMax = 1.4;
constexpr int kViews = 8;  // per set, except where a case says otherwise

struct Quantity {
  std::string name;
  std::vector<double> z;  // normalised errors, one per set
};

// Normalised errors of one calibration against the truth: camera parameters by index, and the
// unit vectors along the two tangent directions of their true value (e1 = the normalised
// component of the axis least aligned with it, e2 = n x e1), with σ from the covariance block.
void normalised_errors(const SheetOfLightSensor& est, const SheetOfLightSensor& truth,
                       const std::vector<int>& camera_params, std::vector<double>* z) {
  for (int i : camera_params) {
    const double s = std::sqrt(est.covariance(i, i));
    z->push_back((est.camera.params[static_cast<std::size_t>(i)] -
                  truth.camera.params[static_cast<std::size_t>(i)]) / s);
  }
  auto tangent = [&](const Eigen::Vector3d& e, const Eigen::Vector3d& t, int block) {
    Eigen::Index axis = 0;
    t.cwiseAbs().minCoeff(&axis);
    const Eigen::Vector3d a = Eigen::Vector3d::Unit(axis);
    const Eigen::Vector3d e1 = (a - a.dot(t) * t).normalized(), e2 = t.cross(e1);
    const Eigen::Matrix3d cov = est.covariance.block<3, 3>(block, block);
    for (const Eigen::Vector3d& b : {e1, e2})
      z->push_back(b.dot(e - t) / std::sqrt(b.dot(cov * b)));
  };
  const int plane = laser_plane_parameter_index(est.camera.model);
  tangent(est.laser_plane_in_cam.normal, truth.laser_plane_in_cam.normal, plane);
  const double sd = std::sqrt(est.covariance(plane + 3, plane + 3));
  if (sd > 0) z->push_back((est.laser_plane_in_cam.d - truth.laser_plane_in_cam.d) / sd);
  tangent(est.stage_direction_in_cam, truth.stage_direction_in_cam,
          stage_parameter_index(est.camera.model));

  // A quantity that needs the cross-covariances: the scan-frame point of the image-centre
  // pixel seen at stage reading kReadingMm, which depends on the camera, the plane and the
  // stage direction together. Its σ per axis from J·Σ·Jᵀ over all sensor parameters (central
  // differences of the triangulation; the normal's component along itself has no variance).
  // Central cameras only: a telecentric calibration fixes the depth origin by convention
  // (d = 0, calib/laser_plane.h), so its points differ from the simulator's by a constant.
  if (est.camera.is_telecentric()) return;
  constexpr double kReadingMm = 2.0;
  const Eigen::Vector2d pixel(0.5 * est.camera.width, 0.5 * est.camera.height);
  auto scan_point = [&](const SheetOfLightSensor& s) {
    const auto p = triangulate_pixel(s, pixel);
    if (!p) throw std::runtime_error("the centre pixel does not triangulate");
    return scan_from_cam_at(s, *p, kReadingMm);
  };
  const int n = static_cast<int>(est.covariance.rows());
  const int stage = stage_parameter_index(est.camera.model);
  auto parameter = [&](SheetOfLightSensor& s, int i) -> double& {
    if (i < plane) return s.camera.params[static_cast<std::size_t>(i)];
    if (i < plane + 3) return s.laser_plane_in_cam.normal[i - plane];
    if (i == plane + 3) return s.laser_plane_in_cam.d;
    return s.stage_direction_in_cam[i - stage];
  };
  Eigen::MatrixXd jac(3, n);
  for (int i = 0; i < n; ++i) {
    SheetOfLightSensor plus = est, minus = est;
    const double h = 1e-6 * std::max(1.0, std::abs(parameter(plus, i)));
    parameter(plus, i) += h;
    parameter(minus, i) -= h;
    jac.col(i) = (scan_point(plus) - scan_point(minus)) / (2 * h);
  }
  const Eigen::Matrix3d cov_point = jac * est.covariance * jac.transpose();
  const Eigen::Vector3d error = scan_point(est) - scan_point(truth);
  for (int k = 0; k < 3; ++k) z->push_back(error[k] / std::sqrt(cov_point(k, k)));
}

struct CoverageCase {
  const char* calib_preset;
  std::vector<int> camera_params;  // fx, fy, cx, cy (, tau_x, tau_y) / m, u0, v0
  std::vector<std::string> names;  // of camera_params, then the plane, d (central), the stage
  int depth_sign;                  // telecentric stage: the part moves away from the camera
  int views = kViews;              // target views (with their laser images) per set
};

class CalibrationCoverage : public ::testing::TestWithParam<CoverageCase> {};

TEST_P(CalibrationCoverage, NormalisedErrorsHaveUnitSpread) {
  const CoverageCase& c = GetParam();
  const CalibrationSetConfig preset = preset_calibration_set_config(c.calib_preset);
  const SimConfig sensor = preset_sim_config(preset.sensor_preset);
  const fs::path root = test::scratch_dir();
  const std::uint64_t base_seed = test::seed_from_test_name();

  std::vector<std::vector<double>> z(kSets);
  std::vector<std::string> failures;
  std::mutex mutex;
  std::atomic<int> next{0};
  auto worker = [&] {
    for (int k = next++; k < kSets; k = next++) {
      try {
        CalibrationSetConfig set = preset;
        set.view_count = c.views;
        set.motion_series = 1;
        Rng rng(base_seed + static_cast<std::uint64_t>(k));
        set.target.pitch_mm = preset.target.pitch_mm + preset.target.u_pitch_mm * rng.normal();
        const fs::path dir = root / ("set_" + std::to_string(k));
        (void)simulate_calibration_set(sensor, set, base_seed + 1000 + k, dir);
        SetCalibrationOptions options;
        options.stage.depth_sign = c.depth_sign;
        const SetSensorCalibration r =
            calibrate_sensor_from_set(read_calibration_set(dir.string()), preset.target, options);
        const SheetOfLightSensor truth = read_sensor_calibration((dir / "truth.json").string());
        std::vector<double> zk;
        normalised_errors(r.sensor, truth, c.camera_params, &zk);
        z[static_cast<std::size_t>(k)] = zk;
        fs::remove_all(dir);
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(mutex);
        failures.push_back("set " + std::to_string(k) + ": " + e.what());
      }
    }
  };
  std::thread a(worker), b(worker);
  a.join();
  b.join();
  for (const std::string& f : failures) ADD_FAILURE() << f;
  ASSERT_TRUE(failures.empty());

  const std::size_t n = z[0].size();
  ASSERT_EQ(n, c.names.size());
  for (std::size_t q = 0; q < n; ++q) {
    double sum = 0, sum2 = 0;
    for (const auto& zk : z) {
      sum += zk[q];
      sum2 += zk[q] * zk[q];
    }
    const double mean = sum / kSets;
    const double std = std::sqrt((sum2 - kSets * mean * mean) / (kSets - 1));
    std::printf("  %-16s mean %+.2f  std %.2f  (%d sets)\n", c.names[q].c_str(), mean, std, kSets);
    RecordProperty(c.names[q] + "_std", std::to_string(std));
    EXPECT_GE(std, kStdMin) << c.names[q];
    EXPECT_LE(std, kStdMax) << c.names[q];
    if (std < kStdMin || std > kStdMax) {  // the values, to tell outliers from a wrong σ
      std::printf("    per set:");
      for (const auto& zk : z) std::printf(" %+.2f", zk[q]);
      std::printf("\n");
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    Models, CalibrationCoverage,
    ::testing::Values(
        CoverageCase{"calib_pinhole",
                     {0, 1, 2, 3},
                     {"fx", "fy", "cx", "cy", "plane_e1", "plane_e2", "plane_d", "stage_e1",
                      "stage_e2", "point_x", "point_y", "point_z"},
                     0},
        // Default options: the tilt free, the tangential terms not estimated (intrinsics.h).
        CoverageCase{"calib_scheimpflug",
                     {0, 1, 2, 3, 9, 10},
                     {"fx", "fy", "cx", "cy", "tau_x", "tau_y", "plane_e1", "plane_e2", "plane_d",
                      "stage_e1", "stage_e2", "point_x", "point_y", "point_z"},
                     0},
        CoverageCase{"calib_telecentric",
                     {0, 1, 2},
                     {"m", "u0", "v0", "plane_e1", "plane_e2", "stage_e1", "stage_e2"},
                     1}),
    [](const auto& info) { return std::string(info.param.calib_preset).substr(6); });

}  // namespace
}  // namespace tracemet::sim
