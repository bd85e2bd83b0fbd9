// JSON of inputs, GUM results, Monte Carlo results and validations, for the CLI and reports
// (conventions of core/json_reader.h: strict readers, unknown fields are errors).
//
// Infinite degrees of freedom are written as null (JSON has no infinity) and read from null or
// an absent "dof". Field names follow the C++ members (gum.h, monte_carlo.h); units are those of
// the inputs and outputs. A GUM result is {"schema": "tracemet.gum_result/1", ...}, a Monte
// Carlo result {"schema": "tracemet.monte_carlo_result/1", ...}.
#pragma once

#include <string>
#include <vector>

#include "core/json_reader.h"
#include "uncertainty/gum.h"
#include "uncertainty/input_quantity.h"
#include "uncertainty/monte_carlo.h"

namespace tracemet::uncertainty {

// {"name", "estimate", "standard_uncertainty", "dof" (null = infinite), "distribution",
//  "trapezoid_beta" (trapezoidal only)}.
[[nodiscard]] Json to_json(const InputQuantity& quantity);

// Reads an input. Either "standard_uncertainty" or "half_width" (bounded shapes: converted with
// the shape's factor) or "observations" (array of readings: Type A, from_observations(); then
// no estimate/uncertainty/distribution fields). "distribution" defaults to "normal".
// Throws InputError "<where>.<field>: ..." (unknown field, unknown distribution name, invalid
// value) through JsonObjectReader and InputQuantity::validate().
[[nodiscard]] InputQuantity input_quantity_from_json(const Json& json, const std::string& where);

[[nodiscard]] Json to_json(const GumResult& result);
[[nodiscard]] Json to_json(const MonteCarloResult& result);
[[nodiscard]] Json to_json(const std::vector<GumValidation>& validations);
[[nodiscard]] Json to_json(const CoverageRegion& region);

}  // namespace tracemet::uncertainty
