#include "evaluate/uncertainty_validation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/error.h"

namespace tracemet {

namespace {

// z of a two-sided 95 % normal interval, for the Wilson score interval of the coverage.
constexpr double kWilsonZ = 1.959963984540054;

std::string fmt(double x, int decimals = 3) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, x);
  return buf;
}

}  // namespace

void UncertaintyValidationOptions::validate() const {
  const std::string w = "uncertainty validation options: ";
  if (min_repeats < 2)
    throw InputError(w + "min_repeats: must be >= 2, got " + std::to_string(min_repeats));
  if (!(coverage_min > 0.0 && coverage_min < coverage_max && coverage_max <= 1.0))
    throw InputError(w +
                     "coverage_min, coverage_max: need 0 < coverage_min < coverage_max <= 1, got " +
                     fmt(coverage_min, 4) + ", " + fmt(coverage_max, 4));
  if (!(std::isfinite(histogram_limit) && histogram_limit > 0.0))
    throw InputError(w + "histogram_limit: must be finite and > 0");
  if (histogram_bins < 1 || histogram_bins > 1000)
    throw InputError(w + "histogram_bins: must be in [1, 1000], got " +
                     std::to_string(histogram_bins));
}

Json to_json(const UncertaintyValidationOptions& o) {
  return {{"min_repeats", o.min_repeats},
          {"coverage_min", o.coverage_min},
          {"coverage_max", o.coverage_max},
          {"histogram_limit", o.histogram_limit},
          {"histogram_bins", o.histogram_bins}};
}

std::string to_string(CoverageFlag flag) {
  switch (flag) {
    case CoverageFlag::kOk:
      return "ok";
    case CoverageFlag::kTooSmall:
      return "too_small";
    case CoverageFlag::kTooLarge:
      return "too_large";
  }
  return "?";
}

double quantile_type7(std::vector<double> values, double q) {
  if (values.empty()) throw InputError("quantile of no values");
  if (!(q >= 0.0 && q <= 1.0)) throw InputError("quantile: q must be in [0, 1], got " + fmt(q, 4));
  std::sort(values.begin(), values.end());
  const double h = (static_cast<double>(values.size()) - 1.0) * q;
  const auto lo = static_cast<std::size_t>(std::floor(h));
  const std::size_t hi = std::min(lo + 1, values.size() - 1);
  return values[lo] + (h - static_cast<double>(lo)) * (values[hi] - values[lo]);
}

CoverageSummary summarize_coverage(const std::string& check_id,
                                   const std::vector<CoverageSample>& samples,
                                   const UncertaintyValidationOptions& options) {
  options.validate();
  const std::string w = "uncertainty validation of '" + check_id + "'";
  const int n = static_cast<int>(samples.size());
  if (n < options.min_repeats)
    throw InputError(w + ": " + std::to_string(n) + " repeats; a coverage needs at least " +
                     std::to_string(options.min_repeats));
  CoverageSummary s;
  s.check_id = check_id;
  s.n = n;
  s.k_min = samples[0].k;
  s.k_max = samples[0].k;
  std::vector<double> en;
  en.reserve(samples.size());
  double sum_e = 0.0, sum_U = 0.0;
  for (int i = 0; i < n; ++i) {
    const CoverageSample& x = samples[static_cast<std::size_t>(i)];
    const std::string r = w + ": repeat " + std::to_string(i);
    if (!std::isfinite(x.error_mm)) throw InputError(r + ": the error is not finite");
    if (!(std::isfinite(x.U_mm) && x.U_mm > 0.0))
      throw InputError(r + ": U must be finite and > 0, got " + fmt(x.U_mm, 9) + " mm");
    if (!(std::isfinite(x.k) && x.k > 0.0)) throw InputError(r + ": k must be finite and > 0");
    s.covered += std::abs(x.error_mm) <= x.U_mm;
    en.push_back(x.error_mm / x.U_mm);
    s.k_min = std::min(s.k_min, x.k);
    s.k_max = std::max(s.k_max, x.k);
    sum_e += x.error_mm;
    sum_U += x.U_mm;
  }
  const double nd = static_cast<double>(n);
  s.coverage = s.covered / nd;
  // Wilson score interval (Wilson 1927): good at p near 1, where p ± z√(p(1−p)/n) is not.
  const double z2 = kWilsonZ * kWilsonZ;
  const double centre = (s.coverage + z2 / (2 * nd)) / (1 + z2 / nd);
  const double half =
      kWilsonZ / (1 + z2 / nd) * std::sqrt(s.coverage * (1 - s.coverage) / nd + z2 / (4 * nd * nd));
  s.coverage_low95 = std::max(0.0, centre - half);
  s.coverage_high95 = std::min(1.0, centre + half);

  double sum_en = 0.0;
  for (double v : en) sum_en += v;
  s.en_mean = sum_en / nd;
  s.error_mean_mm = sum_e / nd;
  s.U_mean_mm = sum_U / nd;
  double ss_en = 0.0, ss_e = 0.0;
  for (int i = 0; i < n; ++i) {
    ss_en += (en[static_cast<std::size_t>(i)] - s.en_mean) *
             (en[static_cast<std::size_t>(i)] - s.en_mean);
    const double d = samples[static_cast<std::size_t>(i)].error_mm - s.error_mean_mm;
    ss_e += d * d;
  }
  s.en_std = std::sqrt(ss_en / (nd - 1));
  s.error_std_mm = std::sqrt(ss_e / (nd - 1));
  s.en_q05 = quantile_type7(en, 0.05);
  s.en_q50 = quantile_type7(en, 0.50);
  s.en_q95 = quantile_type7(en, 0.95);

  EnHistogram& hist = s.histogram;
  hist.lower = -options.histogram_limit;
  hist.upper = options.histogram_limit;
  hist.counts.assign(static_cast<std::size_t>(options.histogram_bins), 0);
  const double width = (hist.upper - hist.lower) / options.histogram_bins;
  for (double v : en) {
    if (v < hist.lower) {
      ++hist.below;
    } else if (v > hist.upper) {
      ++hist.above;
    } else {
      const int bin = std::min(options.histogram_bins - 1,
                               static_cast<int>(std::floor((v - hist.lower) / width)));
      ++hist.counts[static_cast<std::size_t>(bin)];
    }
  }

  const std::string stated = std::to_string(s.covered) + " of " + std::to_string(n) +
                             " repeats within U: coverage " + fmt(s.coverage) + " (95 % interval " +
                             fmt(s.coverage_low95) + " .. " + fmt(s.coverage_high95) + ")";
  if (s.coverage < options.coverage_min) {
    s.flag = CoverageFlag::kTooSmall;
    s.reason = stated + " < " + fmt(options.coverage_min) + ": U is too small";
  } else if (s.coverage > options.coverage_max) {
    s.flag = CoverageFlag::kTooLarge;
    s.reason = stated + " > " + fmt(options.coverage_max) + ": U is too large";
  } else {
    s.flag = CoverageFlag::kOk;
    s.reason =
        stated + " within [" + fmt(options.coverage_min) + ", " + fmt(options.coverage_max) + "]";
  }
  return s;
}

Json to_json(const CoverageSummary& s) {
  return {{"check_id", s.check_id},
          {"n", s.n},
          {"covered", s.covered},
          {"coverage", s.coverage},
          {"coverage_interval_95", {s.coverage_low95, s.coverage_high95}},
          {"k", {{"min", s.k_min}, {"max", s.k_max}}},
          {"en",
           {{"mean", s.en_mean},
            {"std", s.en_std},
            {"q05", s.en_q05},
            {"q50", s.en_q50},
            {"q95", s.en_q95}}},
          {"error_mm", {{"mean", s.error_mean_mm}, {"std", s.error_std_mm}}},
          {"U_mean_mm", s.U_mean_mm},
          {"histogram",
           {{"lower", s.histogram.lower},
            {"upper", s.histogram.upper},
            {"counts", s.histogram.counts},
            {"below", s.histogram.below},
            {"above", s.histogram.above}}},
          {"flag", to_string(s.flag)},
          {"reason", s.reason}};
}

}  // namespace tracemet
