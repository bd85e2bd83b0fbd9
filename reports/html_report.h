// The report for people: one self-contained HTML file (no network access, no scripts, no
// external fonts or images: a Content-Security-Policy of default-src 'none' makes the browser
// refuse any request), with the overall verdict, the results with U and verdicts, inline SVG
// figures (step profile, budget bars, deviation histogram), embedded PNGs (depth map, deviation
// map), calibration, provenance and warnings, and print CSS for A4 (the PDF).
//
// Every string that comes from the user or from files (part name, operator, notes, file
// names, warnings) is escaped. Element ids that tests and readers rely on: overall-verdict,
// steps-table, step-row-<name>, fig-step-profile, fig-depth-map, fig-budget-<n>,
// fig-deviation-histogram, fig-deviation-map, provenance, warnings.
//
// Failure modes: std::out_of_range / type errors only for a report that build_report did not
// make (the renderer trusts the report model); call it with build_report's output.
#pragma once

#include <string>

#include "core/json_reader.h"
#include "reports/figures.h"

namespace tracemet::reports {

[[nodiscard]] std::string render_html(const Json& report, const ReportFigures& figures);

// The report stylesheet (screen and A4 print), shared by the verification report so that
// both pages look alike.
[[nodiscard]] const char* report_css();

// Base64 (RFC 4648, with padding), for data: URIs.
[[nodiscard]] std::string base64(const std::string& bytes);

// An element id made from a name: characters other than [A-Za-z0-9-] become '_'
// ("step_error.L1" → "step_error_L1"), as every report page's ids are documented.
[[nodiscard]] std::string id_safe(const std::string& s);

}  // namespace tracemet::reports
