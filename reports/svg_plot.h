// Inline SVG figures for the HTML report, drawn by tracemet (no scripts, no fonts, no external
// references): an x/y plot with axes and "nice" ticks, horizontal bar charts, histograms.
// Every text that reaches the SVG goes through escape_xml().
//
// Units: whatever the caller plots; labels say which. Failure modes: none for finite data;
// non-finite values are skipped; an empty or zero-width range is widened so that nothing
// divides by zero.
#pragma once

#include <string>
#include <vector>

namespace tracemet::reports {

// &, <, >, " and ' as entities: safe in element text and in quoted attribute values.
[[nodiscard]] std::string escape_xml(const std::string& text);

// Number formatting for labels: `digits` significant digits, no exponent for |x| in [1e-3, 1e6).
[[nodiscard]] std::string format_number(double x, int digits = 4);

// Tick positions covering [lo, hi] with about `target` steps of 1, 2 or 5 × 10^n.
[[nodiscard]] std::vector<double> nice_ticks(double lo, double hi, int target = 6);

struct SvgSeries {
  enum class Kind { kPoints, kLine, kBand };
  Kind kind = Kind::kPoints;
  std::vector<double> x, y;  // kBand: x = [x0, x1], y = [y0, y1] (a shaded rectangle)
  std::string colour = "#555";
  std::string label;         // drawn next to the first point for lines, in the legend otherwise
  double width = 1.0;        // stroke width or point radius, px
  double opacity = 1.0;
};

struct SvgPlotOptions {
  int width_px = 760, height_px = 320;
  std::string title, x_label, y_label;
  std::string id;  // id attribute of the <svg> (for tests and links)
};

// An x/y plot of the series (points, polylines, shaded bands, vertical/horizontal lines are
// 2-point lines), axes with ticks and labels.
[[nodiscard]] std::string svg_plot(const std::vector<SvgSeries>& series,
                                   const SvgPlotOptions& options);

struct SvgBar {
  std::string label;
  double value = 0.0;      // bar length (e.g. a variance share in %)
  std::string annotation;  // printed after the bar
};

// Horizontal bars, in the order given (the caller sorts), on a common scale from 0.
[[nodiscard]] std::string svg_bar_chart(const std::vector<SvgBar>& bars, const std::string& unit,
                                        const SvgPlotOptions& options);

// A histogram of `counts` over [lower, upper] in equal bins, with vertical marker lines (e.g. the
// tolerance limits) labelled.
struct SvgMarker {
  double x = 0.0;
  std::string label, colour = "#b2182b";
};
[[nodiscard]] std::string svg_histogram(double lower, double upper,
                                        const std::vector<double>& counts,
                                        const std::vector<SvgMarker>& markers,
                                        const SvgPlotOptions& options);

// A vertical colour bar for an embedded image: `stops` colours ("#rrggbb") from the bottom
// (lo) to the top (hi), ticks labelled in `unit`.
[[nodiscard]] std::string svg_colour_bar(double lo, double hi, const std::vector<std::string>& stops,
                                         const std::string& unit, const SvgPlotOptions& options);

}  // namespace tracemet::reports
