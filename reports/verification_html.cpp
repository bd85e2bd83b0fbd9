#include "reports/verification_html.h"

#include <cstdio>
#include <sstream>

#include "reports/html_report.h"
#include "reports/svg_plot.h"

namespace tracemet::reports {

namespace {

constexpr double kUmPerMm = 1e3;
// Colours of the chart elements (colour-blind safe pairs from the report's palette).
constexpr const char* kValueColour = "#2166ac";
constexpr const char* kFlagColour = "#b2182b";
constexpr const char* kMpeColour = "#d6604d";
constexpr const char* kLimitColour = "#777";

std::string h(const std::string& s) { return escape_xml(s); }

std::string um(double mm, int decimals = 3) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, kUmPerMm * mm);
  return buf;
}

std::string badge(const std::string& v) {
  return "<span class=\"badge verdict-" + h(v) + "\">" + h(v) + "</span>";
}

SvgSeries line(double x0, double x1, double y0, double y1, const std::string& colour,
               const std::string& label, double width) {
  SvgSeries s;
  s.kind = SvgSeries::Kind::kLine;
  s.x = {x0, x1};
  s.y = {y0, y1};
  s.colour = colour;
  s.label = label;
  s.width = width;
  return s;
}

}  // namespace

std::string control_chart_svg(const Json& chart, const std::string& title, const std::string& id) {
  const Json& points = chart.at("points");
  const double n = static_cast<double>(points.size());
  const double x0 = 0.5, x1 = std::max(1.5, n + 0.5);  // point i at x = i + 1
  std::vector<SvgSeries> series;
  // MPE limits: the zone of the newest point (the plan's MPE today).
  if (!points.empty() && points.back().at("mpe_zone").is_array()) {
    const Json& z = points.back().at("mpe_zone");
    series.push_back(line(x0, x1, kUmPerMm * z[0].get<double>(), kUmPerMm * z[0].get<double>(),
                          kMpeColour, "MPE", 1.5));
    series.push_back(line(x0, x1, kUmPerMm * z[1].get<double>(), kUmPerMm * z[1].get<double>(),
                          kMpeColour, "MPE", 1.5));
  }
  const Json& limits = chart.at("summary").at("chart_limits");
  if (limits.at("defined").get<bool>()) {
    const double c = kUmPerMm * limits.at("centre").get<double>();
    series.push_back(line(x0, x1, c, c, kLimitColour, "CL", 1.0));
    for (const char* key : {"lower", "upper"}) {
      const double y = kUmPerMm * limits.at(key).get<double>();
      SvgSeries l = line(x0, x1, y, y, kLimitColour, key == std::string("lower") ? "LCL" : "UCL", 1.0);
      l.opacity = 0.7;
      series.push_back(l);
    }
  }
  SvgSeries values, flagged;
  values.colour = kValueColour;
  values.width = 3.0;
  flagged.colour = kFlagColour;
  flagged.width = 5.0;
  SvgSeries trace;
  trace.kind = SvgSeries::Kind::kLine;
  trace.colour = kValueColour;
  trace.opacity = 0.5;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Json& p = points[i];
    const double x = static_cast<double>(i + 1);
    const double v = kUmPerMm * p.at("value").get<double>(), U = kUmPerMm * p.at("U").get<double>();
    series.push_back(line(x, x, v - U, v + U, kValueColour, "", 1.0));  // U error bar
    trace.x.push_back(x);
    trace.y.push_back(v);
    (p.at("flagged").get<bool>() || p.at("exceeds_mpe").get<bool>() ? flagged : values)
        .x.push_back(x);
    (p.at("flagged").get<bool>() || p.at("exceeds_mpe").get<bool>() ? flagged : values)
        .y.push_back(v);
  }
  series.push_back(trace);
  series.push_back(values);
  series.push_back(flagged);
  SvgPlotOptions o;
  o.width_px = 760;
  o.height_px = 260;
  o.title = title;
  o.x_label = "run (oldest first)";
  o.y_label = "value (µm)";
  o.id = id;
  return svg_plot(series, o);
}

std::string render_verification_html(const Json& r) {
  std::ostringstream s;
  const Json& plan = r.at("plan");
  const Json& run = r.at("run");
  const Json& overall = r.at("overall");
  const std::string verdict = overall.at("verdict").get<std::string>();
  s << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
    << "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src data:; "
    << "style-src 'unsafe-inline'\"><title>Verification " << h(plan.at("id").get<std::string>())
    << "</title><style>" << report_css() << "</style></head><body>";
  s << "<h1>Verification report</h1><p class=\"muted\">" << kVerificationSchema
    << " — the numbers are in verification.json; this page shows them.</p>";
  s << "<section class=\"summary\" id=\"summary\"><div id=\"overall-verdict\" data-verdict=\""
    << h(verdict) << "\"><span class=\"badge big verdict-" << h(verdict) << "\">" << h(verdict)
    << "</span></div><table><tr><td>plan</td><td>" << h(plan.at("id").get<std::string>())
    << "</td></tr><tr><td>run</td><td>" << h(run.at("run_id").get<std::string>())
    << "</td></tr><tr><td>time (UTC)</td><td>" << h(run.at("time_utc").get<std::string>())
    << "</td></tr><tr><td>software</td><td>tracemet "
    << h(run.at("software").at("version").get<std::string>()) << " ("
    << h(run.at("software").at("git_commit").get<std::string>()) << ")</td></tr>"
    << "<tr><td>history</td><td>" << h(r.at("history").at("file").get<std::string>())
    << "</td></tr></table></section>";
  s << "<p>" << h(overall.at("reason").get<std::string>()) << "</p>";
  if (!plan.at("description").get<std::string>().empty())
    s << "<p class=\"muted\">" << h(plan.at("description").get<std::string>()) << "</p>";
  for (const char* key : {"failed", "inconclusive"}) {
    if (overall.at(key).empty()) continue;
    s << "<p id=\"" << key << "-checks\"><b>" << key << ":</b> ";
    bool first = true;
    for (const auto& c : overall.at(key)) {
      s << (first ? "" : ", ") << h(c.get<std::string>());
      first = false;
    }
    s << "</p>";
  }

  s << "<h2>Checks</h2><table id=\"checks-table\"><tr><th class=\"l\">check</th>"
    << "<th class=\"l\">quantity</th><th class=\"l\">scan</th><th>value (µm)</th>"
    << "<th>U (µm)</th><th>k</th><th>MPE zone (µm)</th><th class=\"l\">rule</th>"
    << "<th class=\"l\">verdict</th><th class=\"l\">reason</th></tr>";
  for (const auto& c : r.at("checks")) {
    const std::string cid = c.at("check_id").get<std::string>();
    const Json& z = c.at("mpe_zone_mm");
    char k[32];
    std::snprintf(k, sizeof k, "%.2f", c.at("k").get<double>());
    s << "<tr id=\"check-row-" << h(id_safe(cid)) << "\"><td class=\"l\">" << h(cid)
      << "</td><td class=\"l\">" << h(c.at("quantity").get<std::string>()) << "</td><td class=\"l\">"
      << h(c.at("scan").get<std::string>()) << "</td><td>" << um(c.at("value_mm").get<double>())
      << "</td><td>" << um(c.at("U_mm").get<double>()) << "</td><td>" << k << "</td><td>["
      << um(z[0].get<double>()) << ", " << um(z[1].get<double>()) << "]</td><td class=\"l\">"
      << h(c.at("rule").get<std::string>()) << "</td><td class=\"l\">"
      << badge(c.at("verdict").get<std::string>()) << "</td><td class=\"l\">"
      << h(c.at("reason").get<std::string>()) << "</td></tr>";
  }
  s << "</table>";

  s << "<h2>Control charts</h2><p class=\"muted\">Each check's history in this database for "
       "this plan, this run last: values with U as error bars, the MPE limits, centre line "
       "(CL) and control limits (LCL, UCL). Red points are flagged by a drift rule or lie "
       "outside the MPE.</p>";
  for (const auto& c : r.at("checks")) {
    const std::string cid = c.at("check_id").get<std::string>();
    const Json& chart = c.at("control_chart");
    s << "<figure>"
      << control_chart_svg(chart, cid + " — " + c.at("quantity").get<std::string>(),
                           "chart-" + id_safe(cid))
      << "<figcaption id=\"chart-reasons-" << h(id_safe(cid)) << "\">";
    const Json& sum = chart.at("summary");
    s << h(sum.at("status").get<std::string>()) << ", " << sum.at("points").get<int>()
      << " points, " << sum.at("points_flagged").get<int>() << " flagged (σ: "
      << h(sum.at("sigma_method").get<std::string>()) << ").";
    std::ostringstream reasons;
    const Json& points = chart.at("points");
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Json& p = points[i];
      for (const auto& why : p.at("reasons"))
        reasons << "<li>run " << (i + 1) << " (" << h(p.at("label").get<std::string>())
                << "): " << h(why.get<std::string>()) << "</li>";
      if (p.at("exceeds_mpe").get<bool>())
        reasons << "<li>run " << (i + 1) << " (" << h(p.at("label").get<std::string>())
                << "): the value lies outside the MPE</li>";
    }
    for (const auto& w : sum.at("warnings")) reasons << "<li>" << h(w.get<std::string>()) << "</li>";
    if (!reasons.str().empty()) s << "<ul class=\"warn\">" << reasons.str() << "</ul>";
    s << "</figcaption></figure>";
  }

  s << "<h2>Scans</h2><table id=\"scans-table\"><tr><th class=\"l\">scan</th><th class=\"l\">"
       "type</th><th class=\"l\">scan id</th><th class=\"l\">calibration</th><th class=\"l\">"
       "fault</th><th class=\"l\">evaluation / report</th></tr>";
  for (const auto& sc : r.at("scans")) {
    s << "<tr><td class=\"l\">" << h(sc.at("id").get<std::string>()) << "</td><td class=\"l\">"
      << h(sc.at("type").get<std::string>()) << "</td><td class=\"hash\">"
      << h(sc.at("scan_id").get<std::string>()) << "</td><td class=\"l\">"
      << h(sc.at("calibration").at("file").get<std::string>()) << " ("
      << h(sc.at("calibration").at("source").get<std::string>()) << ")</td><td class=\"l\">"
      << (sc.at("fault").is_null() ? std::string("—") : h(sc.at("fault").dump()))
      << "</td><td class=\"l\">"
      << h(sc.at("report").is_null() ? sc.at("evaluation").get<std::string>()
                                     : sc.at("report").get<std::string>())
      << "</td></tr>";
  }
  s << "</table><h2>Plan</h2><p>" << h(plan.at("file").get<std::string>()) << " (SHA-256 "
    << h(plan.at("sha256").get<std::string>()) << "), default decision rule "
    << h(plan.at("decision_rule").get<std::string>()) << ".</p></body></html>\n";
  return s.str();
}

}  // namespace tracemet::reports
