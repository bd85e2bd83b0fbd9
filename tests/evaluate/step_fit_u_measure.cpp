// Measurement program (not a ctest entry) for the step evaluation's random-term uncertainty
// u_fit: is std((E − δ)/u_fit) 1 over many simulated scans of the default step master?
//
//   step_fit_u_measure sim  <cache_dir> <first_seed> <last_seed>
//       simulate (preset default_step_master) + reconstruct with truth.json, one seed at a
//       time on one thread, cache the cloud as <cache_dir>/seed_<n>.ply (the scan is deleted).
//   step_fit_u_measure eval <cache_dir> <first_seed> <last_seed>
//       every cached cloud evaluated (evaluate_steps, no temperature, the true sensor) with the
//       losses none, huber and tukey: per step mean and std of E/u over the seeds (E = measured
//       − certified: the certificate holds the simulator's exact heights, so δ = 0), u the
//       propagated and the Type A random term. Then, per point keyed by (frame, column), the
//       scatter of n·p ACROSS seeds (the geometry is the same in every seed, so this is the
//       random part only) against the mean propagated σ² along n, and the correlation of those
//       deviations between neighbouring columns and neighbouring frames.
#include <Eigen/Core>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "acquire/sim/sim_config.h"
#include "acquire/sim/virtual_scanner.h"
#include "evaluate/artefact_certificate.h"
#include "evaluate/step_evaluation.h"
#include "io/ply.h"
#include "io/scan_dir.h"
#include "triangulate/reconstruct.h"
#include "triangulate/sensor.h"

using namespace tracemet;
namespace fs = std::filesystem;

namespace {

fs::path cert_path() {
  return fs::path(TRACEMET_SOURCE_DIR) / "artefacts" / "certificates" /
         "sim_step_master_20_50_100_300um.json";
}

int run_sim(const fs::path& cache, int first, int last) {
  fs::create_directories(cache);
  const sim::SimConfig config = sim::preset_sim_config("default_step_master");
  for (int seed = first; seed <= last; ++seed) {
    const fs::path ply = cache / ("seed_" + std::to_string(seed) + ".ply");
    if (fs::exists(ply)) continue;
    const fs::path dir = cache / ("scan_" + std::to_string(seed));
    fs::remove_all(dir);
    sim::SimulateOptions so;
    so.threads = 1;
    (void)sim::simulate_scan(config, static_cast<std::uint64_t>(seed), dir, so);
    const SheetOfLightSensor sensor = read_sensor_calibration((dir / "truth.json").string());
    ReconstructOptions ro;
    ro.max_threads = 1;
    const PointCloud cloud = reconstruct_scan(ScanDirectory(dir), sensor, ro);
    write_ply(ply.string(), cloud);
    if (first == seed) fs::copy_file(dir / "truth.json", cache / "truth.json",
                                     fs::copy_options::overwrite_existing);
    fs::remove_all(dir);
    std::printf("seed %d: %zu points\n", seed, cloud.size());
    std::fflush(stdout);
  }
  return 0;
}

struct Stat {
  double n = 0, s = 0, s2 = 0;
  void add(double x) { n += 1, s += x, s2 += x * x; }
  double mean() const { return s / n; }
  double sd() const { return std::sqrt(std::max(0.0, (s2 - s * s / n) / (n - 1))); }
};

int run_eval(const fs::path& cache, int first, int last) {
  const ArtefactCertificate cert = read_artefact_certificate(cert_path().string());
  const fs::path truth = cache / "truth.json";
  const SheetOfLightSensor sensor = read_sensor_calibration(truth.string());
  const std::vector<std::pair<std::string, RobustLoss>> losses = {
      {"none", RobustLoss::kNone}, {"huber", RobustLoss::kHuber}, {"tukey", RobustLoss::kTukey}};
  const std::size_t K = cert.steps.size();
  // [loss][step]
  std::vector<std::vector<Stat>> z_prop(losses.size(), std::vector<Stat>(K)),
      z_a(losses.size(), std::vector<Stat>(K)), err(losses.size(), std::vector<Stat>(K)),
      u_prop(losses.size(), std::vector<Stat>(K)), u_a(losses.size(), std::vector<Stat>(K));
  // Per-point keys.
  const char* cols_env = std::getenv("MEASURE_COLUMNS");
  const int columns = cols_env ? std::atoi(cols_env) : 2456;
  const int frames = 231;
  std::vector<std::vector<float>> x_by_seed;     // n·p per key (NaN if absent)
  std::vector<double> sig2_sum(static_cast<std::size_t>(frames) * columns, 0.0);
  std::vector<int> sig2_n(sig2_sum.size(), 0);
  std::vector<signed char> key_level(sig2_sum.size(), -1);  // central part of the first cloud
  Eigen::Vector3d n0 = Eigen::Vector3d::Zero();
  int used = 0;
  for (int seed = first; seed <= last; ++seed) {
    const fs::path ply = cache / ("seed_" + std::to_string(seed) + ".ply");
    if (!fs::exists(ply)) continue;
    const PointCloud cloud = read_ply(ply.string());
    ++used;
    for (std::size_t l = 0; l < losses.size(); ++l) {
      StepEvaluationOptions o;
      o.fit.loss = losses[l].second;
      if (o.fit.loss == RobustLoss::kHuber) o.fit.tuning_constant = 1.345;
      const StepEvaluation ev = evaluate_steps(cloud, cert, &sensor, o);
      for (std::size_t k = 0; k < K; ++k) {
        const EvaluatedStep& s = ev.steps[k];
        const double e = s.measured_height_mm - s.certified_mm;
        z_prop[l][k].add(e / s.u_random_propagated_mm);
        z_a[l][k].add(e / s.u_random_type_a_mm);
        err[l][k].add(e);
        u_prop[l][k].add(s.u_random_propagated_mm);
        u_a[l][k].add(s.u_random_type_a_mm);
      }
      if (l == 0 && n0.isZero()) {
        n0 = ev.summary.up;
        // Central parts of the first cloud, re-derived as evaluate_steps does (levels by the
        // fitted offsets, central band along step_axis: good enough to pick keys).
        for (std::size_t i = 0; i < cloud.size(); ++i) {
          const double h = n0.dot(cloud.xyz[i]);
          for (std::size_t j = 0; j < ev.levels.size(); ++j) {
            const EvaluatedLevel& lv = ev.levels[j];
            if (std::abs(h - lv.fit.offset_mm) > 3e-3) continue;
            const int f = cloud.frame[i], u = static_cast<int>(std::lround(cloud.u[i]));
            if (u < 0 || u >= columns || f < 0 || f >= frames) continue;
            key_level[static_cast<std::size_t>(f) * columns + u] = static_cast<signed char>(j);
          }
        }
      }
    }
    std::vector<float> x(sig2_sum.size(), std::nanf(""));
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const int f = cloud.frame[i], u = static_cast<int>(std::lround(cloud.u[i]));
      if (u < 0 || u >= columns || f < 0 || f >= frames) continue;
      const std::size_t key = static_cast<std::size_t>(f) * columns + u;
      x[key] = static_cast<float>(n0.dot(cloud.xyz[i]) * 1e3);  // µm
      const Eigen::Matrix3d c = unpack_covariance(cloud.covariance_mm2[i]);
      sig2_sum[key] += n0.dot(c * n0) * 1e6;
      ++sig2_n[key];
    }
    x_by_seed.push_back(std::move(x));
    std::fprintf(stderr, "evaluated seed %d\n", seed);
  }
  std::printf("seeds %d..%d, %d clouds\n", first, last, used);
  for (std::size_t l = 0; l < losses.size(); ++l)
    for (std::size_t k = 0; k < K; ++k)
      std::printf("loss %-5s step %-4s: E mean %+.4f um sd %.4f um | u_prop %.4f um, E/u_prop "
                  "mean %+.3f sd %.3f | u_A %.4f um, E/u_A sd %.3f\n",
                  losses[l].first.c_str(), cert.steps[k].name.c_str(), err[l][k].mean() * 1e3,
                  err[l][k].sd() * 1e3, u_prop[l][k].mean() * 1e3, z_prop[l][k].mean(),
                  z_prop[l][k].sd(), u_a[l][k].mean() * 1e3, z_a[l][k].sd());

  // Per point across seeds, by level (central keys of the first cloud, present in every seed).
  const int S = static_cast<int>(x_by_seed.size());
  if (S < 3) return 0;
  std::vector<double> mean(sig2_sum.size(), 0.0);
  std::vector<char> complete(sig2_sum.size(), 0);
  for (std::size_t key = 0; key < mean.size(); ++key) {
    if (key_level[key] < 0) continue;
    bool all = true;
    double m = 0;
    for (int s = 0; s < S; ++s) {
      if (std::isnan(x_by_seed[s][key])) { all = false; break; }
      m += x_by_seed[s][key];
    }
    if (!all) continue;
    complete[key] = 1;
    mean[key] = m / S;
  }
  auto dev = [&](int s, std::size_t key) { return x_by_seed[s][key] - mean[key]; };
  for (int lvl = 0; lvl < 5; ++lvl) {
    double var_obs = 0, var_pred = 0, nkeys = 0;
    double c_col = 0, c_col2 = 0, c_frame = 0, c_frame2 = 0;
    double nc = 0, nc2 = 0, nf = 0, nf2 = 0;
    for (int f = 0; f < frames; ++f)
      for (int u = 0; u < columns; ++u) {
        const std::size_t key = static_cast<std::size_t>(f) * columns + u;
        if (!complete[key] || key_level[key] != lvl) continue;
        double v = 0;
        for (int s = 0; s < S; ++s) v += dev(s, key) * dev(s, key);
        var_obs += v / (S - 1);
        var_pred += sig2_sum[key] / sig2_n[key];
        nkeys += 1;
        auto corr = [&](std::size_t other, double* c, double* n) {
          if (!complete[other] || key_level[other] != lvl) return;
          double sxy = 0, sxx = 0, syy = 0;
          for (int s = 0; s < S; ++s) {
            sxy += dev(s, key) * dev(s, other);
            sxx += dev(s, key) * dev(s, key);
            syy += dev(s, other) * dev(s, other);
          }
          *c += sxy / std::sqrt(sxx * syy);
          *n += 1;
        };
        if (u + 1 < columns) corr(key + 1, &c_col, &nc);
        if (u + 2 < columns) corr(key + 2, &c_col2, &nc2);
        if (f + 1 < frames) corr(key + columns, &c_frame, &nf);
        if (f + 2 < frames) corr(key + 2 * columns, &c_frame2, &nf2);
      }
    // Common mode: the mean deviation of a frame's keys (one line across the level) and of a
    // column's keys (one position along the line, every frame of the level), across seeds,
    // against the independent-points prediction mean σ²/N.
    double fr_obs = 0, fr_pred = 0, fr_n = 0, co_obs = 0, co_pred = 0, co_n = 0;
    auto common = [&](const std::vector<std::size_t>& keys, std::size_t min_keys, double* obs,
                      double* pred, double* n) {
      if (keys.size() < min_keys) return;
      double m2 = 0, ms = 0, sp = 0;
      for (int s2 = 0; s2 < S; ++s2) {
        double m = 0;
        for (const std::size_t key : keys) m += dev(s2, key);
        m /= static_cast<double>(keys.size());
        m2 += m * m;
        ms += m;
      }
      for (const std::size_t key : keys) sp += sig2_sum[key] / sig2_n[key];
      *obs += (m2 - ms * ms / S) / (S - 1);
      *pred += sp / static_cast<double>(keys.size()) / static_cast<double>(keys.size());
      *n += 1;
    };
    for (int f = 0; f < frames; ++f) {
      std::vector<std::size_t> keys;
      for (int u = 0; u < columns; ++u) {
        const std::size_t key = static_cast<std::size_t>(f) * columns + u;
        if (complete[key] && key_level[key] == lvl) keys.push_back(key);
      }
      common(keys, 20, &fr_obs, &fr_pred, &fr_n);
    }
    for (int u = 0; u < columns; ++u) {
      std::vector<std::size_t> keys;
      for (int f = 0; f < frames; ++f) {
        const std::size_t key = static_cast<std::size_t>(f) * columns + u;
        if (complete[key] && key_level[key] == lvl) keys.push_back(key);
      }
      common(keys, 5, &co_obs, &co_pred, &co_n);
    }
    std::printf("level %d common mode: frame means (%.0f frames) var ratio obs/pred %.4f "
                "(sd %.4f); column means (%.0f columns) var ratio %.4f (sd %.4f)\n",
                lvl, fr_n, fr_obs / fr_pred, std::sqrt(fr_obs / fr_pred), co_n, co_obs / co_pred,
                std::sqrt(co_obs / co_pred));
    if (nkeys == 0) continue;
    std::printf("level %d: %.0f keys, across-seed var of n.p %.6f um^2, mean propagated "
                "sigma_n^2 %.6f um^2, ratio sd %.4f | corr next column %+.4f (%.0f), +2 "
                "columns %+.4f, next frame %+.4f (%.0f), +2 frames %+.4f\n",
                lvl, nkeys, var_obs / nkeys, var_pred / nkeys, std::sqrt(var_obs / var_pred),
                c_col / nc, nc, c_col2 / nc2, c_frame / nf, nf, c_frame2 / nf2);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: %s sim|eval <cache_dir> <first_seed> <last_seed>\n", argv[0]);
    return 2;
  }
  const std::string mode = argv[1];
  const int first = std::atoi(argv[3]), last = std::atoi(argv[4]);
  try {
    if (mode == "sim") return run_sim(argv[2], first, last);
    if (mode == "eval") return run_eval(argv[2], first, last);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 2;
}
