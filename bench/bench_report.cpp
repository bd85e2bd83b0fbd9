// Report generation for a ~10⁶-point scan (issue 7: "takes well under the reconstruction
// time"), against the reconstruction of the same scan run in the same iteration.
//   BM_ReportRatio  per iteration: reconstruct_scan of the scan directory on one thread (the
//                   baseline: stripe extraction, triangulation, mosaic, per-point covariance);
//                   the report of its step evaluation (build_report: reading the results, the
//                   cloud summary, the scan manifest with every frame's hash check, the
//                   calibration and the certificate; make_figures: reading the 10⁶-point PLY,
//                   step profile, depth map; render_html; the JSON text), no PDF. Thread CPU
//                   time of one call each.
// The scan: the default simulated step master with a 2 µm stage pitch (1155 frames), simulated
// and run through `tracemet scan` once before the timed loop (the program of this build tree),
// in a scratch directory that is removed afterwards.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "bench/bench_timing.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "io/scan_dir.h"
#include "reports/figures.h"
#include "reports/html_report.h"
#include "reports/report_model.h"
#include "triangulate/reconstruct.h"
#include "triangulate/sensor.h"

namespace {

namespace fs = std::filesystem;
using namespace tracemet;
using tracemet::bench::pin_to_current_cpu;
using tracemet::bench::thread_seconds;

constexpr double kStagePitchMm = 0.002;  // default 0.01: 5x the frames, ~10⁶ points

struct Fixture {
  fs::path dir;
  SheetOfLightSensor sensor;
  std::size_t points = 0;
};

void run(const std::string& cmd) {
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "bench_report: failed: %s\n", cmd.c_str());
    std::exit(1);
  }
}

const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture x;
    x.dir = fs::temp_directory_path() / ("tracemet_bench_report_" + std::to_string(getpid()));
    fs::remove_all(x.dir);
    fs::create_directories(x.dir);
    const std::string tm = std::string(TRACEMET_BINARY_DIR) + "/tools/tracemet";
    const fs::path config = x.dir / "config.json";
    run(tm + " simulate --print-config > " + config.string());
    Json c = read_json_file(config.string());
    const double pitch = c["stage"]["pitch_mm"].get<double>();
    c["stage"]["frames"] = static_cast<int>(std::lround(c["stage"]["frames"].get<int>() * pitch /
                                                        kStagePitchMm));
    c["stage"]["pitch_mm"] = kStagePitchMm;
    write_file_atomic(config.string(), dump_json(c));
    run(tm + " simulate --config " + config.string() + " --out " + (x.dir / "scan").string() +
        " --seed 5 > /dev/null");
    run(tm + " scan " + (x.dir / "scan").string() + " --calib " +
        (x.dir / "scan/truth.json").string() + " --artefact " + TRACEMET_SOURCE_DIR +
        "/artefacts/certificates/sim_step_master_20_50_100_300um.json --mpe-um 1 --pdf off --out " +
        (x.dir / "out").string() + " > /dev/null");
    x.sensor = read_sensor_calibration((x.dir / "scan/truth.json").string());
    x.points = static_cast<std::size_t>(
        read_json_file((x.dir / "out/cloud.json").string())["points"].get<double>());
    std::printf("scan: %d frames, %zu points\n", c["stage"]["frames"].get<int>(), x.points);
    return x;
  }();
  return f;
}

void BM_ReportRatio(benchmark::State& state) {
  const Fixture& f = fixture();
  ReconstructOptions options;
  options.max_threads = 1;
  reports::ReportContext context;
  context.command_line = {"tracemet", "report"};
  context.report_time_utc = "2026-01-01T00:00:00Z";
  const std::string steps = (f.dir / "out/steps.json").string();
  const fs::path previous = fs::current_path();
  fs::current_path(f.dir / "out");  // the results name their files relative to it
  double t_rec = 0.0, t_model = 0.0, t_figures = 0.0, t_html = 0.0;
  std::size_t html_bytes = 0;
  for (auto _ : state) {
    double t0 = thread_seconds();
    const PointCloud cloud = reconstruct_scan(ScanDirectory(f.dir / "scan"), f.sensor, options);
    t_rec += thread_seconds() - t0;
    benchmark::DoNotOptimize(cloud.xyz.data());
    t0 = thread_seconds();
    const Json report = reports::build_report({"steps.json"}, context);
    const std::string json = dump_json(report);
    t_model += thread_seconds() - t0;
    t0 = thread_seconds();
    const reports::ReportFigures figures = reports::make_figures(report);
    t_figures += thread_seconds() - t0;
    t0 = thread_seconds();
    const std::string html = reports::render_html(report, figures);
    t_html += thread_seconds() - t0;
    html_bytes = html.size() + json.size();
  }
  fs::current_path(previous);
  const double n = static_cast<double>(state.iterations());
  const double t_report = t_model + t_figures + t_html;
  state.counters["points"] = static_cast<double>(f.points);
  state.counters["reconstruct_s"] = t_rec / n;
  state.counters["report_s"] = t_report / n;
  state.counters["model_s"] = t_model / n;
  state.counters["figures_s"] = t_figures / n;
  state.counters["html_s"] = t_html / n;
  state.counters["report_over_reconstruct"] = t_report / t_rec;
  state.counters["output_MB"] = static_cast<double>(html_bytes) / 1e6;
}

BENCHMARK(BM_ReportRatio)->Unit(benchmark::kSecond)->Iterations(3);

}  // namespace

int main(int argc, char** argv) {
  pin_to_current_cpu();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  (void)fixture();  // simulate, scan and evaluate before any timing
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  std::error_code ec;
  fs::remove_all(fixture().dir, ec);
  return 0;
}
