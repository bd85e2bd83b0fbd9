// Step evaluation of a ~10⁶-point step-master cloud on one core (issue 5 benchmark), against a
// baseline run in the same iteration: the least-squares plane of all points (mean and 3 x 3
// scatter in one pass, then its eigenvectors), the least any evaluation that reads every point
// once must do.
//   BM_StepEvaluationRatios  per iteration: the baseline; evaluate_steps without a calibration
//                            (random term from the PLY covariances); evaluate_steps with the
//                            calibration (its covariance propagated through every fitted point,
//                            and the stripe-position consistency check). Thread CPU time of one
//                            call each (the evaluation is single-threaded).
// The cloud: the default simulated step master with a 2 µm stage pitch instead of 10 µm (5x the
// frames of the default scan), reconstructed with bench_sensor() (covariance per point on),
// simulated once before the timed loop in a scratch directory that is removed afterwards.
#include <benchmark/benchmark.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include <unistd.h>  // getpid

#include "acquire/sim/sim_config.h"
#include "acquire/sim/virtual_scanner.h"
#include "bench/bench_sensor.h"
#include "bench/bench_timing.h"
#include "core/random.h"
#include "evaluate/artefact_certificate.h"
#include "evaluate/step_evaluation.h"
#include "io/scan_dir.h"
#include "triangulate/reconstruct.h"

namespace {

using namespace tracemet;
using tracemet::bench::bench_sensor;
using tracemet::bench::pin_to_current_cpu;
using tracemet::bench::thread_seconds;

constexpr double kStagePitchMm = 0.002;  // default 0.01: 5x the points

struct Fixture {
  SheetOfLightSensor sensor;
  PointCloud cloud;
  ArtefactCertificate certificate;
};

const Fixture& fixture() {
  static const Fixture f = [] {
    namespace fs = std::filesystem;
    Fixture x;
    x.sensor = bench_sensor("default_step_master");
    sim::SimConfig config = sim::default_sim_config();
    // The same scan extent in 5x the frames.
    config.stage.frames = static_cast<int>(
        std::lround(config.stage.frames * config.stage.pitch_mm / kStagePitchMm));
    config.stage.pitch_mm = kStagePitchMm;
    const fs::path dir =
        fs::temp_directory_path() / ("tracemet_bench_step_" + std::to_string(getpid()));
    fs::remove_all(dir);
    (void)sim::simulate_scan(config, seed_from_name("bench_step_evaluation.scan"), dir);
    ReconstructOptions options;
    options.max_threads = 1;
    x.cloud = reconstruct_scan(ScanDirectory(dir), x.sensor, options);
    fs::remove_all(dir);
    x.certificate = read_artefact_certificate(
        std::string(TRACEMET_SOURCE_DIR) +
        "/artefacts/certificates/sim_step_master_20_50_100_300um.json");
    std::printf("cloud: %zu points\n", x.cloud.size());
    return x;
  }();
  return f;
}

// The baseline: least-squares plane of all points (normal = smallest scatter eigenvector).
Eigen::Vector3d ls_plane_normal(const PointCloud& cloud) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : cloud.xyz) mean += p;
  mean /= static_cast<double>(cloud.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : cloud.xyz) {
    const Eigen::Vector3d d = p - mean;
    scatter.noalias() += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  return eig.eigenvectors().col(0);
}

void BM_StepEvaluationRatios(benchmark::State& state) {
  const Fixture& f = fixture();
  StepEvaluationOptions options;
  options.temperature_c = 20.0;
  options.u_temperature_k = 0.1;
  double t_base = 0.0, t_plain = 0.0, t_calib = 0.0;
  for (auto _ : state) {
    double t0 = thread_seconds();
    benchmark::DoNotOptimize(ls_plane_normal(f.cloud));
    t_base += thread_seconds() - t0;
    t0 = thread_seconds();
    const StepEvaluation plain = evaluate_steps(f.cloud, f.certificate, nullptr, options);
    t_plain += thread_seconds() - t0;
    benchmark::DoNotOptimize(plain.steps.data());
    t0 = thread_seconds();
    const StepEvaluation calib = evaluate_steps(f.cloud, f.certificate, &f.sensor, options);
    t_calib += thread_seconds() - t0;
    benchmark::DoNotOptimize(calib.steps.data());
    if (!plain.summary.valid || !calib.summary.valid) state.SkipWithError("evaluation not valid");
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["points"] = static_cast<double>(f.cloud.size());
  state.counters["baseline_ms"] = 1e3 * t_base / n;
  state.counters["plain_s"] = t_plain / n;
  state.counters["calib_s"] = t_calib / n;
  state.counters["x_plain"] = t_plain / t_base;
  state.counters["x_calib"] = t_calib / t_base;
}

BENCHMARK(BM_StepEvaluationRatios)->Unit(benchmark::kSecond)->Iterations(3);

}  // namespace

int main(int argc, char** argv) {
  pin_to_current_cpu();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  (void)fixture();  // simulate and reconstruct before any timing
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
