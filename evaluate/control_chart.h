// Individuals (X) control chart of one check's verification history (issue 8 trend report):
// is the scanner drifting, before it is out of its MPE?
//
// Centre line and σ come from a baseline of points:
//   - expanding (baseline_points = 0, default): each point is judged against all points before
//     it — tonight's run against the history so far;
//   - fixed (baseline_points = N): the first N points (a qualification period) are the
//     baseline for every point, the baseline points included (Phase I practice).
// σ is estimated from the average moving range, σ = MR̄ / d₂ with d₂ = 1.128 (the expected
// range of two normal values in units of σ; Montgomery, "Introduction to Statistical Quality
// Control", 7th ed., §6.4, Table VI), which a slow drift inflates much less than the sample
// standard deviation does; or, as an option, from the sample standard deviation (n − 1).
// Limits: centre ± limit_sigmas·σ (default 3).
//
// Rules, flagged per point with a reason (Western Electric / Nelson rules):
//   beyond limits  the value lies strictly outside [LCL, UCL];
//   run            run_length (default 7) consecutive judged points strictly on one side of
//                  their centre lines; flagged from the point that completes the run on (a
//                  point exactly on the centre line ends a run);
//   trend          (off by default) trend_length consecutive values, each strictly greater
//                  (or each smaller) than the one before (Nelson rule 3: 6).
// Each point also says whether its value lies outside its MPE zone (the value alone, U not
// used: the verdict with U is the plan's decision rule, kept in the record).
//
// Units: whatever the values are in (mm for the verification history); σ and limits in the
// same unit.
//
// Failure modes: a point whose baseline has fewer than minimum_baseline_points points has no
// centre line and no limits (judged = false; a point cannot be judged against the spread of
// one value); when no point can be judged the summary status is "insufficient history" and
// nothing is flagged but trends. σ = 0 (all baseline values equal) gives zero-width limits and
// a warning. Invalid options or non-finite values are an InputError.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/json_reader.h"
#include "evaluate/decision.h"
#include "evaluate/verification_history.h"

namespace tracemet {

enum class SigmaEstimate { kAverageMovingRange, kSampleStandardDeviation };
// "average_moving_range", "sample_standard_deviation".
[[nodiscard]] std::string to_string(SigmaEstimate estimate);

struct ControlChartOptions {
  // 0: expanding baseline (all points before the judged one). N > 0: the first N points.
  int baseline_points = 0;
  // Fewer baseline points than this: no limits for that point. >= 2 (σ needs two values).
  // σ from few points is itself uncertain, so short baselines raise the false-alarm rate far
  // above the nominal 0.27 % per point of 3σ limits: for 10 stable runs (noise only) the chart
  // flags at least one point in ~17 % of histories with 5, ~31 % with 3 (measured by
  // tests/evaluate/control_chart_test.cpp); a drift of 1.1 σ per run is caught before it
  // crosses an MPE of 10 σ in ~94 % of histories with 5. The run rule of 7 needs 12 points.
  int minimum_baseline_points = 5;
  SigmaEstimate sigma_estimate = SigmaEstimate::kAverageMovingRange;
  double limit_sigmas = 3.0;  // half-width of the limits in σ, > 0
  int run_length = 7;         // run rule length, >= 2; 0 switches the rule off
  int trend_length = 0;       // trend rule length, >= 3; 0 (default) switches the rule off
  // InputError "control chart options: <what>".
  void validate() const;
};

// One value of the history.
struct ControlChartInput {
  std::string label;                      // run id or time, for the report
  double value = 0.0;                     // finite
  double expanded_uncertainty = 0.0;      // U, for the error bars, >= 0
  std::optional<ToleranceZone> mpe_zone;  // absent: no MPE known for this point
};

struct ControlLimits {
  bool defined = false;             // false: too few baseline points
  int baseline_count = 0;           // points the centre line and σ were computed from
  double centre = 0.0;              // mean of the baseline
  double sigma = 0.0;               // estimated σ of one value
  double lower = 0.0, upper = 0.0;  // centre ∓ limit_sigmas·σ
};

struct ControlChartPoint {
  ControlChartInput input;
  ControlLimits limits;  // the limits this point is judged against
  bool judged = false;   // limits.defined
  bool beyond_limits = false;
  bool in_run = false;  // completes or continues a run of run_length on one side
  bool in_trend = false;
  bool exceeds_mpe = false;          // value outside input.mpe_zone
  std::vector<std::string> reasons;  // one sentence per rule that fired
  [[nodiscard]] bool flagged() const { return beyond_limits || in_run || in_trend; }
};

struct ControlChartSummary {
  std::string status = "not run";  // "ok", "insufficient history"
  int points = 0, points_judged = 0, points_flagged = 0;
  std::optional<int> first_flagged_index;       // 0-based, the first point any rule flagged
  std::optional<int> first_mpe_exceeded_index;  // the first value outside its MPE zone
  bool latest_flagged = false;                  // the newest point is flagged
  // The chart's drawn lines: the limits from the whole baseline (fixed: the first N points;
  // expanding: every point), not defined when too short.
  ControlLimits chart_limits;
  std::string sigma_method;  // e.g. "average moving range / 1.128"
  std::vector<std::string> warnings;
};

struct ControlChart {
  ControlChartOptions options;
  std::vector<ControlChartPoint> points;
  ControlChartSummary summary;
};

// d₂ for subgroups of 2 (moving ranges of consecutive values).
inline constexpr double kMovingRangeD2 = 1.128;

// The limits from `values` (mean, σ by `options.sigma_estimate`); defined only when there are
// at least options.minimum_baseline_points values.
[[nodiscard]] ControlLimits control_limits(const std::vector<double>& values,
                                           const ControlChartOptions& options);

[[nodiscard]] ControlChart build_control_chart(const std::vector<ControlChartInput>& inputs,
                                               const ControlChartOptions& options = {});
// The chart of one check's history (value_mm, U_mm, MPE zone, labelled with the run id).
[[nodiscard]] ControlChart build_control_chart(const std::vector<HistoryRecord>& history,
                                               const ControlChartOptions& options = {});

[[nodiscard]] Json to_json(const ControlChart& chart);

}  // namespace tracemet
