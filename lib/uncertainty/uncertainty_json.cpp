#include "uncertainty/uncertainty_json.h"

#include <cmath>

#include "core/error.h"

namespace tracemet::uncertainty {

namespace {
Json dof_json(double dof) { return std::isfinite(dof) ? Json(dof) : Json(nullptr); }

Json vector_json(const Eigen::VectorXd& v) {
  Json j = Json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) j.push_back(v(i));
  return j;
}

std::string jacobian_name(JacobianMethod m) {
  return m == JacobianMethod::kAutomatic ? "automatic" : "central_difference";
}
}  // namespace

Json to_json(const InputQuantity& q) {
  Json j{{"name", q.name},
         {"estimate", q.estimate},
         {"standard_uncertainty", q.standard_uncertainty},
         {"dof", dof_json(q.dof)},
         {"distribution", to_string(q.distribution.kind)}};
  if (q.distribution.kind == DistributionKind::kTrapezoidal)
    j["trapezoid_beta"] = q.distribution.trapezoid_beta;
  return j;
}

InputQuantity input_quantity_from_json(const Json& json, const std::string& where) {
  JsonObjectReader r(json, where);
  const std::string name = r.string("name");
  if (r.has("observations")) {
    const std::vector<double> readings = r.numbers("observations");
    r.finish();
    return from_observations(name, readings);
  }
  InputQuantity q;
  q.name = name;
  q.estimate = r.number("estimate");
  q.distribution.kind =
      parse_distribution(r.string_or("distribution", "normal"), r.where("distribution"));
  if (r.has("dof") && !r.raw("dof").is_null()) {
    q.dof = r.number("dof");
  }
  if (q.distribution.kind == DistributionKind::kTrapezoidal)
    q.distribution.trapezoid_beta = r.number("trapezoid_beta");
  const bool has_u = r.has("standard_uncertainty"), has_a = r.has("half_width");
  if (!has_u && !has_a) r.finish();  // a misspelt field is the likeliest cause: name it
  require(has_u != has_a, where, "give exactly one of standard_uncertainty and half_width");
  if (has_u) {
    q.standard_uncertainty = r.number("standard_uncertainty");
  } else {
    const double a = r.number("half_width");
    require(a >= 0.0, r.where("half_width"), "must be >= 0");
    const double beta = q.distribution.trapezoid_beta;
    switch (q.distribution.kind) {
      case DistributionKind::kRectangular:
        q.standard_uncertainty = a / std::sqrt(3.0);
        break;
      case DistributionKind::kTriangular:
        q.standard_uncertainty = a / std::sqrt(6.0);
        break;
      case DistributionKind::kArcsine:
        q.standard_uncertainty = a / std::sqrt(2.0);
        break;
      case DistributionKind::kTrapezoidal:
        q.standard_uncertainty = a * std::sqrt((1.0 + beta * beta) / 6.0);
        break;
      default:
        throw InputError(r.where("half_width") + ": a " + to_string(q.distribution.kind) +
                         " input has no half-width; give standard_uncertainty");
    }
  }
  r.finish();
  try {
    q.validate();
  } catch (const InputError& e) {
    throw InputError(where + ": " + e.what());
  }
  return q;
}

Json to_json(const GumResult& result) {
  Json budgets = Json::array();
  for (const OutputBudget& b : result.budgets) {
    Json entries = Json::array();
    for (const BudgetEntry& e : b.entries)
      entries.push_back({{"input", e.input},
                         {"estimate", e.estimate},
                         {"standard_uncertainty", e.standard_uncertainty},
                         {"dof", dof_json(e.dof)},
                         {"distribution", to_string(e.distribution)},
                         {"sensitivity", e.sensitivity},
                         {"contribution", e.contribution},
                         {"variance_share", e.variance_share},
                         {"negligible_first_order", e.negligible_first_order},
                         {"independent", e.independent}});
    Json cross = Json::array();
    for (const CrossTerm& c : b.cross_terms)
      cross.push_back({{"input_a", c.input_a},
                       {"input_b", c.input_b},
                       {"correlation", c.correlation},
                       {"value", c.value},
                       {"variance_share", c.variance_share}});
    budgets.push_back({{"output", b.output},
                       {"estimate", b.estimate},
                       {"standard_uncertainty", b.standard_uncertainty},
                       {"first_order_uncertainty", b.first_order_uncertainty},
                       {"second_order_variance", b.second_order_variance},
                       {"effective_dof", dof_json(b.effective_dof)},
                       {"effective_dof_floor", dof_json(b.effective_dof_floor)},
                       {"coverage_dof", dof_json(b.coverage_dof)},
                       {"coverage_probability", b.coverage_probability},
                       {"coverage_factor", b.coverage_factor},
                       {"expanded_uncertainty", b.expanded_uncertainty},
                       {"entries", entries},
                       {"cross_terms", cross},
                       {"negligible_inputs", b.negligible_inputs}});
  }
  const GumOptions& o = result.options;
  return {{"schema", "tracemet.gum_result/1"},
          {"options",
           {{"coverage_probability", o.coverage_probability},
            {"jacobian", jacobian_name(o.jacobian)},
            {"cross_check_jacobian", o.cross_check_jacobian},
            {"jacobian_cross_check_tolerance", o.jacobian_cross_check_tolerance},
            {"second_order_terms", o.second_order_terms},
            {"dof_rounding", o.dof_rounding == DofRounding::kFloor ? "floor" : "none"},
            {"negligible_contribution_ratio", o.negligible_contribution_ratio}}},
          {"input_names", result.input_names},
          {"output_names", result.output_names},
          {"output_estimates", vector_json(result.output_estimates)},
          {"jacobian", matrix_to_json(result.jacobian)},
          {"input_covariance", matrix_to_json(result.input_covariance)},
          {"output_covariance", matrix_to_json(result.output_covariance)},
          {"output_correlation", matrix_to_json(result.output_correlation)},
          {"budgets", budgets},
          {"summary",
           {{"run", result.summary.run},
            {"jacobian_method", result.summary.jacobian_method},
            {"jacobian_cross_checked", result.summary.jacobian_cross_checked},
            {"jacobian_max_difference", result.summary.jacobian_max_difference},
            {"warnings", result.summary.warnings}}}};
}

Json to_json(const CoverageRegion& region) {
  return {{"center", vector_json(region.center)},
          {"covariance", matrix_to_json(region.covariance)},
          {"coverage_probability", region.coverage_probability},
          {"k_p", region.k_p},
          {"rank", region.rank}};
}

Json to_json(const MonteCarloResult& result) {
  Json outputs = Json::array();
  for (const MonteCarloOutput& o : result.outputs)
    outputs.push_back({{"output", o.output},
                       {"estimate", o.estimate},
                       {"standard_uncertainty", o.standard_uncertainty},
                       {"symmetric_interval", {o.symmetric.low, o.symmetric.high}},
                       {"shortest_interval", {o.shortest.low, o.shortest.high}},
                       {"numerical_tolerance", o.numerical_tolerance}});
  const MonteCarloOptions& op = result.options;
  Json j{{"schema", "tracemet.monte_carlo_result/1"},
         {"options",
          {{"seed", op.seed},
           {"coverage_probability", op.coverage_probability},
           {"adaptive", op.adaptive},
           {"trials", op.trials},
           {"significant_digits", op.significant_digits},
           {"max_trials", op.max_trials},
           {"shortest_interval", op.shortest_interval}}},
         {"output_names", result.output_names},
         {"outputs", outputs},
         {"output_covariance", matrix_to_json(result.output_covariance)},
         {"output_correlation", matrix_to_json(result.output_correlation)},
         {"summary",
          {{"run", result.summary.run},
           {"converged", result.summary.converged},
           {"termination", result.summary.termination},
           {"trials", result.summary.trials},
           {"block_trials", result.summary.block_trials},
           {"blocks", result.summary.blocks},
           {"warnings", result.summary.warnings}}}};
  if (result.output_names.size() > 1) j["coverage_region"] = to_json(result.region);
  return j;
}

Json to_json(const std::vector<GumValidation>& validations) {
  Json j = Json::array();
  for (const GumValidation& v : validations)
    j.push_back({{"output", v.output},
                 {"significant_digits", v.significant_digits},
                 {"numerical_tolerance", v.numerical_tolerance},
                 {"d_low", v.d_low},
                 {"d_high", v.d_high},
                 {"passed", v.passed}});
  return j;
}

}  // namespace tracemet::uncertainty
