// Per-point covariance throughput and Monte Carlo trials of the point model, on one core, against
// plain triangulation and plain reconstruction measured in the same process:
//   BM_PointRatios      per stripe point, interleaved: triangulate_pixel + mosaic (baseline),
//                       + the random covariance (what reconstruction stores by default),
//                       + the total covariance (J·V·Jᵀ over all sensor parameters);
//   BM_ReconstructRatio a simulated default step-master scan reconstructed (one thread) with
//                       point_covariance off and on, interleaved: the issue's "not slower than
//                       2x" is about this ratio;
//   BM_MonteCarlo       run_monte_carlo (fixed trials) of point_model for the seed 000 Table 1
//                       sensor: trials/s, and as a ratio to the triangulations/s above.
// Times are thread CPU seconds of the second of two back-to-back calls (bench_stripe.cpp).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <unistd.h>  // getpid

#include "acquire/sim/sim_config.h"
#include "acquire/sim/virtual_scanner.h"
#include "bench/bench_sensor.h"
#include "bench/bench_timing.h"
#include "core/random.h"
#include "io/scan_dir.h"
#include "triangulate/point_model.h"
#include "triangulate/point_uncertainty.h"
#include "triangulate/reconstruct.h"
#include "uncertainty/monte_carlo.h"

namespace {

using tracemet::bench::bench_sensor;
using tracemet::bench::pin_to_current_cpu;
using tracemet::bench::timed;

using namespace tracemet;

constexpr int kPoints = 20000;
constexpr int kScanFrames = 60;
constexpr long long kMcTrials = 200000;


struct StripeSample {
  Eigen::Vector2d uv;
  double d, sigma;
};

const std::vector<StripeSample>& samples() {
  static const std::vector<StripeSample> s = [] {
    std::vector<StripeSample> v;
    Rng rng(seed_from_name("bench_point_uncertainty.samples"));
    for (int i = 0; i < kPoints; ++i)
      v.push_back({{716 + 1023 * rng.uniform(), 949 + 160 * rng.uniform()},
                   2.5 * rng.uniform(), 0.02});
    return v;
  }();
  return s;
}

void BM_PointRatios(benchmark::State& state) {
  const SheetOfLightSensor sensor = bench_sensor("default_step_master");
  const TriangulationOptions options;
  const std::vector<StripeSample>& pts = samples();
  double t_plain = 0, t_random = 0, t_total = 0;
  for (auto _ : state) {
    t_plain += timed([&] {
      Eigen::Vector3d acc = Eigen::Vector3d::Zero();
      for (const auto& p : pts)
        if (const auto pc = triangulate_pixel(sensor, p.uv, options))
          acc += scan_from_cam_at(sensor, *pc, p.d);
      benchmark::DoNotOptimize(acc);
    });
    t_random += timed([&] {
      Eigen::Vector3d acc = Eigen::Vector3d::Zero();
      Eigen::Matrix3d c, cacc = Eigen::Matrix3d::Zero();
      for (const auto& p : pts)
        if (const auto pc = triangulate_pixel(sensor, p.uv, options)) {
          if (random_point_covariance_at(sensor, *pc, p.sigma, 1e-3, &c)) cacc += c;
          acc += scan_from_cam_at(sensor, *pc, p.d);
        }
      benchmark::DoNotOptimize(acc);
      benchmark::DoNotOptimize(cacc);
    });
    t_total += timed([&] {
      Eigen::Vector3d acc = Eigen::Vector3d::Zero();
      Eigen::Matrix3d c, cacc = Eigen::Matrix3d::Zero();
      for (const auto& p : pts)
        if (const auto pc = triangulate_pixel(sensor, p.uv, options)) {
          if (random_point_covariance_at(sensor, *pc, p.sigma, 1e-3, &c)) cacc += c;
          if (const auto j = point_jacobian_at(sensor, *pc, p.d, true))
            cacc += j->d_p_d_sensor * sensor.covariance * j->d_p_d_sensor.transpose();
          acc += scan_from_cam_at(sensor, *pc, p.d);
        }
      benchmark::DoNotOptimize(acc);
      benchmark::DoNotOptimize(cacc);
    });
  }
  const double n = static_cast<double>(state.iterations()) * kPoints;
  state.counters["triangulate_Mpt/s"] = n / t_plain / 1e6;
  state.counters["random_cov_Mpt/s"] = n / t_random / 1e6;
  state.counters["total_cov_Mpt/s"] = n / t_total / 1e6;
  state.counters["x_random"] = t_random / t_plain;
  state.counters["x_total"] = t_total / t_plain;
}

const std::filesystem::path& bench_scan() {
  static const std::filesystem::path dir = [] {
    const auto d = std::filesystem::temp_directory_path() /
                   ("tracemet_bench_point_" + std::to_string(getpid()));
    std::filesystem::create_directories(d);
    sim::SimConfig config = sim::default_sim_config();
    config.stage.frames = kScanFrames;
    sim::SimulateOptions options;
    options.threads = 1;
    (void)sim::simulate_scan(config, 1, d / "scan", options);
    return d;
  }();
  return dir;
}

void BM_ReconstructRatio(benchmark::State& state) {
  const ScanDirectory scan(bench_scan() / "scan");
  const SheetOfLightSensor sensor = bench_sensor("default_step_master");
  ReconstructOptions off, on, total;
  off.max_threads = on.max_threads = total.max_threads = 1;
  off.point_covariance = false;
  on.stage_position_u_mm = total.stage_position_u_mm = 1e-3;
  total.total_covariance = true;
  double t_off = 0, t_on = 0, t_total = 0;
  std::size_t points = 0;
  for (auto _ : state) {
    t_off += timed([&] { points = reconstruct_scan(scan, sensor, off).size(); });
    t_on += timed([&] { benchmark::DoNotOptimize(reconstruct_scan(scan, sensor, on).size()); });
    t_total += timed([&] { benchmark::DoNotOptimize(reconstruct_scan(scan, sensor, total).size()); });
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["points"] = static_cast<double>(points);
  state.counters["plain_ms"] = 1e3 * t_off / n;
  state.counters["x_random"] = t_on / t_off;
  state.counters["x_total"] = t_total / t_off;
}

void BM_MonteCarlo(benchmark::State& state) {
  const std::string preset = state.range(0) == 0 ? "default_step_master" : "pinhole_step_master";
  const SheetOfLightSensor sensor = bench_sensor(preset);
  const uncertainty::Model model = point_model(sensor.camera.model);
  PointUncertaintyOptions opt;
  opt.stage_position_u_mm = 1e-3;
  const PointObservation o = PointObservation::from_stripe({1227.5 + 300, 1030}, 1.0, 0.02);
  const uncertainty::InputSet inputs = point_inputs(sensor, o, opt);
  uncertainty::MonteCarloOptions mc;
  mc.adaptive = false;
  mc.trials = kMcTrials;
  mc.shortest_interval = false;
  double t_mc = 0, t_tri = 0;
  const std::vector<StripeSample>& pts = samples();
  for (auto _ : state) {
    t_mc += timed([&] { benchmark::DoNotOptimize(uncertainty::run_monte_carlo(model, inputs, mc)); });
    t_tri += timed([&] {
      Eigen::Vector3d acc = Eigen::Vector3d::Zero();
      for (const auto& p : pts)
        if (const auto pc = triangulate_pixel(sensor, p.uv)) acc += *pc;
      benchmark::DoNotOptimize(acc);
    });
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["trials/s"] = n * kMcTrials / t_mc;
  state.counters["triangulations/s"] = n * kPoints / t_tri;
  state.counters["x_triangulation"] = (n * kMcTrials / t_mc) / (n * kPoints / t_tri);
  state.SetLabel(preset);
}

BENCHMARK(BM_PointRatios)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReconstructRatio)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MonteCarlo)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  pin_to_current_cpu();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  samples();
  benchmark::RunSpecifiedBenchmarks();
  std::error_code ec;
  std::filesystem::remove_all(std::filesystem::temp_directory_path() /
                                  ("tracemet_bench_point_" + std::to_string(getpid())),
                              ec);
  benchmark::Shutdown();
  return 0;
}
