// The uncertainty validation report for people (issue 8, `tracemet verify --validate-uncertainty
// N`): uncertainty_validation.html, one self-contained page made from uncertainty_validation.json
// (schema tracemet.uncertainty_validation/1, reports/schema/uncertainty_validation.schema.json) —
// which checks are flagged, per check the coverage of |error| <= U with its 95 % interval, k,
// the E_n = error / U statistics and an inline SVG histogram of E_n with the ±1 (coverage) lines,
// and per scan the seeds and how the artefact varied.
//
// Like verification.html: Content-Security-Policy default-src 'none', every string escaped.
// Element ids: validation-overall (data-flagged = the number of flagged checks), flagged-checks,
// coverage-table, coverage-row-<check id>, histogram-<check id>, validation-scans-table (ids
// with characters other than [A-Za-z0-9-] replaced by '_').
//
// Units: mm in the JSON, µm on the page. Failure modes: nlohmann::json exceptions for a document
// that does not follow the schema (the caller renders what it built).
#pragma once

#include <string>

#include "core/json_reader.h"

namespace tracemet::reports {

inline constexpr const char* kUncertaintyValidationSchema = "tracemet.uncertainty_validation/1";

[[nodiscard]] std::string render_uncertainty_validation_html(const Json& validation);

}  // namespace tracemet::reports
