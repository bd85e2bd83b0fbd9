#include "evaluate/verification_checks.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <vector>

#include "core/error.h"
#include "core/random.h"

namespace tracemet {

namespace {

// A result member read for the checks; the reader is not finished (the result has many more).
JsonObjectReader reader(const Json& j, const std::string& where) {
  if (!j.is_object()) throw InputError(where + ": expected an object");
  return JsonObjectReader(j, where);
}

// The p-quantile of max_i |Z_i| for Z ~ N(0, V): the half-width that holds every component's
// error at once with probability p. V may be singular (the deviations from a fitted line have
// rank n − 2), so Z = Q·√Λ·z from its eigen-decomposition. A seeded Monte Carlo: the same V
// gives the same bound (its relative scatter for p = 0.95 and 20000 draws is ~0.5 %).
double simultaneous_bound(const Eigen::MatrixXd& v, double p) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(0.5 * (v + v.transpose()));
  const Eigen::MatrixXd a = eig.eigenvectors() * eig.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
  Rng rng(seed_from_name("tracemet linearity simultaneous bound"));
  std::vector<double> maxima(kSimultaneousBoundDraws);
  Eigen::VectorXd z(v.rows());
  for (double& m : maxima) {
    for (int i = 0; i < z.size(); ++i) z[i] = rng.normal();
    m = (a * z).cwiseAbs().maxCoeff();
  }
  const std::size_t k = static_cast<std::size_t>(std::ceil(p * maxima.size())) - 1;
  std::nth_element(maxima.begin(), maxima.begin() + k, maxima.end());
  return maxima[k];
}

CheckOutcome outcome(const PlanCheck& check, const std::string& plan_id,
                     const std::string& check_id, const std::string& quantity, double value_mm,
                     double U_mm, double k, const ToleranceZone& zone_mm, bool result_valid) {
  CheckOutcome o;
  o.plan_check_id = check.id;
  o.kind = check.kind;
  o.decision = zone_mm.lower == 0.0
                   ? decide_upper_limit(value_mm, U_mm, zone_mm.upper, check.decision_rule)
                   : decide_conformance(value_mm, U_mm, zone_mm, check.decision_rule);
  o.reason = o.decision.reason;
  o.result_valid = result_valid;
  if (!result_valid) {
    // An invalid result is never a pass, nor proven to fail.
    o.decision.verdict = Verdict::kInconclusive;
    o.reason = "the evaluation is not valid (a fit did not converge, or its uncertainty could "
               "not be evaluated; the evaluation's warnings say which): no verdict from it";
  }
  HistoryRecord& r = o.record;
  r.plan_id = plan_id;
  r.check_id = check_id;
  r.quantity = quantity;
  r.value_mm = value_mm;
  r.expanded_uncertainty_mm = U_mm;
  r.coverage_factor = k;
  r.mpe_zone_mm = zone_mm;
  r.verdict = o.decision.verdict;
  return o;
}

}  // namespace

std::vector<CheckOutcome> step_check_outcomes(const Json& step_result, const PlanCheck& check,
                                              const std::string& plan_id,
                                              const std::string& where) {
  JsonObjectReader result = reader(step_result, where);
  const bool valid = reader(result.raw("summary"), result.where("summary")).boolean("valid");
  const Json& steps = result.raw("steps");
  if (!steps.is_array()) throw InputError(result.where("steps") + ": expected an array");
  std::vector<CheckOutcome> out;

  if (check.kind == CheckKind::kStepError) {
    const ToleranceZone zone = check.tolerance;  // mm
    for (const std::string& name : check.steps) {
      const Json* found = nullptr;
      for (const Json& s : steps)
        if (s.is_object() && s.value("name", "") == name) found = &s;
      if (!found)
        throw InputError(result.where("steps") + ": no step '" + name + "' (check '" + check.id +
                         "')");
      const std::string w = result.where("steps") + "[" + name + "]";
      JsonObjectReader s = reader(*found, w);
      const double U = s.number("U_error_mm"), k = s.number("k_error");
      CheckOutcome o = outcome(check, plan_id, check.id + "." + name, "step height error",
                               s.number("error_mm"), U, k, zone, valid);
      o.record.extras_json = Json(
          {{"rule", to_string(check.decision_rule)},
           {"en", s.number("en")},
           {"certified_mm", s.number("certified_mm")},
           {"height_mm", s.number("height_mm")},
           {"acceptance_zone_mm", {o.decision.acceptance_lower, o.decision.acceptance_upper}},
           {"reason", o.reason}})
          .dump();
      out.push_back(std::move(o));
    }
    return out;
  }

  if (check.kind != CheckKind::kLinearity)
    throw InputError(where + ": check '" + check.id + "' of kind '" + to_string(check.kind) +
                     "' is not derived from a step evaluation");
  JsonObjectReader lin = reader(result.raw("linearity"), result.where("linearity"));
  if (!lin.boolean("computed"))
    throw NumericalError(where + ": check '" + check.id + "': the linearity was not computed (" +
                         lin.string_or("reason", "no reason given") + ")");
  const double full_scale_mm = lin.number("full_scale_mm");
  const double max_deviation_mm = lin.number("max_deviation_mm");

  // x = (0, C_1..C_n), y = (0, H_1..H_n) in the evaluation's order (steps = certificate order).
  const int n = static_cast<int>(steps.size()) + 1;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n), y = Eigen::VectorXd::Zero(n);
  std::vector<std::string> names;
  for (int i = 1; i < n; ++i) {
    JsonObjectReader s = reader(steps[i - 1], result.where("steps") + "[" + std::to_string(i - 1) + "]");
    x(i) = s.number("certified_mm");
    y(i) = s.number("height_mm");
    names.push_back("error." + s.string("name"));
  }
  // The covariance of the errors E_1..E_n from the GUM result (E_0 = 0: the reference).
  JsonObjectReader gum = reader(result.raw("gum"), result.where("gum"));
  const std::vector<std::string> outputs = gum.strings("output_names");
  const Eigen::MatrixXd v_out = gum.matrix("output_covariance");
  if (v_out.rows() != static_cast<int>(outputs.size()) || v_out.cols() != v_out.rows())
    throw InputError(gum.where("output_covariance") + ": expected a " +
                     std::to_string(outputs.size()) + " x " + std::to_string(outputs.size()) +
                     " matrix");
  std::vector<int> index;
  for (const auto& name : names) {
    const auto it = std::find(outputs.begin(), outputs.end(), name);
    if (it == outputs.end())
      throw InputError(gum.where("output_names") + ": no output '" + name + "'");
    index.push_back(static_cast<int>(it - outputs.begin()));
  }
  Eigen::MatrixXd v_e = Eigen::MatrixXd::Zero(n, n);
  for (int i = 1; i < n; ++i)
    for (int j = 1; j < n; ++j) v_e(i, j) = v_out(index[i - 1], index[j - 1]);
  Eigen::MatrixXd design(n, 2);
  design.col(0).setOnes();
  design.col(1) = x;
  const Eigen::MatrixXd hat =
      design * (design.transpose() * design).ldlt().solve(design.transpose());
  const Eigen::MatrixXd residual_map = Eigen::MatrixXd::Identity(n, n) - hat;
  const Eigen::VectorXd deviation = residual_map * y;
  const Eigen::MatrixXd v_dev = residual_map * v_e * residual_map.transpose();
  int worst = 0;
  deviation.cwiseAbs().maxCoeff(&worst);
  const double u = std::sqrt(std::max(0.0, v_dev(worst, worst)));
  const double u_max = std::sqrt(std::max(0.0, v_dev.diagonal().maxCoeff()));
  const double U = simultaneous_bound(v_dev, kLinearityCoverageProbability);
  const double mpe_mm = check.mpe / 100.0 * full_scale_mm;
  const ToleranceZone zone{0.0, mpe_mm};
  CheckOutcome o = outcome(check, plan_id, check.id, "linearity: largest deviation from the line",
                           max_deviation_mm, U, u_max > 0.0 ? U / u_max : 0.0, zone, valid);
  o.record.extras_json = Json(
      {{"rule", to_string(check.decision_rule)},
       {"linearity_percent", lin.number("linearity_percent")},
       {"mpe_percent", check.mpe},
       {"full_scale_mm", full_scale_mm},
       {"slope", lin.number("slope")},
       {"intercept_mm", lin.number("intercept_mm")},
       {"worst_level_index", worst},
       {"u_worst_level_mm", u},
       {"u_max_level_mm", u_max},
       {"U_method", "simultaneous bound: the p-quantile of max_i |Z_i|, Z ~ N(0, Cov(deviations)), "
                    "by a seeded Monte Carlo of " + std::to_string(kSimultaneousBoundDraws) +
                        " draws"},
       {"acceptance_zone_mm", {o.decision.acceptance_lower, o.decision.acceptance_upper}},
       {"reason", o.reason}})
      .dump();
  out.push_back(std::move(o));
  return out;
}

std::vector<CheckOutcome> sphere_check_outcomes(const Json& sphere_result, const PlanCheck& check,
                                                const std::string& plan_id,
                                                const std::string& where) {
  const bool spacing = check.kind == CheckKind::kSphereSpacing;
  if (!spacing && check.kind != CheckKind::kProbingSize && check.kind != CheckKind::kProbingForm)
    throw InputError(where + ": check '" + check.id + "' of kind '" + to_string(check.kind) +
                     "' is not derived from a sphere evaluation");
  JsonObjectReader result = reader(sphere_result, where);
  const bool valid = reader(result.raw("summary"), result.where("summary")).boolean("valid");
  JsonObjectReader q = reader(result.raw("result"), result.where("result"));
  const std::string expected = spacing ? "centre_distance" : "diameter";
  if (q.string("quantity") != expected)
    throw InputError(q.where("quantity") + ": is '" + q.string("quantity") + "', a " +
                     to_string(check.kind) + " check needs a " + expected + " (the artefact is a " +
                     (spacing ? "ball bar" : "sphere") + ")");
  if (check.kind == CheckKind::kProbingForm) {
    if (result.raw("probing_form").is_null())
      throw InputError(result.where("probing_form") +
                       ": is null: the sphere's certificate states no form deviation, which a "
                       "probing_form check needs (add its \"form\" to the certificate)");
    JsonObjectReader f = reader(result.raw("probing_form"), result.where("probing_form"));
    JsonObjectReader u = reader(f.raw("u_components_mm"), f.where("u_components_mm"));
    JsonObjectReader mc = reader(f.raw("monte_carlo"), f.where("monte_carlo"));
    CheckOutcome o = outcome(check, plan_id, check.id, "probing form error P_F",
                             f.number("value_mm"), f.number("U_value_mm"), f.number("k_value"),
                             check.tolerance, valid && f.boolean("valid"));
    o.record.extras_json =
        Json({{"rule", to_string(check.decision_rule)},
              {"certified_form_mm", f.number("certified_mm")},
              {"u_random_mm", u.number("random")},
              {"u_artefact_mm", u.number("artefact")},
              {"u_calibration_mm", u.number("calibration")},
              {"noise_bias_mm", mc.number("noise_bias_mm")},
              {"rms_mm", f.number("rms_mm")},
              {"points_used", f.number("points_used")},
              {"points_removed", f.number("points_removed")},
              {"acceptance_zone_mm", {o.decision.acceptance_lower, o.decision.acceptance_upper}},
              {"reason", o.reason}})
            .dump();
    return {std::move(o)};
  }
  CheckOutcome o = outcome(check, plan_id, check.id,
                           spacing ? "sphere-spacing error" : "probing size error P_S",
                           q.number("error_mm"), q.number("U_error_mm"), q.number("k_error"),
                           check.tolerance, valid);
  o.record.extras_json = Json({{"rule", to_string(check.decision_rule)},
                               {"en", q.number("en")},
                               {"certified_mm", q.number("certified_mm")},
                               {expected + "_mm", q.number("value_mm")},
                               {"acceptance_zone_mm",
                                {o.decision.acceptance_lower, o.decision.acceptance_upper}},
                               {"reason", o.reason}})
                             .dump();
  return {std::move(o)};
}

std::vector<CheckOutcome> flatness_check_outcomes(const Json& flatness_result,
                                                  const PlanCheck& check,
                                                  const std::string& plan_id,
                                                  const std::string& where) {
  if (check.kind != CheckKind::kFlatnessError)
    throw InputError(where + ": check '" + check.id + "' of kind '" + to_string(check.kind) +
                     "' is not derived from a flatness error evaluation");
  JsonObjectReader result = reader(flatness_result, where);
  const bool valid = reader(result.raw("summary"), result.where("summary")).boolean("valid");
  JsonObjectReader q = reader(result.raw("result"), result.where("result"));
  if (q.string("quantity") != "flatness_measurement_error")
    throw InputError(q.where("quantity") + ": is '" + q.string("quantity") +
                     "', a flatness_error check needs a flatness_measurement_error");
  JsonObjectReader u = reader(q.raw("u_components_mm"), q.where("u_components_mm"));
  JsonObjectReader mc = reader(q.raw("monte_carlo"), q.where("monte_carlo"));
  CheckOutcome o = outcome(check, plan_id, check.id, "flatness measurement error F",
                           q.number("value_mm"), q.number("U_value_mm"), q.number("k_value"),
                           check.tolerance, valid);
  o.record.extras_json =
      Json({{"rule", to_string(check.decision_rule)},
            {"certified_flatness_mm", q.number("certified_mm")},
            {"u_random_mm", u.number("random")},
            {"u_artefact_mm", u.number("artefact")},
            {"noise_bias_mm", mc.number("noise_bias_mm")},
            {"minimum_zone_mm", q.number("minimum_zone_mm")},
            {"points_used", q.number("points_used")},
            {"points_removed", q.number("points_removed")},
            {"acceptance_zone_mm", {o.decision.acceptance_lower, o.decision.acceptance_upper}},
            {"reason", o.reason}})
          .dump();
  return {std::move(o)};
}

}  // namespace tracemet
