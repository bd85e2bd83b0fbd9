// Individuals control chart of a check's history (evaluate/control_chart.h): limits against
// analytic values, each rule at exactly the point where it must fire, short histories, and
// the issue 8 acceptance case: a slow drift is flagged before the MPE is exceeded, without the
// chart crying wolf on a stable scanner.
#include "evaluate/control_chart.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "core/random.h"
#include "evaluate/verification_history.h"
#include "test_util.h"

namespace tracemet {
namespace {

constexpr double kCentreMm = 0.01;      // arbitrary offset of the series
constexpr double kAmplitudeMm = 0.001;  // half the step of the alternating series
// Sums of a few values of order 0.01 mm round off at ~1e-17 mm.
constexpr double kLimitTolMm = 1e-12;

ControlChartInput point(double value_mm) {
  return {"", value_mm, 0.1e-3, ToleranceZone::symmetric(1.0)};
}

// c + a, c − a, c + a, ...: mean c, every moving range 2a.
std::vector<ControlChartInput> alternating(int n) {
  std::vector<ControlChartInput> v;
  for (int i = 0; i < n; ++i) v.push_back(point(kCentreMm + (i % 2 ? -1 : 1) * kAmplitudeMm));
  return v;
}

ControlChartOptions fixed_baseline(int n) {
  ControlChartOptions o;
  o.baseline_points = n;
  return o;
}

TEST(ControlChart, LimitsOfAnAlternatingSeriesAreAnalytic) {
  const auto series = alternating(8);
  const ControlChart chart = build_control_chart(series, fixed_baseline(8));
  const ControlLimits& l = chart.summary.chart_limits;
  ASSERT_TRUE(l.defined);
  // MR̄ = 2a, σ = MR̄ / 1.128, limits c ± 3σ.
  const double sigma = 2 * kAmplitudeMm / 1.128;
  EXPECT_NEAR(l.centre, kCentreMm, kLimitTolMm);
  EXPECT_NEAR(l.sigma, sigma, kLimitTolMm);
  EXPECT_NEAR(l.upper, kCentreMm + 3 * sigma, kLimitTolMm);
  EXPECT_NEAR(l.lower, kCentreMm - 3 * sigma, kLimitTolMm);
  EXPECT_EQ(chart.summary.status, "ok");
  EXPECT_EQ(chart.summary.points_flagged, 0);

  // Sample standard deviation: sqrt(Σ a² / (n − 1)) = a √(8/7).
  ControlChartOptions sd = fixed_baseline(8);
  sd.sigma_estimate = SigmaEstimate::kSampleStandardDeviation;
  EXPECT_NEAR(build_control_chart(series, sd).summary.chart_limits.sigma,
              kAmplitudeMm * std::sqrt(8.0 / 7.0), kLimitTolMm);
}

TEST(ControlChart, ExpandingBaselineJudgesEachPointAgainstThePointsBeforeIt) {
  auto series = alternating(6);
  series.push_back(point(kCentreMm + 0.5 * kAmplitudeMm));
  const ControlChart chart = build_control_chart(series, ControlChartOptions{});
  ASSERT_EQ(chart.points.size(), 7u);
  EXPECT_FALSE(chart.points[4].judged);  // 4 predecessors < minimum_baseline_points = 5
  EXPECT_TRUE(chart.points[5].judged);
  EXPECT_EQ(chart.points[5].limits.baseline_count, 5);
  // Point 6 against the 6 alternating points: centre c, σ = 2a / 1.128.
  EXPECT_EQ(chart.points[6].limits.baseline_count, 6);
  EXPECT_NEAR(chart.points[6].limits.centre, kCentreMm, kLimitTolMm);
  EXPECT_NEAR(chart.points[6].limits.sigma, 2 * kAmplitudeMm / 1.128, kLimitTolMm);
  // The drawn lines come from every point.
  EXPECT_EQ(chart.summary.chart_limits.baseline_count, 7);
  EXPECT_EQ(chart.summary.points_judged, 2);
}

TEST(ControlChart, ARunOfSevenIsFlaggedAtTheSeventhPoint) {
  auto series = alternating(8);  // ends below the centre line
  for (int i = 0; i < 7; ++i) series.push_back(point(kCentreMm + 0.5 * kAmplitudeMm));
  const ControlChart chart = build_control_chart(series, fixed_baseline(8));
  for (int i = 8; i < 14; ++i) EXPECT_FALSE(chart.points[i].in_run) << "point " << i;
  EXPECT_TRUE(chart.points[14].in_run);
  EXPECT_FALSE(chart.points[14].beyond_limits);  // 0.5a is well inside c ± 5.3a
  ASSERT_TRUE(chart.summary.first_flagged_index.has_value());
  EXPECT_EQ(*chart.summary.first_flagged_index, 14);
  EXPECT_TRUE(chart.summary.latest_flagged);
  ASSERT_EQ(chart.points[14].reasons.size(), 1u);
  EXPECT_NE(chart.points[14].reasons[0].find("7 consecutive judged points above"),
            std::string::npos);

  // A point exactly on the centre line ends the run: 3 + 4 above is no run of 7.
  series[11] = point(kCentreMm);
  EXPECT_EQ(build_control_chart(series, fixed_baseline(8)).summary.points_flagged, 0);
}

TEST(ControlChart, APointBeyondTheLimitIsFlaggedAndOneJustInsideIsNot) {
  const double ucl = kCentreMm + 3 * 2 * kAmplitudeMm / 1.128;
  constexpr double kEpsMm = 1e-9;  // far above the round-off of the limit (kLimitTolMm)
  auto series = alternating(8);
  series.push_back(point(ucl - kEpsMm));
  series.push_back(point(ucl + kEpsMm));
  const ControlChart chart = build_control_chart(series, fixed_baseline(8));
  EXPECT_FALSE(chart.points[8].beyond_limits);
  EXPECT_TRUE(chart.points[9].beyond_limits);
  EXPECT_EQ(chart.summary.points_flagged, 1);
  EXPECT_EQ(*chart.summary.first_flagged_index, 9);
  EXPECT_NE(chart.points[9].reasons[0].find("beyond the limits"), std::string::npos);
  // Below the lower limit too.
  series.back() = point(2 * kCentreMm - ucl - kEpsMm);
  EXPECT_TRUE(build_control_chart(series, fixed_baseline(8)).points[9].beyond_limits);
}

TEST(ControlChart, TrendRuleIsOptionalAndFiresAtTheSixthRisingValue) {
  std::vector<ControlChartInput> series;
  for (int i = 0; i < 6; ++i) series.push_back(point(1e-4 * i));
  ControlChartOptions o;
  EXPECT_FALSE(build_control_chart(series, o).points[5].in_trend);  // off by default
  o.trend_length = 6;
  const ControlChart chart = build_control_chart(series, o);
  EXPECT_FALSE(chart.points[4].in_trend);
  EXPECT_TRUE(chart.points[5].in_trend);
  EXPECT_NE(chart.points[5].reasons.back().find("steadily increasing"), std::string::npos);
}

TEST(ControlChart, ShortHistoriesAreInsufficientNotJudgedFromOnePoint) {
  const ControlChart one = build_control_chart(alternating(1), ControlChartOptions{});
  EXPECT_EQ(one.summary.status, "insufficient history");
  EXPECT_EQ(one.summary.points_judged, 0);
  EXPECT_FALSE(one.summary.chart_limits.defined);
  EXPECT_FALSE(one.summary.warnings.empty());
  EXPECT_EQ(build_control_chart(alternating(5), ControlChartOptions{}).summary.status,
            "insufficient history");
  // A fixed baseline of 8 applies only once it is complete.
  EXPECT_EQ(build_control_chart(alternating(7), fixed_baseline(8)).summary.status,
            "insufficient history");
  EXPECT_EQ(
      build_control_chart(std::vector<ControlChartInput>{}, ControlChartOptions{}).summary.status,
      "insufficient history");
}

TEST(ControlChart, ReportsMpeExceedanceAndRejectsBadInput) {
  std::vector<ControlChartInput> series = alternating(3);
  series.push_back({"r3", 1.0005e-3, 0.1e-3, ToleranceZone::symmetric(1e-3)});
  const ControlChart chart = build_control_chart(series, ControlChartOptions{});
  EXPECT_FALSE(chart.points[2].exceeds_mpe);
  EXPECT_TRUE(chart.points[3].exceeds_mpe);
  EXPECT_EQ(*chart.summary.first_mpe_exceeded_index, 3);
  EXPECT_NO_THROW((void)dump_json(to_json(chart)));

  ControlChartOptions bad;
  bad.minimum_baseline_points = 1;
  EXPECT_NE(test::input_error_message([&] {
              (void)build_control_chart(series, bad);
            }).find("minimum_baseline_points"),
            std::string::npos);
  series[1].value = NAN;
  EXPECT_NE(test::input_error_message([&] {
              (void)build_control_chart(series, ControlChartOptions{});
            }).find("point 1"),
            std::string::npos);
}

// Issue 8 acceptance: ten nightly runs with a slowly increasing drift. Numbers:
//   noise σ = 0.1 µm: the run-to-run spread of the L4 step error of the default simulated scan
//     (seeds 1-3: −0.155, −0.010, +0.086 µm, sd 0.12 µm);
//   MPE = 1 µm: the default plan's step-error MPE (artefacts/plans/default_step_master.json),
//     10 σ, so noise alone never exceeds it;
//   drift 0.11 µm per run: the expected error crosses the MPE at run 9 of 0..9.
constexpr double kNoiseMm = 0.1e-3;
constexpr double kMpeMm = 1e-3;
constexpr double kDriftPerRunMm = 0.11e-3;
constexpr int kRuns = 10;

std::vector<ControlChartInput> nightly_series(Rng& rng, double drift_per_run_mm) {
  std::vector<ControlChartInput> v;
  for (int i = 0; i < kRuns; ++i)
    v.push_back({"run-" + std::to_string(i), drift_per_run_mm * i + kNoiseMm * rng.normal(),
                 2 * kNoiseMm, ToleranceZone::symmetric(kMpeMm)});
  return v;
}

bool flagged_before_mpe(const ControlChartSummary& s) {
  return s.first_flagged_index &&
         (!s.first_mpe_exceeded_index || *s.first_flagged_index < *s.first_mpe_exceeded_index);
}

TEST(ControlChart, SlowDriftIsFlaggedBeforeTheMpeIsExceededAndAStableScannerRarelyIs) {
  // Rates over many seeded histories, so the verdict does not hang on one lucky seed.
  // Measured with 2000 histories: drift flagged before the MPE 0.944, stable histories with a
  // flag 0.172 (the short baselines, see ControlChartOptions::minimum_baseline_points). The
  // bounds are 4 binomial standard deviations (n = 500) away from those rates.
  constexpr int kHistories = 500;
  constexpr double kMinDetectionRate = 0.90;
  constexpr double kMaxFalseAlarmRate = 0.25;
  Rng rng(test::seed_from_test_name());
  int detected = 0, false_alarms = 0;
  for (int h = 0; h < kHistories; ++h) {
    if (flagged_before_mpe(build_control_chart(nightly_series(rng, kDriftPerRunMm)).summary))
      ++detected;
    if (build_control_chart(nightly_series(rng, 0.0)).summary.first_flagged_index) ++false_alarms;
  }
  EXPECT_GE(detected, kMinDetectionRate * kHistories);
  EXPECT_LE(false_alarms, kMaxFalseAlarmRate * kHistories);
}

TEST(ControlChart, DriftInAHistoryDatabaseIsFlaggedBeforeTheMpe) {
  // The same scenario end to end: ten runs appended to a history, read back, charted.
  const std::string path = (test::scratch_dir() / "history.sqlite").string();
  Rng rng(test::seed_from_test_name());
  {
    VerificationHistory history(path);
    int day = 1;
    for (const ControlChartInput& p : nightly_series(rng, kDriftPerRunMm)) {
      HistoryRecord r;
      r.run_id = p.label;
      r.time_utc =
          "2025-01-" + std::string(day < 10 ? "0" : "") + std::to_string(day) + "T02:00:00Z";
      ++day;
      r.plan_id = "default_step_master";
      r.check_id = "step_error.L4";
      r.quantity = "step height error";
      r.value_mm = p.value;
      r.expanded_uncertainty_mm = p.expanded_uncertainty;
      r.mpe_zone_mm = *p.mpe_zone;
      r.verdict = std::abs(p.value) + p.expanded_uncertainty <= kMpeMm ? Verdict::kPass
                                                                       : Verdict::kInconclusive;
      history.append({r});
    }
  }
  const VerificationHistory history(path);
  const ControlChart chart = build_control_chart(history.history("step_error.L4"));
  ASSERT_EQ(chart.points.size(), static_cast<std::size_t>(kRuns));
  EXPECT_EQ(chart.points[0].input.label, "run-0");
  EXPECT_EQ(chart.summary.status, "ok");
  EXPECT_TRUE(flagged_before_mpe(chart.summary)) << dump_json(to_json(chart));
}

}  // namespace
}  // namespace tracemet
