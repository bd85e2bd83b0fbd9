// The verification report for people (issue 8): verification.html, one self-contained page
// made from verification.json (schema tracemet.verification/1,
// reports/schema/verification.schema.json) — the overall verdict, per check the value ± U, the
// MPE zone, the decision rule and verdict, and a control chart of the check's history as
// inline SVG: the values with their U as error bars, the MPE limits, the centre line and the
// ±3σ control limits of evaluate/control_chart.h, flagged points marked in red and the reason
// of every flag printed under the chart.
//
// Like report.html: Content-Security-Policy default-src 'none' (no network, no scripts), and
// every string from the plan, the history or the user is escaped. Element ids: overall-verdict
// (data-verdict), checks-table, check-row-<check id>, chart-<check id>, chart-reasons-<check
// id>, scans-table (ids with characters other than [A-Za-z0-9-] replaced by '_').
//
// Units: mm in the JSON, µm on the page. Failure modes: nlohmann::json exceptions for a
// document that does not follow the schema (the caller renders what it built).
#pragma once

#include <string>

#include "core/json_reader.h"

namespace tracemet::reports {

inline constexpr const char* kVerificationSchema = "tracemet.verification/1";

// The control chart (to_json(ControlChart) of evaluate/control_chart.h, values in mm) of one
// check as an SVG element with id `id`, values in µm.
[[nodiscard]] std::string control_chart_svg(const Json& chart, const std::string& title,
                                            const std::string& id);

[[nodiscard]] std::string render_verification_html(const Json& verification);

}  // namespace tracemet::reports
