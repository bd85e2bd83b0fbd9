// Uncertainty honesty of the step evaluation (issue 5 acceptance, ctest label "slow", ~20 min on
// two cores): over kScans simulated scans of the default step master, each with its own noise
// AND its own calibration error, the fraction of step heights whose error against the truth is
// within U (k = 2) must be the coverage probability, 0.93 .. 0.98.
//
// Where the calibration error comes from: the default sensor's simulated calibration set
// (preset calib_telecentric) is calibrated once, which gives a realistic joint covariance Σ of
// all sensor parameters (calib/calibrate_set.h). Each scan is then reconstructed and evaluated
// with the simulator's true sensor moved by its own draw δ ~ N(0, Σ), and that sensor carries Σ
// as its covariance: exactly what a lab gets from a calibration whose covariance is honest, a
// different calibration error in every repeat. (Calibrating 200 sets instead would take ~10x
// longer; the calibration covariance itself is checked by tests/sim/calibration_coverage_test.)
// Golden values: the certificate artefacts/certificates/sim_step_master_20_50_100_300um.json
// holds the simulator's exact step heights, so its calibrated heights are the truth.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "acquire/sim/calibration_views.h"
#include "acquire/sim/sim_config.h"
#include "acquire/sim/virtual_scanner.h"
#include "calib/calibrate_set.h"
#include "core/random.h"
#include "evaluate/artefact_certificate.h"
#include "evaluate/step_evaluation.h"
#include "io/scan_dir.h"
#include "test_util.h"
#include "triangulate/reconstruct.h"
#include "triangulate/sensor.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;

// Issue 5: >= 200 scans; the fraction of |error| <= U (k = 2) in [0.93, 0.98].
constexpr int kScans = 200;
constexpr double kCoverageMin = 0.93;
constexpr double kCoverageMax = 0.98;

// TRACEMET_STEP_COVERAGE_SCANS overrides kScans for a quick look while developing (the
// acceptance bounds are only asserted at kScans or more).
int scan_count() {
  const char* env = std::getenv("TRACEMET_STEP_COVERAGE_SCANS");
  return env ? std::max(1, std::atoi(env)) : kScans;
}

// A draw δ ~ N(0, Σ) for a positive semi-definite Σ (the unit-vector blocks are rank 2).
Eigen::VectorXd draw(const Eigen::MatrixXd& cov, Rng& rng) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
  Eigen::VectorXd z(cov.rows());
  for (Eigen::Index i = 0; i < z.size(); ++i)
    z[i] = std::sqrt(std::max(eig.eigenvalues()[i], 0.0)) * rng.normal();
  return eig.eigenvectors() * z;
}

// The sensor with its parameters (sensor_parameter_names order) moved by δ; the unit vectors
// are re-normalised (δ is tangent to first order).
SheetOfLightSensor moved(SheetOfLightSensor s, const Eigen::VectorXd& delta) {
  const int plane = laser_plane_parameter_index(s.camera.model);
  const int stage = stage_parameter_index(s.camera.model);
  for (int i = 0; i < plane; ++i) s.camera.params[i] += delta[i];
  s.laser_plane_in_cam.normal = (s.laser_plane_in_cam.normal + delta.segment<3>(plane)).normalized();
  s.laser_plane_in_cam.d += delta[plane + 3];
  s.stage_direction_in_cam = (s.stage_direction_in_cam + delta.segment<3>(stage)).normalized();
  return s;
}

TEST(StepEvaluationCoverage, StepHeightsWithinUAtTheCoverageProbability) {
  const fs::path root = test::scratch_dir();
  const std::uint64_t base_seed = test::seed_from_test_name();
  const int scans = scan_count();

  // The calibration covariance Σ of the default sensor, from one simulated calibration set.
  const sim::CalibrationSetConfig preset = sim::preset_calibration_set_config("calib_telecentric");
  const sim::SimConfig sensor_config = sim::preset_sim_config(preset.sensor_preset);
  const fs::path set_dir = root / "calibration_set";
  (void)sim::simulate_calibration_set(sensor_config, preset, base_seed, set_dir);
  SetCalibrationOptions calib_options;
  calib_options.stage.depth_sign = 1;  // telecentric stage: the part moves away from the camera
  const SetSensorCalibration calibration = calibrate_sensor_from_set(
      read_calibration_set(set_dir.string()), preset.target, calib_options);
  const Eigen::MatrixXd sigma = calibration.sensor.covariance;
  ASSERT_GT(sigma.rows(), 0);
  fs::remove_all(set_dir);

  const fs::path cert_path = fs::path(TRACEMET_SOURCE_DIR) / "artefacts" / "certificates" /
                             "sim_step_master_20_50_100_300um.json";
  const ArtefactCertificate cert = read_artefact_certificate(cert_path.string());
  StepEvaluationOptions options;
  options.temperature_c = 20.0;  // the simulator's environment, known to ±0.1 K
  options.u_temperature_k = 0.1;

  struct StepSample {
    double error_mm = 0.0, u_mm = 0.0, U_mm = 0.0, en = 0.0;
  };
  std::vector<std::vector<StepSample>> samples(static_cast<std::size_t>(scans));
  std::vector<std::string> failures;
  std::mutex mutex;
  std::atomic<int> next{0};
  auto worker = [&] {
    for (int k = next++; k < scans; k = next++) {
      try {
        const fs::path dir = root / ("scan_" + std::to_string(k));
        (void)sim::simulate_scan(sim::default_sim_config(), base_seed + 1 + k, dir);
        Rng rng(base_seed + 100000 + static_cast<std::uint64_t>(k));
        SheetOfLightSensor sensor =
            moved(read_sensor_calibration((dir / "truth.json").string()), draw(sigma, rng));
        sensor.covariance = sigma;
        sensor.id = "coverage-draw-" + std::to_string(k);
        const PointCloud cloud = reconstruct_scan(ScanDirectory(dir), sensor, ReconstructOptions{});
        const StepEvaluation ev = evaluate_steps(cloud, cert, &sensor, options);
        if (!ev.summary.valid) throw std::runtime_error("evaluation not valid");
        std::vector<StepSample> s;
        for (const EvaluatedStep& step : ev.steps)
          s.push_back({step.height_mm - step.certified_mm, step.u_height_mm, step.U_height_mm,
                       step.en});
        samples[static_cast<std::size_t>(k)] = s;
        fs::remove_all(dir);
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(mutex);
        failures.push_back("scan " + std::to_string(k) + ": " + e.what());
      }
    }
  };
  std::thread a(worker), b(worker);
  a.join();
  b.join();
  for (const std::string& f : failures) ADD_FAILURE() << f;
  ASSERT_TRUE(failures.empty());

  const std::size_t steps = samples[0].size();
  int within_k2 = 0, within_U = 0, en_le_1 = 0, total = 0;
  for (std::size_t j = 0; j < steps; ++j) {
    double sum_z = 0, sum_z2 = 0;
    int in = 0;
    for (const auto& s : samples) {
      const StepSample& x = s[j];
      const double z = x.error_mm / x.u_mm;
      sum_z += z;
      sum_z2 += z * z;
      in += std::abs(x.error_mm) <= 2.0 * x.u_mm;
      within_U += std::abs(x.error_mm) <= x.U_mm;
      en_le_1 += x.en <= 1.0;
      ++total;
    }
    within_k2 += in;
    const double mean = sum_z / scans;
    std::printf("step %s: error/u mean %+.3f std %.3f, |error| <= 2u in %.3f of %d scans\n",
                cert.steps.size() > j ? cert.steps[j].name.c_str() : "?", mean,
                std::sqrt(std::max(sum_z2 / scans - mean * mean, 0.0)),
                static_cast<double>(in) / scans, scans);
  }
  const double coverage = static_cast<double>(within_k2) / total;
  std::printf("all %d step heights: |error| <= U(k=2) %.3f, <= U(k from nu_eff) %.3f, "
              "E_n <= 1 %.3f\n",
              total, coverage, static_cast<double>(within_U) / total,
              static_cast<double>(en_le_1) / total);
  if (scans < kScans) GTEST_SKIP() << "only " << scans << " scans: bounds not asserted";
  EXPECT_GE(coverage, kCoverageMin);
  EXPECT_LE(coverage, kCoverageMax);
}

}  // namespace
}  // namespace tracemet
