// Coverage statistics of `tracemet verify --validate-uncertainty`
// (evaluate/uncertainty_validation.h): synthetic normal errors with a correct, too small and too
// large U, the flag thresholds and the |error| = U boundary, quantiles, the histogram's bins, the
// Wilson interval, and bad input.
#include "evaluate/uncertainty_validation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/random.h"
#include "test_util.h"

namespace tracemet {
namespace {

constexpr double kSigmaMm = 0.03e-3;  // 30 nm, the size of the default plan's step-height noise
constexpr int kDraws = 2000;

std::vector<CoverageSample> normal_samples(double k, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<CoverageSample> s;
  for (int i = 0; i < kDraws; ++i) s.push_back({kSigmaMm * rng.normal(), k * kSigmaMm, k});
  return s;
}

// Expected coverages of a normal error: P(|z| <= k) = erf(k/√2): k = 2: 0.9545, k = 1: 0.6827,
// k = 3.5: 0.99953. Tolerance: 4 binomial standard deviations at N = 2000 (≤ 0.0084 at k = 2,
// 0.042 at k = 1), so a correct implementation fails about once in 10⁴ seeds, a wrong
// comparison (|e| < 2U, or e against U/k) far outside.
double binomial_tol(double p) { return 4.0 * std::sqrt(p * (1 - p) / kDraws); }

TEST(UncertaintyValidation, CorrectUncertaintyCoversAtItsProbability) {
  const CoverageSummary s =
      summarize_coverage("step.L1", normal_samples(2.0, test::seed_from_test_name()));
  const double p = std::erf(2.0 / std::sqrt(2.0));
  EXPECT_EQ(s.n, kDraws);
  EXPECT_NEAR(s.coverage, p, binomial_tol(p));
  EXPECT_EQ(s.flag, CoverageFlag::kOk) << s.reason;
  // E_n = e/U = z/2: mean 0 (tol 4σ/√N), std 1/2 (tol ~4 std errors, 0.5·4/√(2N)).
  EXPECT_NEAR(s.en_mean, 0.0, 4 * 0.5 / std::sqrt(kDraws));
  EXPECT_NEAR(s.en_std, 0.5, 4 * 0.5 / std::sqrt(2.0 * kDraws));
  // Normal quantiles of z/2: ±1.645/2, 0 (tol 0.05, about 4 standard errors of a 5 % quantile).
  EXPECT_NEAR(s.en_q05, -0.8224, 0.05);
  EXPECT_NEAR(s.en_q50, 0.0, 0.05);
  EXPECT_NEAR(s.en_q95, 0.8224, 0.05);
  EXPECT_EQ(s.k_min, 2.0);
  EXPECT_EQ(s.k_max, 2.0);
  EXPECT_NEAR(s.error_std_mm, kSigmaMm, 0.1 * kSigmaMm);
  EXPECT_LE(s.coverage_low95, s.coverage);
  EXPECT_GE(s.coverage_high95, s.coverage);
  int total = s.histogram.below + s.histogram.above;
  for (int c : s.histogram.counts) total += c;
  EXPECT_EQ(total, kDraws);
  EXPECT_EQ(s.histogram.counts.size(), 16u);
}

TEST(UncertaintyValidation, TooSmallUncertaintyIsFlagged) {
  const CoverageSummary s =
      summarize_coverage("x", normal_samples(1.0, test::seed_from_test_name()));
  const double p = std::erf(1.0 / std::sqrt(2.0));
  EXPECT_NEAR(s.coverage, p, binomial_tol(p));
  EXPECT_EQ(s.flag, CoverageFlag::kTooSmall);
  EXPECT_NE(s.reason.find("too small"), std::string::npos) << s.reason;
}

TEST(UncertaintyValidation, TooLargeUncertaintyIsFlagged) {
  const CoverageSummary s =
      summarize_coverage("x", normal_samples(3.5, test::seed_from_test_name()));
  // P(|z| > 3.5) = 4.7e-4: ~1 of 2000 outside; > 0.995 needs fewer than 10.
  EXPECT_GT(s.coverage, 0.995);
  EXPECT_EQ(s.flag, CoverageFlag::kTooLarge);
  EXPECT_NE(s.reason.find("too large"), std::string::npos) << s.reason;
}

// n samples with U = 1 µm, of which `outside` have |error| just above U, the others exactly U
// (the boundary counts as covered), alternating signs.
std::vector<CoverageSample> boundary_samples(int n, int outside) {
  std::vector<CoverageSample> s;
  const double U = 1e-3;
  for (int i = 0; i < n; ++i) {
    const double sign = i % 2 ? -1.0 : 1.0;
    s.push_back({sign * (i < outside ? std::nextafter(U, 1.0) : U), U, 2.0});
  }
  return s;
}

TEST(UncertaintyValidation, FlagThresholdsAndTheBoundary) {
  // |error| == U is covered: all 10 at the boundary → coverage 1 → too large.
  EXPECT_EQ(summarize_coverage("b", boundary_samples(10, 0)).covered, 10);
  EXPECT_EQ(summarize_coverage("b", boundary_samples(10, 0)).flag, CoverageFlag::kTooLarge);
  // 9 of 10 = 0.90 is not below 0.90: ok; 8 of 10: too small.
  const CoverageSummary nine = summarize_coverage("b", boundary_samples(10, 1));
  EXPECT_EQ(nine.covered, 9);
  EXPECT_DOUBLE_EQ(nine.coverage, 0.9);
  EXPECT_EQ(nine.flag, CoverageFlag::kOk) << nine.reason;
  EXPECT_EQ(summarize_coverage("b", boundary_samples(10, 2)).flag, CoverageFlag::kTooSmall);
  // 199 of 200 = 0.995 is not above 0.995: ok; 200 of 200: too large.
  EXPECT_EQ(summarize_coverage("b", boundary_samples(200, 1)).flag, CoverageFlag::kOk);
  EXPECT_EQ(summarize_coverage("b", boundary_samples(200, 0)).flag, CoverageFlag::kTooLarge);
  // Other thresholds through the options.
  UncertaintyValidationOptions o;
  o.coverage_min = 0.95;
  EXPECT_EQ(summarize_coverage("b", boundary_samples(10, 1), o).flag, CoverageFlag::kTooSmall);
}

TEST(UncertaintyValidation, WilsonIntervalOfTheCoverage) {
  // Golden values: the Wilson score interval (z = 1.959964) computed by hand in Python:
  // 190/200 → [0.910422, 0.972617]; 10/10 → [0.722467, 1].
  const CoverageSummary a = summarize_coverage("w", boundary_samples(200, 10));
  EXPECT_NEAR(a.coverage_low95, 0.910422, 1e-6);
  EXPECT_NEAR(a.coverage_high95, 0.972617, 1e-6);
  const CoverageSummary b = summarize_coverage("w", boundary_samples(10, 0));
  EXPECT_NEAR(b.coverage_low95, 0.722467, 1e-6);
  EXPECT_NEAR(b.coverage_high95, 1.0, 1e-12);
}

TEST(UncertaintyValidation, QuantilesAreType7) {
  // R: quantile(1:5, c(0.05, 0.5, 0.95)) = 1.2, 3, 4.8; quantile(c(2, 10), 0.25) = 4.
  EXPECT_DOUBLE_EQ(quantile_type7({5, 3, 1, 4, 2}, 0.05), 1.2);
  EXPECT_DOUBLE_EQ(quantile_type7({5, 3, 1, 4, 2}, 0.5), 3.0);
  EXPECT_DOUBLE_EQ(quantile_type7({5, 3, 1, 4, 2}, 0.95), 4.8);
  EXPECT_DOUBLE_EQ(quantile_type7({10, 2}, 0.25), 4.0);
  EXPECT_DOUBLE_EQ(quantile_type7({7}, 0.95), 7.0);
  EXPECT_DOUBLE_EQ(quantile_type7({1, 2, 3}, 1.0), 3.0);
  EXPECT_THROW((void)quantile_type7({}, 0.5), InputError);
  EXPECT_THROW((void)quantile_type7({1.0}, 1.5), InputError);
}

TEST(UncertaintyValidation, HistogramBinsOfEn) {
  // U = 1: E_n = error. Default bins: 16 over [−2, 2], width 0.25, bin 12 starts at +1.
  std::vector<CoverageSample> s;
  for (double e : {-3.0, -2.0, 0.999, 1.0, 2.0, 2.5, 0.0, 0.1, -0.1, -1.0})
    s.push_back({e, 1.0, 2.0});
  const CoverageSummary c = summarize_coverage("h", s);
  EXPECT_EQ(c.histogram.below, 1);       // −3
  EXPECT_EQ(c.histogram.above, 1);       // 2.5
  EXPECT_EQ(c.histogram.counts[0], 1);   // −2 (the lower edge is in the first bin)
  EXPECT_EQ(c.histogram.counts[4], 1);   // −1.0
  EXPECT_EQ(c.histogram.counts[7], 1);   // −0.1
  EXPECT_EQ(c.histogram.counts[8], 2);   // 0, 0.1
  EXPECT_EQ(c.histogram.counts[11], 1);  // 0.999
  EXPECT_EQ(c.histogram.counts[12], 1);  // 1.0
  EXPECT_EQ(c.histogram.counts[15], 1);  // 2.0 (the upper edge is in the last bin)
  EXPECT_EQ(c.covered, 6);               // |e| <= 1: −1, −0.1, 0, 0.1, 0.999, 1
}

TEST(UncertaintyValidation, TooFewRepeatsAndBadSamplesAreErrors) {
  auto message = [](const std::vector<CoverageSample>& s) {
    try {
      (void)summarize_coverage("step_error.L2", s);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message({}).find("0 repeats; a coverage needs at least 10"), std::string::npos);
  EXPECT_NE(message({{0.0, 1.0, 2.0}}).find("1 repeats"), std::string::npos);
  EXPECT_NE(message(boundary_samples(9, 0)).find("at least 10"), std::string::npos);
  EXPECT_NE(message(boundary_samples(9, 0)).find("step_error.L2"), std::string::npos);
  std::vector<CoverageSample> s = boundary_samples(10, 0);
  s[3].U_mm = 0.0;
  EXPECT_NE(message(s).find("repeat 3: U must be finite and > 0"), std::string::npos) << message(s);
  s = boundary_samples(10, 0);
  s[5].error_mm = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(message(s).find("repeat 5: the error is not finite"), std::string::npos);
  s = boundary_samples(10, 0);
  s[0].k = -1;
  EXPECT_NE(message(s).find("repeat 0: k"), std::string::npos);

  UncertaintyValidationOptions o;
  o.coverage_max = 0.8;  // below coverage_min
  EXPECT_THROW(o.validate(), InputError);
  o = {};
  o.min_repeats = 1;
  EXPECT_THROW(o.validate(), InputError);
  o = {};
  o.histogram_bins = 0;
  EXPECT_THROW(o.validate(), InputError);
}

}  // namespace
}  // namespace tracemet
