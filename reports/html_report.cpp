#include "reports/html_report.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "reports/svg_plot.h"

namespace tracemet::reports {

std::string base64(const std::string& bytes) {
  static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = (static_cast<unsigned char>(bytes[i]) << 16) |
                       (static_cast<unsigned char>(bytes[i + 1]) << 8) |
                       static_cast<unsigned char>(bytes[i + 2]);
    out += table[(v >> 18) & 63];
    out += table[(v >> 12) & 63];
    out += table[(v >> 6) & 63];
    out += table[v & 63];
  }
  if (i < bytes.size()) {
    unsigned v = static_cast<unsigned char>(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= static_cast<unsigned char>(bytes[i + 1]) << 8;
    out += table[(v >> 18) & 63];
    out += table[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? table[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

namespace {

std::string h(const std::string& s) { return escape_xml(s); }

// Any JSON value as HTML-escaped text (strings, numbers, null as "—", objects as JSON).
std::string text(const Json& j) {
  if (j.is_string()) return h(j.get<std::string>());
  if (j.is_null()) return "—";
  if (j.is_boolean()) return j.get<bool>() ? "yes" : "no";
  if (j.is_number_unsigned()) return std::to_string(j.get<unsigned long long>());
  if (j.is_number_integer()) return std::to_string(j.get<long long>());
  if (j.is_number()) {
    const double x = j.get<double>();
    if (x == std::round(x) && std::abs(x) < 1e15) return std::to_string(static_cast<long long>(x));
    return format_number(x, 6);
  }
  return h(j.dump());
}

// mm → µm with a fixed number of decimals.
std::string um(const Json& mm, int decimals = 3) {
  if (!mm.is_number()) return "—";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, 1e3 * mm.get<double>());
  return buf;
}

std::string fixed(const Json& x, int decimals) {
  if (!x.is_number()) return "—";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, x.get<double>());
  return buf;
}

std::string dof_text(const Json& dof) { return dof.is_null() ? "∞" : fixed(dof, 1); }

std::string verdict_badge(const std::string& v) {
  const std::string label = v == "not_evaluated" ? "not evaluated" : v;
  return "<span class=\"badge verdict-" + h(v) + "\">" + h(label) + "</span>";
}

const char* kStyle = R"CSS(
body { font-family: sans-serif; font-size: 10.5pt; color: #222; margin: 24px auto; max-width: 1000px; }
h1 { font-size: 18pt; margin: 0 0 4px 0; } h2 { font-size: 13pt; border-bottom: 1px solid #ccc; margin-top: 26px; }
h3 { font-size: 11pt; margin: 16px 0 6px 0; }
table { border-collapse: collapse; margin: 6px 0 12px 0; }
th, td { border: 1px solid #ccc; padding: 3px 7px; text-align: right; vertical-align: top; }
th { background: #f3f3f3; } td.l, th.l { text-align: left; }
td.hash { font-family: monospace; font-size: 8.5pt; text-align: left; word-break: break-all; }
.summary { display: flex; gap: 24px; align-items: center; border: 1px solid #ccc; padding: 12px; }
.summary table { margin: 0; } .summary td { border: none; text-align: left; padding: 1px 8px 1px 0; }
.badge { display: inline-block; padding: 2px 10px; border-radius: 4px; font-weight: bold; text-transform: uppercase; }
.big { font-size: 20pt; padding: 10px 22px; }
.verdict-pass { background: #d9f0d3; color: #1b7837; } .verdict-fail { background: #f4cccc; color: #b2182b; }
.verdict-inconclusive { background: #fff2cc; color: #8a6d00; } .verdict-not_evaluated { background: #eee; color: #555; }
.svg-title { font-size: 12px; font-weight: bold; fill: #333; } .svg-tick { font-size: 10px; fill: #444; }
.svg-label { font-size: 11px; fill: #333; }
.maprow { display: flex; align-items: flex-start; gap: 8px; } img.map { max-width: 860px; border: 1px solid #ccc; }
.warn li { margin-bottom: 3px; } .muted { color: #666; } pre { white-space: pre-wrap; font-size: 9pt; }
figure { margin: 10px 0; page-break-inside: avoid; } figcaption { font-size: 9pt; color: #555; }
@page { size: A4; margin: 14mm; }
@media print { body { margin: 0; max-width: none; font-size: 9.5pt; } h2 { page-break-after: avoid; }
  table, .budget { page-break-inside: avoid; } details { display: block; } details > summary { list-style: none; }
  img.map { max-width: 100%; } svg.figure { max-width: 100%; height: auto; } }
)CSS";

void summary_block(std::ostringstream& s, const Json& r) {
  const Json& id = r["identification"];
  const Json& sw = r["provenance"]["software"];
  const std::string overall = r["verdicts"]["overall"]["verdict"].get<std::string>();
  s << "<section class=\"summary\" id=\"summary\"><div id=\"overall-verdict\" "
    << "data-verdict=\"" << h(overall) << "\">"
    << "<span class=\"badge big verdict-" << h(overall) << "\">"
    << h(overall == "not_evaluated" ? "not evaluated" : overall) << "</span></div><table>"
    << "<tr><td>Part</td><td><b id=\"part-id\">" << text(id["part_id"]) << "</b></td></tr>"
    << "<tr><td>Artefact</td><td>" << text(id["artefact_id"]) << "</td></tr>"
    << "<tr><td>Scan id</td><td class=\"hash\">" << text(id["scan_id"]) << "</td></tr>"
    << "<tr><td>Operator</td><td id=\"operator\">" << text(id["operator"]) << "</td></tr>"
    << "<tr><td>Station</td><td>" << text(id["station"]) << "</td></tr>"
    << "<tr><td>Report time (UTC)</td><td>" << text(id["report_time_utc"]) << "</td></tr>"
    << "<tr><td>Software</td><td>tracemet " << text(sw["version"]) << ", commit "
    << text(sw["git_commit"]) << (sw["git_dirty"].get<bool>() ? " (modified)" : "")
    << "</td></tr><tr><td>Verdict</td><td>" << h(r["verdicts"]["overall"]["reason"].get<std::string>())
    << "</td></tr></table></section>";
  if (!id["notes"].get<std::string>().empty())
    s << "<p><b>Notes:</b> <span id=\"notes\">" << h(id["notes"].get<std::string>()) << "</span></p>";
}

void steps_section(std::ostringstream& s, const Json& st, const ReportFigures& f) {
  s << "<h3>Step heights</h3><p>Artefact " << text(st["artefact_id"]) << ", certificate "
    << text(st["certificate_number"]) << ", reference level " << text(st["reference_level"])
    << ". MPE " << (st["mpe_mm"].is_null() ? "not given" : um(st["mpe_mm"]) + " µm")
    << ", decision rule " << text(st["decision_rule"]) << ". Values in µm; U at the stated "
    << "coverage probability with k from ν<sub>eff</sub>.</p>";
  s << "<table id=\"steps-table\"><tr><th class=\"l\">step</th><th>certified</th><th>U cert</th>"
    << "<th>measured H</th><th>u(H)</th><th>U(H)</th><th>error E</th><th>U(E)</th><th>k</th>"
    << "<th>ν<sub>eff</sub></th><th>E<sub>n</sub></th><th class=\"l\">verdict</th></tr>";
  for (const auto& step : st["steps"]) {
    const std::string name = step["name"].get<std::string>();
    s << "<tr id=\"step-row-" << h(id_safe(name)) << "\" class=\"step-row\"><td class=\"l\">"
      << h(name) << "</td><td>" << um(step["certified"]["value"]) << "</td><td>"
      << um(step["certified"]["U"]) << "</td><td>" << um(step["height"]["value"]) << "</td><td>"
      << um(step["height"]["u"]) << "</td><td>" << um(step["height"]["U"]) << "</td><td>"
      << um(step["error"]["value"]) << "</td><td>" << um(step["error"]["U"]) << "</td><td>"
      << fixed(step["error"]["k"], 2) << "</td><td>" << dof_text(step["error"]["dof"]) << "</td><td>"
      << fixed(step["en"], 2) << "</td><td class=\"l\">" << verdict_badge(step["verdict"]) << "</td></tr>";
  }
  s << "</table>";
  const Json& lin = st["linearity"];
  if (lin.value("computed", false))
    s << "<p>Linearity (seed 003 eq 21): <b>" << fixed(lin["linearity_percent"], 4)
      << " %</b> of the full scale " << um(lin["full_scale_mm"]) << " µm (largest deviation "
      << um(lin["max_deviation_mm"]) << " µm from the line, slope " << fixed(lin["slope"], 6)
      << ").</p>";
  s << "<table><tr><th class=\"l\">level</th><th>points</th><th>used</th><th>down-weighted</th>"
    << "<th>residual RMS (µm)</th><th>residual PV (µm)</th><th>width (mm)</th><th>edge band (mm)</th></tr>";
  for (const auto& l : st["levels"])
    s << "<tr><td class=\"l\">" << text(l["name"]) << (l["reference"].get<bool>() ? " (ref)" : "")
      << "</td><td>" << text(l["points_in_level"]) << "</td><td>" << text(l["points_used"])
      << "</td><td>" << text(l["points_down_weighted"]) << "</td><td>" << um(l["residual_rms_mm"])
      << "</td><td>" << um(l["residual_pv_mm"]) << "</td><td>" << fixed(l["width_mm"], 3)
      << "</td><td>" << fixed(l["edge_band_mm"], 3) << "</td></tr>";
  s << "</table>";
  if (!f.step_profile_svg.empty())
    s << "<figure>" << f.step_profile_svg
      << "<figcaption>Every n-th point of the cloud across the steps; red: the fitted parallel "
      << "planes over the evaluated central parts.</figcaption></figure>";
}

void quantity_row(std::ostringstream& s, const std::string& label, const Json& q) {
  s << "<tr><td class=\"l\">" << h(label) << "</td><td>" << um(q["value"]) << "</td><td>"
    << um(q["u"]) << "</td><td>" << um(q["U"]) << "</td><td>" << fixed(q["k"], 2) << "</td><td>"
    << dof_text(q["dof"]) << "</td><td class=\"l\">" << text(q["method"]) << "</td></tr>";
}

void flatness_section(std::ostringstream& s, const Json& fl) {
  s << "<h3>Flatness</h3><table id=\"flatness-table\"><tr><th class=\"l\">quantity</th>"
    << "<th>value (µm)</th><th>u (µm)</th><th>U (µm)</th><th>k</th><th>ν</th><th class=\"l\">method</th></tr>";
  if (fl.contains("minimum_zone")) {
    quantity_row(s, "minimum zone", fl["minimum_zone"]);
    quantity_row(s, "least-squares peak to valley", fl["least_squares_pv"]);
    quantity_row(s, "least-squares RMS", fl["least_squares_rms"]);
  } else {
    s << "<tr><td class=\"l\">minimum zone</td><td>" << um(fl["minimum_zone_mm"])
      << "</td><td colspan=\"5\" class=\"l\">" << text(fl["uncertainty_status"]) << "</td></tr>";
  }
  s << "</table>";
}

void deviation_section(std::ostringstream& s, const Json& dv, const ReportFigures& f) {
  s << "<h3>Deviations from the CAD model</h3><p>" << text(dv["sign_convention"]) << "</p>";
  s << "<table id=\"deviation-table\"><tr><th class=\"l\">region</th><th>points</th><th>mean</th>"
    << "<th>σ</th><th>RMS</th><th>min ± U</th><th>max ± U</th><th>p5</th><th>p50</th><th>p95</th>"
    << "<th>within tol.</th><th class=\"l\">verdict</th></tr>";
  auto row = [&](const std::string& name, const Json& st) {
    if (st.is_null()) {
      s << "<tr><td class=\"l\">" << h(name) << "</td><td colspan=\"11\" class=\"l muted\">no points</td></tr>";
      return;
    }
    s << "<tr><td class=\"l\">" << h(name) << "</td><td>" << text(st["points"]) << "</td><td>"
      << um(st["mean_mm"]) << "</td><td>" << um(st["std_mm"]) << "</td><td>" << um(st["rms_mm"])
      << "</td><td>" << um(st["min"]["value"]) << " ± " << um(st["min"]["U"]) << "</td><td>"
      << um(st["max"]["value"]) << " ± " << um(st["max"]["U"]) << "</td><td>" << um(st["p5_mm"])
      << "</td><td>" << um(st["p50_mm"]) << "</td><td>" << um(st["p95_mm"]) << "</td><td>"
      << (st["fraction_within_tolerance"].is_number() ? fixed(st["fraction_within_tolerance"], 4) : "—")
      << "</td><td class=\"l\">"
      << (st["verdict"].is_string() ? verdict_badge(st["verdict"].get<std::string>()) : "—")
      << "</td></tr>";
  };
  row("all", dv["overall"]);
  for (const auto& reg : dv["regions"]) row(reg["name"].get<std::string>(), reg["statistics"]);
  s << "</table><p class=\"muted\">µm; U of the extremes at k = 2 from the point and pose "
    << "covariances.</p>";
  const Json& hist = dv["histogram"];
  if (hist.is_object() && hist.contains("counts")) {
    std::vector<double> counts;
    for (const auto& c : hist["counts"]) counts.push_back(c.get<double>());
    std::vector<SvgMarker> markers;
    const Json& tol = dv["overall"]["tolerance_mm"];
    if (tol.is_array() && tol.size() == 2) {
      markers.push_back({1e3 * tol[0].get<double>(), "lower tolerance"});
      markers.push_back({1e3 * tol[1].get<double>(), "upper tolerance"});
    }
    SvgPlotOptions o;
    o.id = "fig-deviation-histogram";
    o.title = "Deviation histogram";
    o.x_label = "signed deviation (µm), + outside the material";
    o.y_label = "points";
    s << "<figure>"
      << svg_histogram(1e3 * hist["lower_mm"].get<double>(), 1e3 * hist["upper_mm"].get<double>(),
                       counts, markers, o)
      << "<figcaption>" << text(hist.value("below", Json(0))) << " points below and "
      << text(hist.value("above", Json(0))) << " above the range.</figcaption></figure>";
  }
  if (!f.deviation_map_png.empty())
    s << "<figure id=\"fig-deviation-map\"><img class=\"map\" alt=\"deviation colour map\" "
      << "src=\"data:image/png;base64," << base64(f.deviation_map_png)
      << "\"><figcaption>Deviation colour map (legend in mm).</figcaption></figure>";
}

void depth_map_section(std::ostringstream& s, const DepthMap& m) {
  if (m.png.empty()) return;
  SvgPlotOptions o;
  o.id = "fig-depth-map-colour-bar";
  o.width_px = 90;
  o.height_px = 300;
  s << "<figure id=\"fig-depth-map\"><div class=\"maprow\"><img class=\"map\" alt=\"depth map\" "
    << "src=\"data:image/png;base64," << base64(m.png) << "\">"
    << svg_colour_bar(m.lo_um, m.hi_um, m.stops, "µm", o) << "</div><figcaption>Depth map of "
    << h(m.cloud) << ": height above the reference plane, seen along it (cell "
    << fixed(Json(1e3 * m.pixel_mm), 1) << " µm; grey: no data, e.g. the blind corners at the "
    << "steps).</figcaption></figure>";
}

void budgets_section(std::ostringstream& s, const Json& budgets) {
  s << "<h2>Uncertainty budgets</h2><p class=\"muted\">Largest contribution first. Share = "
    << "u<sub>i</sub>(y)² / u<sub>c</sub>²(y); inputs the quantity does not depend on are "
    << "left out.</p>";
  int n = 0;
  for (const auto& b : budgets) {
    const std::string q = b["quantity"].get<std::string>();
    s << "<div class=\"budget\" id=\"budget-" << h(id_safe(q)) << "\"><h3>" << h(q) << "</h3><p>"
      << text(b["method"]) << ": u = " << um(b["u"]) << " µm, U = " << um(b["U"]) << " µm"
      << (b["k"].is_number() ? ", k = " + fixed(b["k"], 3) : std::string())
      << ", ν<sub>eff</sub> = " << dof_text(b["dof"]) << ". Monte Carlo validation: "
      << (b["monte_carlo"]["validated"].is_null()
              ? text(b["monte_carlo"]["status"])
              : std::string(b["monte_carlo"]["validated"].get<bool>() ? "validated" : "NOT validated"))
      << ".</p>";
    if (b["entries"].empty()) {
      s << "<p class=\"muted\">" << h(b.value("note", std::string("no per-input budget"))) << "</p></div>";
      continue;
    }
    s << "<table><tr><th class=\"l\">input</th><th>estimate</th><th>u(x)</th><th>c</th>"
      << "<th>u<sub>i</sub>(y) (µm)</th><th>share</th></tr>";
    std::vector<SvgBar> bars;
    for (const auto& e : b["entries"]) {
      s << "<tr><td class=\"l\">" << h(e["input"].get<std::string>()) << "</td><td>"
        << format_number(e["estimate"].get<double>(), 6) << "</td><td>"
        << format_number(e["standard_uncertainty"].get<double>(), 3) << "</td><td>"
        << format_number(e["sensitivity"].get<double>(), 4) << "</td><td>" << um(e["contribution"], 4)
        << "</td><td>" << fixed(Json(100.0 * e["share"].get<double>()), 1) << " %</td></tr>";
      bars.push_back({e["input"].get<std::string>(), 100.0 * e["share"].get<double>(),
                      fixed(Json(100.0 * e["share"].get<double>()), 1) + " %"});
    }
    if (std::abs(b["cross_term_share"].get<double>()) > 1e-6)
      s << "<tr><td class=\"l\">correlation terms</td><td colspan=\"4\"></td><td>"
        << fixed(Json(100.0 * b["cross_term_share"].get<double>()), 1) << " %</td></tr>";
    s << "</table>";
    SvgPlotOptions o;
    o.id = "fig-budget-" + std::to_string(n++);
    o.title = "Variance shares of " + q;
    o.width_px = 640;
    s << "<figure>" << svg_bar_chart(bars, "%", o) << "</figure></div>";
  }
}

void verdicts_section(std::ostringstream& s, const Json& v) {
  s << "<h2>Verdicts</h2><table id=\"verdicts-table\"><tr><th class=\"l\">quantity</th>"
    << "<th class=\"l\">verdict</th><th class=\"l\">decision rule</th><th>tolerance (µm)</th>"
    << "<th>acceptance zone (µm)</th><th class=\"l\">reason</th></tr>";
  auto zone = [](const Json& z) {
    return z.is_array() && z.size() == 2 ? "[" + um(z[0]) + ", " + um(z[1]) + "]" : std::string("—");
  };
  for (const auto& q : v["quantities"])
    s << "<tr><td class=\"l\">" << h(q["quantity"].get<std::string>()) << "</td><td class=\"l\">"
      << verdict_badge(q["verdict"].get<std::string>()) << "</td><td class=\"l\">"
      << text(q["rule"]) << "</td><td>" << zone(q["tolerance_mm"]) << "</td><td>"
      << zone(q.value("acceptance_zone_mm", Json(nullptr))) << "</td><td class=\"l\">"
      << text(q["reason"]) << "</td></tr>";
  s << "</table>";
}

void calibration_section(std::ostringstream& s, const Json& p) {
  const Json& c = p["calibration"];
  s << "<h2>Calibration and artefact</h2>";
  if (c.is_null()) {
    s << "<p class=\"muted\">No calibration named by the results.</p>";
  } else {
    s << "<p>Calibration <b>" << text(c["id"]) << "</b> (" << text(c["kind"]) << "), "
      << "camera model " << text(c["camera_model"]) << ", date " << text(c["date"])
      << ", file " << text(c["file"]) << ".</p><table id=\"calibration-table\"><tr>"
      << "<th class=\"l\">parameter</th><th>value</th><th>u</th><th class=\"l\">unit</th></tr>";
    for (const auto& q : c["parameters"])
      s << "<tr><td class=\"l\">" << text(q["name"]) << "</td><td>" << text(q["value"])
        << "</td><td>" << text(q["u"]) << "</td><td class=\"l\">" << text(q["unit"])
        << "</td></tr>";
    s << "</table>";
  }
  const Json& cert = p["certificate"];
  if (!cert.is_null())
    s << "<p>Artefact certificate <b>" << text(cert["certificate_number"]) << "</b> for "
      << text(cert["id"]) << " (" << text(cert["type"]) << ", " << text(cert["maker"])
      << ", serial " << text(cert["serial"]) << "), calibrated by "
      << text(cert["calibrating_lab"]) << " on " << text(cert["date"]) << ".</p>";
  const Json& env = p["environment"];
  s << "<p>Environment: temperature " << text(env["temperature_C"]) << " °C (u "
    << text(env["u_temperature_K"]) << " K; " << text(env["source"]) << ").</p>";
}

void provenance_section(std::ostringstream& s, const Json& p) {
  s << "<h2 id=\"provenance\">Provenance</h2>";
  std::string cmd;
  for (const auto& a : p["command_line"]) cmd += (cmd.empty() ? "" : " ") + a.get<std::string>();
  s << "<p>Command line:</p><pre id=\"command-line\">" << h(cmd) << "</pre>";
  if (!p["pipeline"].empty()) {
    s << "<table><tr><th class=\"l\">step</th><th class=\"l\">arguments</th><th>exit code</th></tr>";
    for (const auto& st : p["pipeline"]) {
      std::string args;
      for (const auto& a : st["arguments"]) args += (args.empty() ? "" : " ") + a.get<std::string>();
      s << "<tr><td class=\"l\">" << text(st["step"]) << "</td><td class=\"l\"><code>" << h(args)
        << "</code></td><td>" << text(st["exit_code"]) << "</td></tr>";
    }
    s << "</table>";
  }
  const Json& scan = p["scan"];
  if (!scan.is_null())
    s << "<p>Scan " << text(scan["scan_dir"]) << ": " << text(scan["frame_count"])
      << " frames, " << text(scan["files_checked"]) << " files checked against the manifest, made by "
      << text(scan["created_by"]) << ", sensor " << text(scan["sensor"]) << ".</p>";
  const Json& rec = p["reconstruction"];
  if (!rec.is_null())
    s << "<p>Reconstruction: extractor " << text(rec["extractor"]) << ", "
      << text(rec["points"]) << " points from " << text(rec["frames"]) << " frames ("
      << text(rec["frames_without_stripe"]) << " without a stripe), median σ "
      << fixed(rec["median_sigma_px"], 4) << " px.</p>";
  s << "<table id=\"inputs-table\"><tr><th class=\"l\">role</th><th class=\"l\">file</th>"
    << "<th class=\"l\">SHA-256</th></tr>";
  int frames = 0;
  std::ostringstream frame_rows;
  for (const auto& in : p["inputs"]) {
    const std::string role = in["role"].get<std::string>();
    std::ostringstream& out = role == "frame" ? frame_rows : s;
    if (role == "frame") ++frames;
    out << "<tr><td class=\"l\">" << h(role) << "</td><td class=\"l\">" << text(in["file"])
        << "</td><td class=\"hash\">" << text(in["sha256"]) << "</td></tr>";
  }
  s << "</table>";
  if (frames > 0)
    s << "<details><summary>" << frames << " frames (SHA-256 of each)</summary><table>"
      << frame_rows.str() << "</table></details>";
}

}  // namespace

const char* report_css() { return kStyle; }

std::string render_html(const Json& r, const ReportFigures& f) {
  std::ostringstream s;
  const std::string part = text(r["identification"]["part_id"]);
  s << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
    << "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src data:; "
    << "style-src 'unsafe-inline'\"><meta name=\"generator\" content=\"tracemet "
    << text(r["provenance"]["software"]["version"]) << "\"><title>tracemet report: "
    << h(part) << "</title><style>" << kStyle << "</style></head><body>";
  s << "<h1>Inspection report</h1><p class=\"muted\">tracemet.report/1 — the numbers are in "
    << "report.json; this page shows them.</p>";
  summary_block(s, r);
  const Json& res = r["results"];
  s << "<h2>Results</h2>";
  if (!res["steps"].is_null()) steps_section(s, res["steps"], f);
  if (!res["flatness"].is_null()) flatness_section(s, res["flatness"]);
  if (!res["deviation"].is_null()) deviation_section(s, res["deviation"], f);
  depth_map_section(s, f.depth_map);
  verdicts_section(s, r["verdicts"]);
  budgets_section(s, r["budgets"]);
  calibration_section(s, r["provenance"]);
  provenance_section(s, r["provenance"]);
  s << "<h2>Warnings</h2>";
  if (r["warnings"].empty()) {
    s << "<p id=\"warnings\">None.</p>";
  } else {
    s << "<ul class=\"warn\" id=\"warnings\">";
    for (const auto& w : r["warnings"])
      s << "<li><b>" << text(w["source"]) << "</b>: " << text(w["message"]) << "</li>";
    s << "</ul>";
  }
  s << "<p class=\"muted\">Fields that differ between two runs on the same inputs: ";
  for (const auto& t : r["timestamp_fields"]) s << text(t) << " ";
  s << ".</p></body></html>\n";
  return s.str();
}

std::string id_safe(const std::string& s) {
  std::string out;
  for (const char c : s) out += (std::isalnum(static_cast<unsigned char>(c)) || c == '-') ? c : '_';
  return out;
}

}  // namespace tracemet::reports
