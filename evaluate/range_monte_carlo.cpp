#include "evaluate/range_monte_carlo.h"

#include <tbb/blocked_range.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>

#include "core/random.h"
#include "uncertainty/sampling.h"

namespace tracemet {

std::size_t largest_fraction_count(double fraction, std::size_t n) {
  return static_cast<std::size_t>(std::floor(fraction * static_cast<double>(n) + 1e-9));
}

std::vector<std::size_t> keep_all_but_largest(
    std::vector<std::pair<double, std::size_t>> r, std::size_t drop,
    std::vector<std::size_t>* removed) {
  drop = std::min(drop, r.size());
  // Largest |residual| first; ties by index.
  std::nth_element(r.begin(), r.begin() + static_cast<std::ptrdiff_t>(drop), r.end(),
                   [](const auto& a, const auto& b) {
                     return a.first > b.first || (a.first == b.first && a.second < b.second);
                   });
  std::vector<std::size_t> keep;
  keep.reserve(r.size() - drop);
  for (std::size_t k = drop; k < r.size(); ++k) keep.push_back(r[k].second);
  std::sort(keep.begin(), keep.end());
  if (removed) {
    const std::size_t first = removed->size();
    for (std::size_t k = 0; k < drop; ++k) removed->push_back(r[k].second);
    std::sort(removed->begin() + static_cast<std::ptrdiff_t>(first), removed->end());
  }
  return keep;
}

std::uint64_t trial_seed(std::uint64_t seed, int trial) {
  return splitmix64(seed ^ splitmix64(static_cast<std::uint64_t>(trial) + 1));
}

void run_trials(int trials, int threads, const std::function<void(int begin, int end)>& body) {
  tbb::task_arena arena(threads > 0 ? std::min(threads, tbb::info::default_concurrency())
                                    : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, trials),
                      [&](const tbb::blocked_range<int>& range) { body(range.begin(), range.end()); });
  });
}

TrialSummary summarise_trials(double value, std::vector<double> v, double p) {
  TrialSummary u;
  u.value_mm = value;
  const std::size_t m = v.size();
  long double s = 0;
  for (double x : v) s += x;
  const long double mean = s / m;
  long double ss = 0;
  for (double x : v) ss += (x - mean) * (x - mean);
  u.mc_mean_mm = static_cast<double>(mean);
  u.u_mm = m > 1 ? static_cast<double>(std::sqrt(ss / (m - 1))) : 0.0;
  u.expanded_mm = 2.0 * u.u_mm;
  std::sort(v.begin(), v.end());
  const auto [lo, hi] = uncertainty::symmetric_indices(p, static_cast<long long>(m));
  u.interval_low_mm = v[static_cast<std::size_t>(lo)];
  u.interval_high_mm = v[static_cast<std::size_t>(hi)];
  u.noise_bias_mm = u.mc_mean_mm - value;
  return u;
}

}  // namespace tracemet
