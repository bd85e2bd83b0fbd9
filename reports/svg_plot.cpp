#include "reports/svg_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

namespace tracemet::reports {

std::string escape_xml(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string format_number(double x, int digits) {
  if (!std::isfinite(x)) return "—";
  if (x == 0.0) return "0";
  char buf[64];
  const double a = std::abs(x);
  if (a >= 1e-3 && a < 1e6) {
    // Significant digits without an exponent.
    const int before = static_cast<int>(std::floor(std::log10(a))) + 1;
    const int decimals = std::max(0, digits - before);
    std::snprintf(buf, sizeof buf, "%.*f", decimals, x);
  } else {
    std::snprintf(buf, sizeof buf, "%.*g", digits, x);
  }
  return buf;
}

std::vector<double> nice_ticks(double lo, double hi, int target) {
  if (!(hi > lo)) {
    const double pad = std::max(std::abs(lo) * 0.1, 1e-12);
    lo -= pad;
    hi += pad;
  }
  const double raw = (hi - lo) / std::max(target, 1);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (const double m : {1.0, 2.0, 5.0, 10.0})
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  // A step below the resolution of lo (a range of a few ulps) would never advance: the ends only.
  if (!(step > 1e-12 * std::max(std::abs(lo), std::abs(hi))) || !std::isfinite(step))
    return {lo, hi};
  std::vector<double> ticks;
  const double first = std::ceil(lo / step), last = std::floor(hi / step + 1e-9);
  for (double n = first; n <= last && ticks.size() < 1000; n += 1.0) {
    const double t = n * step;
    ticks.push_back(std::abs(t) < 1e-12 * step ? 0.0 : t);
  }
  return ticks;
}

namespace {

std::string px(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}

struct Frame {
  double left = 70, right = 20, top = 30, bottom = 48;
  double width = 0, height = 0;
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  [[nodiscard]] double sx(double x) const {
    return left + (x - x0) / (x1 - x0) * (width - left - right);
  }
  [[nodiscard]] double sy(double y) const {
    return height - bottom - (y - y0) / (y1 - y0) * (height - top - bottom);
  }
};

void widen(double* lo, double* hi) {
  if (!std::isfinite(*lo) || !std::isfinite(*hi)) {
    *lo = 0.0;
    *hi = 1.0;
  }
  if (!(*hi > *lo)) {
    const double pad = std::max(std::abs(*lo) * 0.05, 1e-9);
    *lo -= pad;
    *hi += pad;
  }
}

std::string open_svg(const SvgPlotOptions& o) {
  std::ostringstream s;
  s << "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"figure\"";
  if (!o.id.empty()) s << " id=\"" << escape_xml(o.id) << "\"";
  s << " width=\"" << o.width_px << "\" height=\"" << o.height_px << "\" viewBox=\"0 0 "
    << o.width_px << " " << o.height_px << "\" role=\"img\" aria-label=\"" << escape_xml(o.title)
    << "\">";
  if (!o.title.empty())
    s << "<title>" << escape_xml(o.title) << "</title><text x=\"8\" y=\"18\" class=\"svg-title\">"
      << escape_xml(o.title) << "</text>";
  return s.str();
}

void axes(std::ostringstream& s, const Frame& f, const SvgPlotOptions& o) {
  const double xa = f.sx(f.x0), xb = f.sx(f.x1), ya = f.sy(f.y0), yb = f.sy(f.y1);
  s << "<rect x=\"" << px(xa) << "\" y=\"" << px(yb) << "\" width=\"" << px(xb - xa)
    << "\" height=\"" << px(ya - yb) << "\" fill=\"none\" stroke=\"#888\"/>";
  for (const double t : nice_ticks(f.x0, f.x1, 7)) {
    if (t < f.x0 || t > f.x1) continue;
    s << "<line x1=\"" << px(f.sx(t)) << "\" y1=\"" << px(ya) << "\" x2=\"" << px(f.sx(t))
      << "\" y2=\"" << px(ya + 4) << "\" stroke=\"#888\"/><text x=\"" << px(f.sx(t)) << "\" y=\""
      << px(ya + 16) << "\" text-anchor=\"middle\" class=\"svg-tick\">" << format_number(t)
      << "</text>";
  }
  for (const double t : nice_ticks(f.y0, f.y1, 5)) {
    if (t < f.y0 || t > f.y1) continue;
    s << "<line x1=\"" << px(xa - 4) << "\" y1=\"" << px(f.sy(t)) << "\" x2=\"" << px(xb)
      << "\" y2=\"" << px(f.sy(t)) << "\" stroke=\"#ddd\"/><text x=\"" << px(xa - 6) << "\" y=\""
      << px(f.sy(t) + 4) << "\" text-anchor=\"end\" class=\"svg-tick\">" << format_number(t)
      << "</text>";
  }
  if (!o.x_label.empty())
    s << "<text x=\"" << px(0.5 * (xa + xb)) << "\" y=\"" << px(f.height - 8)
      << "\" text-anchor=\"middle\" class=\"svg-label\">" << escape_xml(o.x_label) << "</text>";
  if (!o.y_label.empty())
    s << "<text x=\"14\" y=\"" << px(0.5 * (ya + yb)) << "\" text-anchor=\"middle\" "
      << "transform=\"rotate(-90 14 " << px(0.5 * (ya + yb)) << ")\" class=\"svg-label\">"
      << escape_xml(o.y_label) << "</text>";
}

}  // namespace

std::string svg_plot(const std::vector<SvgSeries>& series, const SvgPlotOptions& o) {
  Frame f;
  f.width = o.width_px;
  f.height = o.height_px;
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const auto& sr : series)
    for (std::size_t i = 0; i < sr.x.size() && i < sr.y.size(); ++i) {
      if (!std::isfinite(sr.x[i]) || !std::isfinite(sr.y[i])) continue;
      x0 = std::min(x0, sr.x[i]);
      x1 = std::max(x1, sr.x[i]);
      y0 = std::min(y0, sr.y[i]);
      y1 = std::max(y1, sr.y[i]);
    }
  widen(&x0, &x1);
  widen(&y0, &y1);
  const double ypad = 0.06 * (y1 - y0);
  f.x0 = x0;
  f.x1 = x1;
  f.y0 = y0 - ypad;
  f.y1 = y1 + ypad;
  std::ostringstream s;
  s << open_svg(o);
  axes(s, f, o);
  // Bands first (behind), then lines, then points.
  for (const auto& sr : series) {
    if (sr.kind != SvgSeries::Kind::kBand || sr.x.size() < 2 || sr.y.size() < 2) continue;
    const double xa = f.sx(std::min(sr.x[0], sr.x[1])), xb = f.sx(std::max(sr.x[0], sr.x[1]));
    const double ya = f.sy(std::max(sr.y[0], sr.y[1])), yb = f.sy(std::min(sr.y[0], sr.y[1]));
    s << "<rect x=\"" << px(xa) << "\" y=\"" << px(ya) << "\" width=\"" << px(xb - xa)
      << "\" height=\"" << px(yb - ya) << "\" fill=\"" << escape_xml(sr.colour)
      << "\" fill-opacity=\"" << sr.opacity << "\"><title>" << escape_xml(sr.label)
      << "</title></rect>";
  }
  for (const auto& sr : series) {
    if (sr.kind != SvgSeries::Kind::kLine) continue;
    s << "<polyline fill=\"none\" stroke=\"" << escape_xml(sr.colour) << "\" stroke-width=\""
      << sr.width << "\" stroke-opacity=\"" << sr.opacity << "\" points=\"";
    for (std::size_t i = 0; i < sr.x.size() && i < sr.y.size(); ++i)
      if (std::isfinite(sr.x[i]) && std::isfinite(sr.y[i]))
        s << px(f.sx(sr.x[i])) << "," << px(f.sy(sr.y[i])) << " ";
    s << "\"><title>" << escape_xml(sr.label) << "</title></polyline>";
    if (!sr.label.empty() && !sr.x.empty() && !sr.y.empty())
      s << "<text x=\"" << px(f.sx(sr.x[0]) + 2) << "\" y=\"" << px(f.sy(sr.y[0]) - 4)
        << "\" class=\"svg-tick\">" << escape_xml(sr.label) << "</text>";
  }
  for (const auto& sr : series) {
    if (sr.kind != SvgSeries::Kind::kPoints) continue;
    s << "<g fill=\"" << escape_xml(sr.colour) << "\" fill-opacity=\"" << sr.opacity << "\">";
    for (std::size_t i = 0; i < sr.x.size() && i < sr.y.size(); ++i)
      if (std::isfinite(sr.x[i]) && std::isfinite(sr.y[i]))
        s << "<circle cx=\"" << px(f.sx(sr.x[i])) << "\" cy=\"" << px(f.sy(sr.y[i])) << "\" r=\""
          << sr.width << "\"/>";
    s << "</g>";
  }
  s << "</svg>";
  return s.str();
}

std::string svg_bar_chart(const std::vector<SvgBar>& bars, const std::string& unit,
                          const SvgPlotOptions& o) {
  const double row = 20.0, label_w = 220.0, top = o.title.empty() ? 8.0 : 28.0;
  const int height = static_cast<int>(top + row * static_cast<double>(bars.size()) + 28.0);
  SvgPlotOptions oo = o;
  oo.height_px = height;
  double vmax = 0.0;
  for (const auto& b : bars)
    if (std::isfinite(b.value)) vmax = std::max(vmax, b.value);
  if (!(vmax > 0.0)) vmax = 1.0;
  const double bar_w = o.width_px - label_w - 150.0;
  std::ostringstream s;
  s << open_svg(oo);
  for (std::size_t i = 0; i < bars.size(); ++i) {
    const double y = top + row * static_cast<double>(i);
    const double w = std::isfinite(bars[i].value) ? std::max(0.0, bars[i].value) / vmax * bar_w : 0;
    s << "<text x=\"" << px(label_w - 6) << "\" y=\"" << px(y + 14)
      << "\" text-anchor=\"end\" class=\"svg-tick\">" << escape_xml(bars[i].label)
      << "</text><rect x=\"" << px(label_w) << "\" y=\"" << px(y + 3) << "\" width=\"" << px(w)
      << "\" height=\"" << px(row - 6) << "\" fill=\"#4393c3\"><title>"
      << escape_xml(bars[i].label + ": " + format_number(bars[i].value) + " " + unit)
      << "</title></rect><text x=\"" << px(label_w + w + 6) << "\" y=\"" << px(y + 14)
      << "\" class=\"svg-tick\">" << escape_xml(bars[i].annotation) << "</text>";
  }
  const double ya = top + row * static_cast<double>(bars.size()) + 4;
  s << "<line x1=\"" << px(label_w) << "\" y1=\"" << px(ya) << "\" x2=\"" << px(label_w + bar_w)
    << "\" y2=\"" << px(ya) << "\" stroke=\"#888\"/><text x=\"" << px(label_w + bar_w) << "\" y=\""
    << px(ya + 16) << "\" text-anchor=\"end\" class=\"svg-tick\">" << format_number(vmax, 3) << " "
    << escape_xml(unit) << "</text></svg>";
  return s.str();
}

std::string svg_histogram(double lower, double upper, const std::vector<double>& counts,
                          const std::vector<SvgMarker>& markers, const SvgPlotOptions& o) {
  Frame f;
  f.width = o.width_px;
  f.height = o.height_px;
  double x0 = lower, x1 = upper;
  for (const auto& m : markers)
    if (std::isfinite(m.x)) {
      x0 = std::min(x0, m.x);
      x1 = std::max(x1, m.x);
    }
  widen(&x0, &x1);
  const double pad = 0.03 * (x1 - x0);
  f.x0 = x0 - pad;
  f.x1 = x1 + pad;
  double cmax = 0.0;
  for (const double c : counts) cmax = std::max(cmax, c);
  f.y0 = 0.0;
  f.y1 = cmax > 0.0 ? 1.08 * cmax : 1.0;
  std::ostringstream s;
  s << open_svg(o);
  axes(s, f, o);
  const double bin = counts.empty() ? 0.0 : (upper - lower) / static_cast<double>(counts.size());
  for (std::size_t i = 0; i < counts.size(); ++i) {
    const double a = lower + bin * static_cast<double>(i), b = a + bin;
    s << "<rect x=\"" << px(f.sx(a)) << "\" y=\"" << px(f.sy(counts[i])) << "\" width=\""
      << px(std::max(0.5, f.sx(b) - f.sx(a) - 0.5)) << "\" height=\""
      << px(f.sy(0.0) - f.sy(counts[i])) << "\" fill=\"#92c5de\"/>";
  }
  for (const auto& m : markers) {
    if (!std::isfinite(m.x)) continue;
    s << "<line x1=\"" << px(f.sx(m.x)) << "\" y1=\"" << px(f.sy(f.y1)) << "\" x2=\""
      << px(f.sx(m.x)) << "\" y2=\"" << px(f.sy(0.0)) << "\" stroke=\"" << escape_xml(m.colour)
      << "\" stroke-width=\"1.5\" stroke-dasharray=\"5 3\"/><text x=\"" << px(f.sx(m.x) + 3)
      << "\" y=\"" << px(f.sy(f.y1) + 12) << "\" class=\"svg-tick\" fill=\"" << escape_xml(m.colour)
      << "\">" << escape_xml(m.label) << "</text>";
  }
  s << "</svg>";
  return s.str();
}

std::string svg_colour_bar(double lo, double hi, const std::vector<std::string>& stops,
                           const std::string& unit, const SvgPlotOptions& o) {
  widen(&lo, &hi);
  const double top = 12, bottom = o.height_px - 24.0, x = 8, w = 18;
  std::ostringstream s;
  const std::string gid = (o.id.empty() ? std::string("cbar") : o.id) + "-gradient";
  s << open_svg(SvgPlotOptions{o.width_px, o.height_px, "", "", "", o.id});
  s << "<defs><linearGradient id=\"" << escape_xml(gid) << "\" x1=\"0\" y1=\"1\" x2=\"0\" y2=\"0\">";
  for (std::size_t i = 0; i < stops.size(); ++i)
    s << "<stop offset=\""
      << format_number(stops.size() > 1 ? static_cast<double>(i) / (stops.size() - 1) : 0.0)
      << "\" stop-color=\"" << escape_xml(stops[i]) << "\"/>";
  s << "</linearGradient></defs><rect x=\"" << px(x) << "\" y=\"" << px(top) << "\" width=\""
    << px(w) << "\" height=\"" << px(bottom - top) << "\" fill=\"url(#" << escape_xml(gid)
    << ")\" stroke=\"#888\"/>";
  for (const double t : nice_ticks(lo, hi, 6)) {
    if (t < lo || t > hi) continue;
    const double y = bottom - (t - lo) / (hi - lo) * (bottom - top);
    s << "<line x1=\"" << px(x + w) << "\" y1=\"" << px(y) << "\" x2=\"" << px(x + w + 4)
      << "\" y2=\"" << px(y) << "\" stroke=\"#888\"/><text x=\"" << px(x + w + 6) << "\" y=\""
      << px(y + 4) << "\" class=\"svg-tick\">" << format_number(t) << "</text>";
  }
  s << "<text x=\"" << px(x) << "\" y=\"" << px(o.height_px - 6.0) << "\" class=\"svg-tick\">"
    << escape_xml(unit) << "</text></svg>";
  return s.str();
}

}  // namespace tracemet::reports
