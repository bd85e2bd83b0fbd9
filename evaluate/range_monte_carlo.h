// What the Monte Carlo evaluations of a form range share (the flatness F and its trials,
// evaluate/flatness.h; the probing form error P_F, evaluate/probing_form.h): the VDI/VDE 2634-2
// removal of the largest residuals, the trials' random streams and threads, and the summary of
// the trial values (JCGM 101: mean, standard deviation, probabilistically symmetric interval).
#pragma once

#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

namespace tracemet {

// ⌊fraction·n⌋, the number of points the removal takes (the 1e-9 keeps 0.003·1000 = 3 from
// rounding down to 2).
[[nodiscard]] std::size_t largest_fraction_count(double fraction, std::size_t n);

// The point indices of `abs_residual_and_index` ({|r_i|, i}) kept after removing the `drop`
// with the largest |r|, ascending; the removed ones into *removed (appended, ascending) when
// given. Ties by index, so the removed set never depends on the order given. drop <= size.
[[nodiscard]] std::vector<std::size_t> keep_all_but_largest(
    std::vector<std::pair<double, std::size_t>> abs_residual_and_index, std::size_t drop,
    std::vector<std::size_t>* removed);

// The seed of trial `trial`'s random stream in an evaluation seeded with `seed`: every trial its
// own stream, so the result does not depend on the threads.
[[nodiscard]] std::uint64_t trial_seed(std::uint64_t seed, int trial);

// Runs body(begin, end) over chunks of the trials [0, trials) with TBB on `threads` threads
// (0 = TBB's default; more than TBB may run are clamped, which only makes TBB warn otherwise).
// An exception in a trial cancels the loop and is rethrown here.
void run_trials(int trials, int threads, const std::function<void(int begin, int end)>& body);

// The Monte Carlo distribution of one range value.
struct TrialSummary {
  double value_mm = 0.0;    // the value of the measured points
  double mc_mean_mm = 0.0;  // mean of the trials
  double u_mm = 0.0;        // standard deviation of the trials (divisor M − 1)
  double expanded_mm = 0.0; // 2·u (k = 2, for decision rules; the interval is the MC statement)
  double interval_low_mm = 0.0, interval_high_mm = 0.0;  // coverage interval (probability p)
  // mc_mean − value: the noise bias of a range (the trials add noise to already noisy points).
  // Reported, not subtracted.
  double noise_bias_mm = 0.0;
};

// The summary of the trial values (>= 2) of `value` for coverage probability p.
[[nodiscard]] TrialSummary summarise_trials(double value, std::vector<double> trials, double p);

}  // namespace tracemet
