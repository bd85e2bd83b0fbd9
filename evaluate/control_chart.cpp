#include "evaluate/control_chart.h"

#include <cmath>
#include <sstream>

#include "core/error.h"

namespace tracemet {

std::string to_string(SigmaEstimate estimate) {
  return estimate == SigmaEstimate::kAverageMovingRange ? "average_moving_range"
                                                        : "sample_standard_deviation";
}

void ControlChartOptions::validate() const {
  const std::string w = "control chart options";
  require(baseline_points >= 0, w, "baseline_points must be >= 0 (0 = expanding baseline)");
  require(minimum_baseline_points >= 2, w,
          "minimum_baseline_points must be >= 2 (σ needs two values)");
  require(baseline_points == 0 || baseline_points >= minimum_baseline_points, w,
          "baseline_points must be 0 or >= minimum_baseline_points");
  require(std::isfinite(limit_sigmas) && limit_sigmas > 0, w, "limit_sigmas must be > 0");
  require(run_length == 0 || run_length >= 2, w, "run_length must be 0 (off) or >= 2");
  require(trend_length == 0 || trend_length >= 3, w, "trend_length must be 0 (off) or >= 3");
}

ControlLimits control_limits(const std::vector<double>& values,
                             const ControlChartOptions& options) {
  ControlLimits lim;
  lim.baseline_count = static_cast<int>(values.size());
  if (lim.baseline_count < options.minimum_baseline_points) return lim;
  const double n = static_cast<double>(values.size());
  double sum = 0.0;
  for (double v : values) sum += v;
  lim.centre = sum / n;
  if (options.sigma_estimate == SigmaEstimate::kAverageMovingRange) {
    double mr = 0.0;
    for (std::size_t i = 1; i < values.size(); ++i) mr += std::abs(values[i] - values[i - 1]);
    lim.sigma = mr / (n - 1.0) / kMovingRangeD2;
  } else {
    double ss = 0.0;
    for (double v : values) ss += (v - lim.centre) * (v - lim.centre);
    lim.sigma = std::sqrt(ss / (n - 1.0));
  }
  lim.lower = lim.centre - options.limit_sigmas * lim.sigma;
  lim.upper = lim.centre + options.limit_sigmas * lim.sigma;
  lim.defined = true;
  return lim;
}

namespace {

std::string fmt(double x) {
  std::ostringstream os;
  os.precision(6);
  os << x;
  return os.str();
}

// Marks the points completing a run of `length` judged points strictly on one side.
void apply_run_rule(std::vector<ControlChartPoint>& pts, int length) {
  int run = 0, side = 0, start = 0;
  for (int i = 0; i < static_cast<int>(pts.size()); ++i) {
    ControlChartPoint& p = pts[i];
    if (!p.judged) continue;
    const double d = p.input.value - p.limits.centre;
    const int s = d > 0 ? 1 : (d < 0 ? -1 : 0);
    if (s != 0 && s == side) {
      ++run;
    } else {
      run = s != 0 ? 1 : 0;
      start = i;
    }
    side = s;
    if (length > 0 && run >= length) {
      p.in_run = true;
      p.reasons.push_back(std::to_string(run) + " consecutive judged points " +
                          (side > 0 ? "above" : "below") + " the centre line (points " +
                          std::to_string(start) + ".." + std::to_string(i) + ")");
    }
  }
}

void apply_trend_rule(std::vector<ControlChartPoint>& pts, int length) {
  int rising = 1, falling = 1;
  for (std::size_t i = 1; i < pts.size(); ++i) {
    const double d = pts[i].input.value - pts[i - 1].input.value;
    rising = d > 0 ? rising + 1 : 1;
    falling = d < 0 ? falling + 1 : 1;
    const int n = std::max(rising, falling);
    if (n >= length) {
      pts[i].in_trend = true;
      pts[i].reasons.push_back(std::to_string(n) + " values in a row steadily " +
                               (rising >= falling ? "increasing" : "decreasing") + " (points " +
                               std::to_string(i + 1 - n) + ".." + std::to_string(i) + ")");
    }
  }
}

}  // namespace

ControlChart build_control_chart(const std::vector<ControlChartInput>& inputs,
                                 const ControlChartOptions& options) {
  options.validate();
  ControlChart chart;
  chart.options = options;
  std::vector<double> values;
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    const ControlChartInput& in = inputs[i];
    const std::string w = "control chart point " + std::to_string(i) + " (" + in.label + ")";
    require(std::isfinite(in.value), w, "value is not finite");
    require(std::isfinite(in.expanded_uncertainty) && in.expanded_uncertainty >= 0, w,
            "U must be finite and >= 0");
    values.push_back(in.value);
  }

  const bool fixed = options.baseline_points > 0;
  const ControlLimits fixed_limits =
      fixed ? control_limits(
                  {values.begin(),
                   values.begin() + std::min<std::size_t>(values.size(), options.baseline_points)},
                  options)
            : ControlLimits{};
  ControlChartSummary& s = chart.summary;
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    ControlChartPoint p;
    p.input = inputs[i];
    // A fixed baseline applies only once it is complete.
    if (fixed) {
      if (static_cast<int>(values.size()) >= options.baseline_points) p.limits = fixed_limits;
    } else {
      p.limits = control_limits({values.begin(), values.begin() + i}, options);
    }
    p.judged = p.limits.defined;
    if (p.judged && (p.input.value > p.limits.upper || p.input.value < p.limits.lower)) {
      p.beyond_limits = true;
      p.reasons.push_back("value " + fmt(p.input.value) + " beyond the limits [" +
                          fmt(p.limits.lower) + ", " + fmt(p.limits.upper) + "] (centre " +
                          fmt(p.limits.centre) + ", σ " + fmt(p.limits.sigma) + ", " +
                          std::to_string(p.limits.baseline_count) + " baseline points)");
    }
    if (p.input.mpe_zone)
      p.exceeds_mpe =
          p.input.value < p.input.mpe_zone->lower || p.input.value > p.input.mpe_zone->upper;
    chart.points.push_back(std::move(p));
  }
  if (options.run_length > 0) apply_run_rule(chart.points, options.run_length);
  if (options.trend_length > 0) apply_trend_rule(chart.points, options.trend_length);

  s.points = static_cast<int>(chart.points.size());
  for (int i = 0; i < s.points; ++i) {
    const ControlChartPoint& p = chart.points[i];
    if (p.judged) ++s.points_judged;
    if (p.flagged()) {
      ++s.points_flagged;
      if (!s.first_flagged_index) s.first_flagged_index = i;
    }
    if (p.exceeds_mpe && !s.first_mpe_exceeded_index) s.first_mpe_exceeded_index = i;
  }
  s.latest_flagged = !chart.points.empty() && chart.points.back().flagged();
  s.chart_limits =
      fixed ? (static_cast<int>(values.size()) >= options.baseline_points ? fixed_limits
                                                                          : ControlLimits{})
            : control_limits(values, options);
  s.sigma_method = options.sigma_estimate == SigmaEstimate::kAverageMovingRange
                       ? "average moving range / d2, d2 = 1.128"
                       : "sample standard deviation (n - 1)";
  s.status = s.points_judged > 0 ? "ok" : "insufficient history";
  if (s.points_judged == 0)
    s.warnings.push_back(
        std::to_string(s.points) + " point(s): limits need at least " +
        std::to_string(options.minimum_baseline_points) + " baseline points" +
        (fixed ? " and the full baseline of " + std::to_string(options.baseline_points) : "") +
        "; no point was judged against limits");
  for (const ControlChartPoint& p : chart.points)
    if (p.judged && p.limits.sigma == 0.0) {
      s.warnings.push_back("σ = 0: all baseline values are equal, the limits have zero width");
      break;
    }
  return chart;
}

ControlChart build_control_chart(const std::vector<HistoryRecord>& history,
                                 const ControlChartOptions& options) {
  std::vector<ControlChartInput> inputs;
  for (const HistoryRecord& r : history)
    inputs.push_back({r.run_id, r.value_mm, r.expanded_uncertainty_mm, r.mpe_zone_mm});
  return build_control_chart(inputs, options);
}

namespace {

Json limits_json(const ControlLimits& l) {
  if (!l.defined) return Json{{"defined", false}, {"baseline_count", l.baseline_count}};
  return Json{{"defined", true},    {"baseline_count", l.baseline_count},
              {"centre", l.centre}, {"sigma", l.sigma},
              {"lower", l.lower},   {"upper", l.upper}};
}

Json optional_index(const std::optional<int>& i) { return i ? Json(*i) : Json(nullptr); }

}  // namespace

Json to_json(const ControlChart& chart) {
  const ControlChartOptions& o = chart.options;
  Json points = Json::array();
  for (const ControlChartPoint& p : chart.points) {
    Json mpe =
        p.input.mpe_zone ? Json{p.input.mpe_zone->lower, p.input.mpe_zone->upper} : Json(nullptr);
    points.push_back({{"label", p.input.label},
                      {"value", p.input.value},
                      {"U", p.input.expanded_uncertainty},
                      {"mpe_zone", mpe},
                      {"limits", limits_json(p.limits)},
                      {"judged", p.judged},
                      {"beyond_limits", p.beyond_limits},
                      {"in_run", p.in_run},
                      {"in_trend", p.in_trend},
                      {"flagged", p.flagged()},
                      {"exceeds_mpe", p.exceeds_mpe},
                      {"reasons", p.reasons}});
  }
  const ControlChartSummary& s = chart.summary;
  return Json{{"options",
               {{"baseline_points", o.baseline_points},
                {"minimum_baseline_points", o.minimum_baseline_points},
                {"sigma_estimate", to_string(o.sigma_estimate)},
                {"limit_sigmas", o.limit_sigmas},
                {"run_length", o.run_length},
                {"trend_length", o.trend_length}}},
              {"summary",
               {{"status", s.status},
                {"points", s.points},
                {"points_judged", s.points_judged},
                {"points_flagged", s.points_flagged},
                {"first_flagged_index", optional_index(s.first_flagged_index)},
                {"first_mpe_exceeded_index", optional_index(s.first_mpe_exceeded_index)},
                {"latest_flagged", s.latest_flagged},
                {"chart_limits", limits_json(s.chart_limits)},
                {"sigma_method", s.sigma_method},
                {"warnings", s.warnings}}},
              {"points", points}};
}

}  // namespace tracemet
