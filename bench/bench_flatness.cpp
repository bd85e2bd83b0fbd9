// Minimum-zone flatness (evaluate/flatness.h) on 1e5 and 1e6 points against CGAL::Width_3 on
// all of the same points, in the same process.
//
// Cloud: a sheet-of-light scan of a gently bowed plane, 100 x 100 mm, sqrt(N) profiles of
// sqrt(N) points (jittered), bow 20 µm (paraboloid), normal noise σ = 1 µm, rotated randomly
// and offset by ~1e3 mm (seeded: every run sees the same points).
//
//   BM_Ratio        per iteration: minimum_zone() (hull vertices + CGAL::Width_3 on them,
//                   what evaluate_flatness runs once per result and per trial), then its two
//                   steps alone (convex_hull_vertices; Width_3 on the hull vertices), then
//                   CGAL::Width_3 (Homogeneous<Exact_integer>) on all N points, the baseline.
//                   The baseline runs in a forked child with a wall-clock limit
//                   (TRACEMET_WIDTH3_LIMIT_S, default 900 s); past it the child is killed and
//                   the limit is reported as a lower bound (counter timed_out = 1); a child
//                   that crashes or throws is reported as such (baseline_failed = 1, the
//                   benchmark marked as an error), not as a timeout.
//   BM_McTrial      evaluate_flatness with 20 Monte Carlo trials on one thread, per trial
// Times are thread CPU seconds (bench/bench_timing.h; ours on the warm second of two calls, the
// child's own CPU time for the baseline), so load from other processes does not count; the
// ratios come from the same iteration. Widths are compared with the baseline's.
#include <benchmark/benchmark.h>
#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include "bench/bench_timing.h"
#include "core/random.h"
#include "evaluate/flatness.h"

namespace {

using Points = std::vector<Eigen::Vector3d>;
using tracemet::bench::thread_seconds;
using tracemet::bench::timed;

const Points& cloud(int n) {
  static std::map<int, Points> cache;
  auto it = cache.find(n);
  if (it != cache.end()) return it->second;
  tracemet::Rng rng(tracemet::seed_from_name("bench_flatness.cloud." + std::to_string(n)));
  const int lines = static_cast<int>(std::lround(std::sqrt(static_cast<double>(n))));
  const int per_line = (n + lines - 1) / lines;
  Eigen::Quaterniond q(rng.normal(), rng.normal(), rng.normal(), rng.normal());
  q.normalize();
  const Eigen::Matrix3d r = q.toRotationMatrix();
  const Eigen::Vector3d offset(1000.0, -800.0, 950.0);
  constexpr double kSize = 100.0, kBow = 0.020, kSigma = 0.001;
  Points p;
  p.reserve(n);
  for (int l = 0; l < lines && static_cast<int>(p.size()) < n; ++l) {
    for (int k = 0; k < per_line && static_cast<int>(p.size()) < n; ++k) {
      const double x = kSize * ((k + 0.5 * rng.uniform()) / per_line - 0.5);
      const double y = kSize * ((l + 0.1 * rng.uniform()) / lines - 0.5);
      const double z = kBow * (x * x + y * y) / (0.5 * kSize * kSize) + kSigma * rng.normal();
      p.push_back(r * Eigen::Vector3d(x, y, z) + offset);
    }
  }
  return cache.emplace(n, std::move(p)).first->second;
}

struct Width3Run {
  double cpu_s = NAN, width_mm = NAN;
  bool timed_out = false;
  // The child died (signal, e.g. out of memory) or cgal_width_3 threw (width NaN): `failure`
  // says how; cpu_s is then not a time of Width_3.
  bool failed = false;
  std::string failure;
};

// cgal_width_3(points) in a child process: its thread CPU time and width, the wall-clock limit
// (timed_out) if it takes longer, or how it failed (a crash is reported as a crash).
Width3Run width3_in_child(const Points& points, double limit_s) {
  int fd[2];
  if (pipe(fd) != 0) return {};
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = fork();
  if (pid == 0) {
    close(fd[0]);
    double out[2] = {NAN, NAN};
    const double c0 = thread_seconds();
    try {
      out[1] = tracemet::cgal_width_3(points).width_mm;
    } catch (...) {
    }
    out[0] = thread_seconds() - c0;
    (void)!write(fd[1], out, sizeof out);
    _exit(0);
  }
  close(fd[1]);
  pollfd pfd{fd[0], POLLIN, 0};
  const int ready = poll(&pfd, 1, static_cast<int>(limit_s * 1000));
  double in[2] = {NAN, NAN};
  Width3Run run;
  if (ready > 0 && read(fd[0], in, sizeof in) == static_cast<ssize_t>(sizeof in)) {
    run.cpu_s = in[0];
    run.width_mm = in[1];
    if (std::isnan(run.width_mm)) {
      run.failed = true;
      run.failure = "cgal_width_3 threw";
    }
  } else if (ready == 0) {  // nothing within the limit: still running
    kill(pid, SIGKILL);
    run.cpu_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    run.timed_out = true;
  } else {  // the pipe closed without a result: the child died
    run.failed = true;
  }
  int status = 0;
  waitpid(pid, &status, 0);
  if (run.failed && run.failure.empty())
    run.failure = WIFSIGNALED(status) ? "crashed (signal " + std::to_string(WTERMSIG(status)) + ")"
                  : WIFEXITED(status) ? "exited " + std::to_string(WEXITSTATUS(status)) +
                                            " without a result"
                                      : "ended without a result";
  close(fd[0]);
  return run;
}

double width3_limit_s() {
  const char* env = std::getenv("TRACEMET_WIDTH3_LIMIT_S");
  return env ? std::atof(env) : 900.0;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

struct Row {
  double ours = NAN, hull = NAN, width3_hull = NAN, width3_all = NAN, ratio = NAN, width = NAN;
  std::size_t hull_vertices = 0;
  bool timed_out = false;
  std::string failure;  // of the baseline, when it failed in any iteration
};
std::map<int, Row> g_rows;

void BM_Ratio(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const Points& p = cloud(n);
  std::vector<double> ours, hull, w3_hull, w3_all, ratio;
  tracemet::MinimumZone z;
  Width3Run base;
  std::string failure;
  for (auto _ : state) {
    ours.push_back(timed([&] { z = tracemet::minimum_zone(p); }));
    std::vector<std::size_t> h;
    hull.push_back(timed([&] { h = tracemet::convex_hull_vertices(p); }));
    Points hv;
    for (std::size_t i : h) hv.push_back(p[i]);
    w3_hull.push_back(timed([&] { benchmark::DoNotOptimize(tracemet::cgal_width_3(hv)); }));
    base = width3_in_child(p, width3_limit_s());
    if (base.failed) {
      failure = base.failure;  // no time of Width_3: not in the medians
    } else {
      w3_all.push_back(base.cpu_s);
      ratio.push_back(base.cpu_s / ours.back());
    }
    state.SetIterationTime(ours.back());
  }
  Row& row = g_rows[n];
  row.ours = median(ours);
  row.hull = median(hull);
  row.width3_hull = median(w3_hull);
  row.width3_all = w3_all.empty() ? NAN : median(w3_all);
  row.ratio = w3_all.empty() ? NAN : median(ratio);
  row.width = z.width_mm;
  row.hull_vertices = z.hull_vertices;
  row.timed_out = base.timed_out;
  row.failure = failure;
  if (!failure.empty()) state.SkipWithError(("CGAL::Width_3 baseline " + failure).c_str());
  state.counters["ours_s"] = row.ours;
  state.counters["width3_all_s"] = row.width3_all;
  state.counters["x_width3_all"] = row.ratio;
  state.counters["hull_vertices"] = static_cast<double>(z.hull_vertices);
  state.counters["width_um"] = z.width_mm * 1e3;
  state.counters["timed_out"] = base.timed_out ? 1 : 0;
  state.counters["baseline_failed"] = failure.empty() ? 0 : 1;
  if (!base.timed_out && !base.failed)
    state.counters["rel_diff_vs_width3"] = std::abs(z.width_mm - base.width_mm) / base.width_mm;
}

void BM_McTrial(benchmark::State& state) {
  const Points& p = cloud(static_cast<int>(state.range(0)));
  const std::vector<Eigen::Matrix3d> cov(p.size(), 1e-6 * Eigen::Matrix3d::Identity());
  tracemet::FlatnessOptions o;
  o.monte_carlo_trials = 20;  // the smallest allowed at p = 0.95
  o.threads = 1;
  double per_trial = INFINITY;
  for (auto _ : state) {
    const double s = timed([&] {
      benchmark::DoNotOptimize(
          tracemet::evaluate_flatness(p, cov, o).uncertainty.minimum_zone.u_mm);
    });
    state.SetIterationTime(s);
    per_trial = std::min(per_trial, s / (o.monte_carlo_trials + 1));
  }
  state.counters["s_per_trial"] = per_trial;
}

BENCHMARK(BM_Ratio)->Arg(100000)->Iterations(3)->UseManualTime()->Unit(benchmark::kSecond);
BENCHMARK(BM_Ratio)->Arg(1000000)->Iterations(2)->UseManualTime()->Unit(benchmark::kSecond);
BENCHMARK(BM_McTrial)->Arg(100000)->Iterations(1)->UseManualTime()->Unit(benchmark::kSecond);

}  // namespace

int main(int argc, char** argv) {
  tracemet::bench::pin_to_current_cpu();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  std::printf("\nminimum zone, medians of thread CPU seconds (limit for CGAL::Width_3: %.0f s)\n",
              width3_limit_s());
  std::printf("%10s %10s %10s %14s %10s %14s %14s %12s\n", "points", "ours", "hull", "Width_3 hull",
              "vertices", "Width_3 all", "Width_3/ours", "width_um");
  for (const auto& [n, r] : g_rows) {
    std::printf("%10d %10.3f %10.3f %14.3f %10zu %13.2f%s %13.1f%s %12.4f\n", n, r.ours, r.hull,
                r.width3_hull, r.hull_vertices, r.width3_all, r.timed_out ? "+" : " ", r.ratio,
                r.timed_out ? "+" : " ", r.width * 1e3);
    if (!r.failure.empty())
      std::printf("%10s CGAL::Width_3 on all points %s (its times exclude those runs)\n", "",
                  r.failure.c_str());
  }
  return 0;
}
