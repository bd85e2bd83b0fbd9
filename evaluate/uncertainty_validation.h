// Uncertainty validation statistics (issue 8, `tracemet verify --validate-uncertainty N`): is a
// check's stated expanded uncertainty U what it claims to be? From N repeats of the same check
// with known truth, each giving an error e_i (the check's value, an error against the truth) and
// its own U_i and k_i, this computes
//   coverage   c = #{|e_i| <= U_i} / N      (the boundary |e| = U counts as covered)
//   E_n        E_n,i = e_i / U_i (signed; |E_n| <= 1 ⇔ covered): mean, sample standard
//              deviation (n − 1), quantiles 5/50/95 % (linear interpolation between order
//              statistics, Hyndman–Fan type 7, R's default) and a histogram over
//              [−histogram_limit, +histogram_limit] in histogram_bins equal bins plus the counts
//              below and above it
//   interval   the Wilson score interval of c at 95 % (z = 1.96): the binomial noise of c alone;
//              at p = 0.95 and N = 200 its half-width is ~0.03
//   flag       "too_small" when c < coverage_min (0.90), "too_large" when c > coverage_max
//              (0.995), else "ok" (the thresholds, applied to c itself; the interval is
//              reported next to it, so a reader sees when a flag is within binomial noise)
// For a U at k = 2 of a normal error, c should be ≈ 0.954 (GUM 6.3.3, p ≈ 95 %); E_n should have
// mean ≈ 0 and standard deviation ≈ 1/k.
//
// Units: errors and U in mm (any one length unit works; E_n and c are dimensionless).
// Failure modes (InputError naming the check and the repeat index): fewer samples than
// min_repeats (including none), a non-finite error, a U that is not finite and > 0, a k that is
// not finite and > 0; invalid options (UncertaintyValidationOptions::validate, InputError naming
// the field).
#pragma once

#include <string>
#include <vector>

#include "core/json_reader.h"

namespace tracemet {

struct UncertaintyValidationOptions {
  // Fewest repeats a coverage is computed from; below it the coverage is noise (N = 10 resolves
  // 0.1). >= 2.
  int min_repeats = 10;
  // Coverage below this flags the uncertainty as too small, above coverage_max as too large
  // (issue 8). 0 < coverage_min < coverage_max <= 1.
  double coverage_min = 0.90;
  double coverage_max = 0.995;
  // E_n histogram: histogram_bins equal bins over [−histogram_limit, +histogram_limit]; the
  // defaults give bins 0.25 wide whose edges fall on ±1 (the coverage boundary). limit > 0,
  // bins in [1, 1000].
  double histogram_limit = 2.0;
  int histogram_bins = 16;
  // InputError "uncertainty validation options: <field>: ..." for the first bad field.
  void validate() const;
};
[[nodiscard]] Json to_json(const UncertaintyValidationOptions& options);

// One repeat of a check: its error against the truth and the U (with its k) it stated.
struct CoverageSample {
  double error_mm = 0.0;
  double U_mm = 0.0;
  double k = 2.0;
};

enum class CoverageFlag { kOk, kTooSmall, kTooLarge };
// "ok", "too_small", "too_large".
[[nodiscard]] std::string to_string(CoverageFlag flag);

struct EnHistogram {
  double lower = 0.0, upper = 0.0;  // range of the bins (E_n, dimensionless)
  std::vector<int> counts;          // bin i: [lower + i·w, lower + (i+1)·w), the last one closed
  int below = 0, above = 0;         // E_n < lower, E_n > upper
};

struct CoverageSummary {
  std::string check_id;
  int n = 0;        // repeats
  int covered = 0;  // repeats with |error| <= U
  double coverage = 0.0;
  double coverage_low95 = 0.0, coverage_high95 = 0.0;  // Wilson score interval, 95 %
  double k_min = 0.0, k_max = 0.0;                     // the k of the repeats' U
  double en_mean = 0.0, en_std = 0.0;                  // E_n = error / U
  double en_q05 = 0.0, en_q50 = 0.0, en_q95 = 0.0;
  double error_mean_mm = 0.0, error_std_mm = 0.0;  // the errors themselves
  double U_mean_mm = 0.0;
  EnHistogram histogram;
  CoverageFlag flag = CoverageFlag::kOk;
  std::string reason;  // why the flag, with the numbers
};

// The statistics of `samples` (in repeat order) of the check `check_id`.
[[nodiscard]] CoverageSummary summarize_coverage(const std::string& check_id,
                                                 const std::vector<CoverageSample>& samples,
                                                 const UncertaintyValidationOptions& options = {});

// {"check_id", "n", "covered", "coverage", "coverage_interval_95", "k": {"min", "max"},
//  "en": {"mean", "std", "q05", "q50", "q95"}, "error_mm": {"mean", "std"}, "U_mean_mm",
//  "histogram": {"lower", "upper", "counts", "below", "above"}, "flag", "reason"}
[[nodiscard]] Json to_json(const CoverageSummary& summary);

// The q-quantile (0 <= q <= 1) of `values` (not empty), Hyndman–Fan type 7. InputError for an
// empty vector or q outside [0, 1].
[[nodiscard]] double quantile_type7(std::vector<double> values, double q);

}  // namespace tracemet
