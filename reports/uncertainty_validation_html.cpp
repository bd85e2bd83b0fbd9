#include "reports/uncertainty_validation_html.h"

#include <cstdio>
#include <sstream>

#include "reports/html_report.h"
#include "reports/svg_plot.h"

namespace tracemet::reports {

namespace {

std::string h(const std::string& s) { return escape_xml(s); }

std::string num(double x, int decimals = 3) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, x);
  return buf;
}

// "ok" in the pass colour, a flag in the fail colour (the report's verdict badges).
std::string flag_badge(const std::string& flag) {
  return "<span class=\"badge verdict-" + std::string(flag == "ok" ? "pass" : "fail") + "\">" +
         h(flag) + "</span>";
}

}  // namespace

std::string render_uncertainty_validation_html(const Json& r) {
  std::ostringstream s;
  const Json& plan = r.at("plan");
  const Json& overall = r.at("overall");
  const Json& options = r.at("options");
  s << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
    << "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src data:; "
    << "style-src 'unsafe-inline'\"><title>Uncertainty validation "
    << h(plan.at("id").get<std::string>()) << "</title><style>" << report_css()
    << "</style></head><body>";
  s << "<h1>Uncertainty validation</h1><p class=\"muted\">" << kUncertaintyValidationSchema
    << " — the numbers are in uncertainty_validation.json; this page shows them. Not a "
       "verification run: nothing was appended to a history.</p>";
  const std::size_t n_flagged = overall.at("flagged").size();
  s << "<section class=\"summary\"><div id=\"validation-overall\" data-flagged=\"" << n_flagged
    << "\"><span class=\"badge big verdict-" << (n_flagged ? "fail" : "pass") << "\">"
    << (n_flagged ? "flagged" : "ok") << "</span></div><table><tr><td>plan</td><td>"
    << h(plan.at("id").get<std::string>()) << "</td></tr><tr><td>repeats</td><td>"
    << r.at("repeats").get<long long>() << "</td></tr><tr><td>time (UTC)</td><td>"
    << h(r.at("run").at("time_utc").get<std::string>()) << "</td></tr><tr><td>software</td><td>"
    << "tracemet " << h(r.at("run").at("software").at("version").get<std::string>()) << " ("
    << h(r.at("run").at("software").at("git_commit").get<std::string>()) << ")</td></tr>"
    << "</table></section><p>" << h(overall.at("reason").get<std::string>()) << "</p>";
  if (n_flagged) {
    s << "<p id=\"flagged-checks\"><b>flagged:</b> ";
    for (std::size_t i = 0; i < n_flagged; ++i)
      s << (i ? ", " : "") << h(overall.at("flagged")[i].get<std::string>());
    s << "</p>";
  }
  s << "<p class=\"muted\">Coverage: the fraction of repeats with |error| ≤ U (for U at k = 2 "
       "of a normal error ≈ 0.95); flagged below "
    << num(options.at("coverage_min").get<double>()) << " (U too small) or above "
    << num(options.at("coverage_max").get<double>())
    << " (U too large). The 95 % interval is the binomial (Wilson) interval of the coverage "
       "itself. E_n = error / U. "
    << h(r.at("error_definition").get<std::string>()) << ". " << h(r.at("seeds").get<std::string>())
    << ".</p>";

  s << "<h2>Coverage</h2><table id=\"coverage-table\"><tr><th class=\"l\">check</th>"
    << "<th class=\"l\">quantity</th><th>n</th><th>coverage</th><th>95 % interval</th>"
    << "<th>k</th><th>mean U (µm)</th><th>E_n 5 %</th><th>E_n 50 %</th><th>E_n 95 %</th>"
    << "<th>E_n mean</th><th>E_n std</th><th class=\"l\">flag</th></tr>";
  for (const auto& c : r.at("checks")) {
    const std::string cid = c.at("check_id").get<std::string>();
    const Json& en = c.at("en");
    const Json& k = c.at("k");
    const double kmin = k.at("min").get<double>(), kmax = k.at("max").get<double>();
    s << "<tr id=\"coverage-row-" << h(id_safe(cid)) << "\"><td class=\"l\">" << h(cid)
      << "</td><td class=\"l\">" << h(c.at("quantity").get<std::string>()) << "</td><td>"
      << c.at("n").get<int>() << "</td><td>" << num(c.at("coverage").get<double>()) << "</td><td>["
      << num(c.at("coverage_interval_95")[0].get<double>()) << ", "
      << num(c.at("coverage_interval_95")[1].get<double>()) << "]</td><td>"
      << (kmin == kmax ? num(kmin, 2) : num(kmin, 2) + "–" + num(kmax, 2)) << "</td><td>"
      << num(1e3 * c.at("U_mean_mm").get<double>(), 4) << "</td><td>"
      << num(en.at("q05").get<double>()) << "</td><td>" << num(en.at("q50").get<double>())
      << "</td><td>" << num(en.at("q95").get<double>()) << "</td><td>"
      << num(en.at("mean").get<double>()) << "</td><td>" << num(en.at("std").get<double>())
      << "</td><td class=\"l\">" << flag_badge(c.at("flag").get<std::string>()) << "</td></tr>";
  }
  s << "</table>";

  s << "<h2>E_n histograms</h2><p class=\"muted\">E_n = error / U per repeat; the dashed lines "
       "at ±1 bound the covered repeats. Counts outside the plotted range are stated below "
       "each histogram.</p>";
  for (const auto& c : r.at("checks")) {
    const std::string cid = c.at("check_id").get<std::string>();
    const Json& hist = c.at("histogram");
    std::vector<double> counts;
    for (const auto& v : hist.at("counts")) counts.push_back(v.get<double>());
    SvgPlotOptions o;
    o.width_px = 560;
    o.height_px = 220;
    o.title = cid + " — " + c.at("quantity").get<std::string>();
    o.x_label = "E_n = error / U";
    o.y_label = "repeats";
    o.id = "histogram-" + id_safe(cid);
    s << "<figure>"
      << svg_histogram(hist.at("lower").get<double>(), hist.at("upper").get<double>(), counts,
                       {{-1.0, "−U"}, {1.0, "+U"}}, o)
      << "<figcaption>" << h(c.at("reason").get<std::string>()) << "; below the range "
      << hist.at("below").get<int>() << ", above it " << hist.at("above").get<int>()
      << ".</figcaption></figure>";
  }

  s << "<h2>Scans</h2><table id=\"validation-scans-table\"><tr><th class=\"l\">scan</th>"
    << "<th>plan seed</th><th>repeats</th><th class=\"l\">calibration</th><th class=\"l\">"
       "fault</th><th class=\"l\">artefact</th></tr>";
  for (const auto& sc : r.at("scans")) {
    s << "<tr><td class=\"l\">" << h(sc.at("id").get<std::string>()) << "</td><td>"
      << sc.at("plan_seed").get<unsigned long long>() << "</td><td>" << sc.at("repeats").size()
      << "</td><td class=\"l\">"
      << h(sc.at("calibration_source").is_string() ? sc.at("calibration_source").get<std::string>()
                                                   : "")
      << "</td><td class=\"l\">"
      << (sc.at("fault").is_null() ? std::string("—") : h(sc.at("fault").dump()))
      << "</td><td class=\"l\">" << h(sc.at("artefact").get<std::string>()) << ": "
      << h(sc.at("artefact_draw").at("reason").get<std::string>()) << "</td></tr>";
  }
  for (const auto& sk : r.at("skipped_scans"))
    s << "<tr><td class=\"l\">" << h(sk.at("scan").get<std::string>())
      << "</td><td colspan=\"5\" class=\"l\">skipped: " << h(sk.at("reason").get<std::string>())
      << "</td></tr>";
  s << "</table><h2>Plan</h2><p>" << h(plan.at("file").get<std::string>()) << " (SHA-256 "
    << h(plan.at("sha256").get<std::string>()) << ").</p></body></html>\n";
  return s.str();
}

}  // namespace tracemet::reports
