// A measurement model written in a file (schema "tracemet.budget_model/1", docs/formats.md
// "Budget model file"): named inputs with their uncertainties, optional correlations and
// covariance blocks, intermediate quantities and outputs defined by expressions
// (expression.h). The reader turns it into the InputSet and the Model that gum.h and
// monte_carlo.h take; the Model evaluates the expressions with double and with Jets, so the
// sensitivity coefficients are exact derivatives.
//
//   {"schema": "tracemet.budget_model/1", "description": "...",
//    "inputs": {"l_s": {"estimate": 50.000623, "standard_uncertainty": 25e-6, "dof": 18}, ...},
//    "covariance_blocks": [{"name": "n", "components": ["nx", "ny"], "estimates": [..],
//                           "covariance": [[..], [..]]}],
//    "correlations": [{"inputs": ["a", "b"], "r": 0.5}],
//    "intermediates": {"d": {"expression": "d0 + d1 + d2"}},
//    "outputs": {"l": {"expression": "l_s + d", "unit": "mm"}},
//    "options": {"coverage_probability": 0.95, "second_order_terms": false,
//                "dof_rounding": "floor"}}
//
// Order: JSON objects are unordered, so the model's inputs are the scalar inputs in name order
// followed by the block components in file order, and its outputs are in name order.
// Intermediates are evaluated in dependency order; an output may use other outputs.
//
// Failure modes (all InputError naming the file and the JSON path): not JSON, wrong schema,
// unknown field anywhere, a name that is not an identifier or is reserved (sqrt, pi, ...) or is
// used twice, an invalid input (negative u, t with ν ≤ 0, unknown distribution: the messages of
// input_quantity_from_json), an invalid or non-PSD covariance block, |r| > 1 or correlations
// making V(X) indefinite, an expression that does not parse (with its column), a name that is
// not defined (with its column and a suggestion), circular definitions (the cycle), an input or
// intermediate that no output uses (almost always a misspelling), and a model that is not finite
// at the input estimates (the operation and its column, e.g. "sqrt of a negative number").
#pragma once

#include <map>
#include <string>
#include <vector>

#include "core/json_reader.h"
#include "uncertainty/expression.h"
#include "uncertainty/gum.h"
#include "uncertainty/input_set.h"
#include "uncertainty/model.h"

namespace tracemet::uncertainty {

inline constexpr const char* kBudgetModelSchema = "tracemet.budget_model/1";

// An intermediate quantity or an output.
struct QuantityDefinition {
  std::string name;
  std::string unit;         // free text, "" when not given
  std::string description;  // free text
  Expression expression;
  std::string where;                // "<file>: outputs.l.expression", for messages
  double value_at_estimates = 0.0;  // the expression at the input estimates
};

struct BudgetModel {
  std::string source;  // the file as named by the caller
  std::string sha256;  // of the file's bytes ("" when parsed from a Json value)
  std::string description;
  InputSet inputs;
  std::vector<std::string> input_names;           // the model's input order (see header comment)
  std::map<std::string, std::string> units;       // quantity name → unit, for those that give one
  std::vector<QuantityDefinition> intermediates;  // evaluation (dependency) order
  std::vector<QuantityDefinition> outputs;        // the model's output order
  GumOptions gum_options;                         // "options" of the file, defaults otherwise
  Model model;                                    // inputs → outputs through the expressions
};

// Reads `path` (IoError if unreadable) and hashes its bytes; see parse_budget_model.
[[nodiscard]] BudgetModel read_budget_model(const std::string& path);

// Builds the model from a parsed file; `source` names it in messages.
[[nodiscard]] BudgetModel parse_budget_model(const Json& json, const std::string& source);

// The model's definition for a report: file, sha256, description, intermediates and outputs
// ({name: {expression, unit}}); the inputs are in the GUM result.
[[nodiscard]] Json to_json(const BudgetModel& model);

}  // namespace tracemet::uncertainty
