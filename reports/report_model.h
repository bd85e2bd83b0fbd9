// The per-scan report (schema tracemet.report/1, reports/schema/report.schema.json): one JSON
// document that a quality engineer signs and an auditor can trace back to the raw data.
//
// build_report() reads the evaluation results that tracemet wrote (tracemet.step_evaluation/1,
// tracemet.flatness_evaluation/1, tracemet.alignment/1) and follows what they name: the cloud
// and its reconstruction summary (tracemet.reconstruct_summary/1, CLOUD.json next to it), the
// scan directory of that summary (its manifest; ScanDirectory checks every file's SHA-256), the
// calibration, the artefact certificate, the CAD files and the deviation map. Every file it
// names is hashed again and compared with the hash the result recorded, so a report can only
// be built from the data its numbers came from.
//
// Sections (docs/formats.md "Report"): identification, provenance, results (every measured
// value as a quantity {value, u, U, k, dof, coverage_probability, method}), budgets (inputs,
// sensitivities, contributions, shares, largest first; Monte Carlo validation status), verdicts
// (per quantity and overall, with the decision rule and the tolerance), warnings (everything the
// pipeline flagged, with its source), timestamp_fields (the members that differ between two
// runs on the same inputs).
//
// Units: mm and rad as in the results; the HTML shows µm. Failure modes: InputError naming the
// file and member for a result of an unknown schema, a malformed or missing member, a linked
// file that is missing or whose SHA-256 differs from the one recorded, a scan directory whose
// files do not match its manifest; IoError for unreadable files.
#pragma once

#include <string>
#include <vector>

#include "core/json_reader.h"

namespace tracemet::reports {

inline constexpr const char* kReportSchema = "tracemet.report/1";

// Who, where and how: supplied by the user or the calling command.
struct ReportContext {
  std::string part_id;        // "" → the artefact id of the results (or "unnamed part")
  std::string operator_name;  // "" → the scan manifest's operator (or "")
  std::string station;
  std::string notes;
  std::vector<std::string> command_line;  // argv of the command that makes the report
  // Steps a one-shot command ran before the report (e.g. `tracemet scan`): each
  // {"step": name, "arguments": [...], "exit_code": n}.
  Json pipeline = Json::array();
  std::string report_time_utc;  // ISO 8601, "2026-12-15T14:00:00Z"; a timestamp field
};

// Builds the report of `result_paths` (at least one). Paths inside the results are used as
// written and, when they do not exist, relative to the result file's directory.
[[nodiscard]] Json build_report(const std::vector<std::string>& result_paths,
                                const ReportContext& context);

// The overall verdict of a report: "pass", "fail", "inconclusive" or "not_evaluated".
[[nodiscard]] std::string overall_verdict(const Json& report);

}  // namespace tracemet::reports
