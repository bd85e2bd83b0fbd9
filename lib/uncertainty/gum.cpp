#include "uncertainty/gum.h"

#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <boost/math/distributions/students_t.hpp>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>

#include "core/error.h"
#include "uncertainty/groups.h"

namespace tracemet::uncertainty {

void GumOptions::validate() const {
  require(coverage_probability > 0.0 && coverage_probability < 1.0,
          "GumOptions.coverage_probability", "must be in (0, 1)");
  require(std::isfinite(jacobian_cross_check_tolerance) && jacobian_cross_check_tolerance > 0.0,
          "GumOptions.jacobian_cross_check_tolerance", "must be finite and > 0");
  require(negligible_contribution_ratio >= 0.0 && negligible_contribution_ratio < 1.0,
          "GumOptions.negligible_contribution_ratio", "must be in [0, 1)");
  require(covariance_tolerance.symmetry >= 0.0 && covariance_tolerance.psd >= 0.0,
          "GumOptions.covariance_tolerance", "tolerances must be >= 0");
}

double welch_satterthwaite(const std::vector<double>& contributions,
                           const std::vector<double>& dofs) {
  require(contributions.size() == dofs.size(), "welch_satterthwaite",
          "one dof per contribution is needed");
  double variance = 0.0, denominator = 0.0;
  for (std::size_t i = 0; i < dofs.size(); ++i) {
    require(dofs[i] > 0.0, "welch_satterthwaite", "every dof must be > 0");
    const double u2 = contributions[i] * contributions[i];
    variance += u2;
    if (std::isfinite(dofs[i])) denominator += u2 * u2 / dofs[i];
  }
  if (denominator == 0.0) return kInfiniteDof;
  return variance * variance / denominator;
}

double coverage_factor(double coverage_probability, double dof) {
  require(coverage_probability > 0.0 && coverage_probability < 1.0, "coverage_factor",
          "coverage probability must be in (0, 1)");
  require(dof > 0.0, "coverage_factor", "degrees of freedom must be > 0");
  const double q = 0.5 * (1.0 + coverage_probability);
  if (!std::isfinite(dof)) return boost::math::quantile(boost::math::normal_distribution<>(), q);
  return boost::math::quantile(boost::math::students_t_distribution<>(dof), q);
}

namespace {

// Third derivatives T(i, j) = ∂³f_k/∂x_i∂x_j² for every output k, by central differences of the
// AD Hessian along x_j.
std::vector<Eigen::MatrixXd> third_derivatives(const Model& model, const Eigen::VectorXd& x,
                                               const Eigen::VectorXd& u) {
  const int n = model.num_inputs(), m = model.num_outputs();
  std::vector<Eigen::MatrixXd> t(m, Eigen::MatrixXd::Zero(n, n));
  const double cbrt_eps = std::cbrt(std::numeric_limits<double>::epsilon());
  for (int j = 0; j < n; ++j) {
    if (u(j) == 0.0) continue;  // multiplied by u²(x_j) = 0
    const double h = cbrt_eps * std::max(std::abs(x(j)), u(j));
    Eigen::VectorXd xp = x, xm = x;
    xp(j) += h;
    xm(j) -= h;
    const double step = xp(j) - xm(j);
    const auto hp = model.hessians_automatic(xp);
    const auto hm = model.hessians_automatic(xm);
    for (int k = 0; k < m; ++k) t[k].col(j) = (hp[k].col(j) - hm[k].col(j)) / step;
  }
  return t;
}

}  // namespace

namespace {

// Output k exactly unchanged when input i alone moves by ±3u(x_i) (false if the model cannot be
// evaluated there).
bool unchanged_at_3u(const Model& model, const Eigen::VectorXd& x, const Eigen::VectorXd& u, int i,
                     int k) {
  Eigen::VectorXd y0(model.num_outputs()), y(model.num_outputs());
  if (!model.evaluate_raw(x.data(), y0.data())) return false;
  for (const double sign : {-3.0, 3.0}) {
    Eigen::VectorXd xs = x;
    xs(i) += sign * u(i);
    if (!model.evaluate_raw(xs.data(), y.data()) || y(k) != y0(k)) return false;
  }
  return true;
}

}  // namespace

GumResult propagate(const Model& model, const InputSet& inputs, const GumOptions& options) {
  options.validate();
  inputs.validate(options.covariance_tolerance);
  GumResult r;
  r.options = options;
  r.input_names = model.input_names();
  r.output_names = model.output_names();
  r.input_estimates = inputs.estimates(r.input_names);
  r.input_covariance = inputs.covariance(r.input_names);
  const int n = model.num_inputs(), m = model.num_outputs();
  const Eigen::VectorXd& x = r.input_estimates;
  const Eigen::MatrixXd& v = r.input_covariance;
  Eigen::VectorXd u(n);
  for (int i = 0; i < n; ++i) u(i) = std::sqrt(v(i, i));

  r.output_estimates = model.evaluate(x);
  const bool automatic = options.jacobian == JacobianMethod::kAutomatic;
  r.jacobian = automatic ? model.jacobian_automatic(x) : model.jacobian_central_difference(x, u);
  r.summary.jacobian_method = automatic ? "automatic" : "central_difference";
  r.output_covariance = r.jacobian * v * r.jacobian.transpose();
  r.output_covariance = 0.5 * (r.output_covariance + r.output_covariance.transpose());

  if (options.cross_check_jacobian) {
    const Eigen::MatrixXd other =
        automatic ? model.jacobian_central_difference(x, u) : model.jacobian_automatic(x);
    double worst = 0.0;
    for (int k = 0; k < m; ++k) {
      const double uc = std::sqrt(std::max(r.output_covariance(k, k), 0.0));
      for (int i = 0; i < n; ++i) {
        const double diff = std::abs(other(k, i) - r.jacobian(k, i));
        // In contribution units when they exist, else relative to the sensitivity.
        const double d =
            uc > 0.0 ? diff * u(i) / uc : diff / std::max(std::abs(r.jacobian(k, i)), 1.0);
        worst = std::max(worst, d);
      }
    }
    r.summary.jacobian_cross_checked = true;
    r.summary.jacobian_max_difference = worst;
    if (worst > options.jacobian_cross_check_tolerance) {
      std::ostringstream s;
      s << "automatic and finite-difference Jacobians differ by " << worst
        << " (in units of u_c) > jacobian_cross_check_tolerance "
        << options.jacobian_cross_check_tolerance;
      r.summary.warnings.push_back(s.str());
    }
  }

  // Second-order terms (GUM 5.1.2 note). The Hessians are also what tells an input that y does
  // not depend on from one that first order cannot see (below); computed at most once.
  std::vector<Eigen::MatrixXd> hessians;
  Eigen::VectorXd second_order = Eigen::VectorXd::Zero(m);
  if (options.second_order_terms) {
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j)
        if (v(i, j) != 0.0)
          throw InputError(
              "GumOptions.second_order_terms: the GUM 5.1.2 formula needs "
              "uncorrelated inputs, but '" +
              r.input_names[i] + "' and '" + r.input_names[j] +
              "' are correlated; use Monte Carlo instead");
    for (int i = 0; i < n; ++i) {
      const auto kind = inputs.quantity(r.input_names[i]).distribution.kind;
      if (kind != DistributionKind::kNormal && u(i) > 0.0)
        r.summary.warnings.push_back("second-order terms assume normal inputs; '" +
                                     r.input_names[i] + "' is " + to_string(kind));
    }
    hessians = model.hessians_automatic(x);
    const auto thirds = third_derivatives(model, x, u);
    for (int k = 0; k < m; ++k) {
      double s = 0.0;
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          const double h = hessians[k](i, j);
          s += (0.5 * h * h + r.jacobian(k, i) * thirds[k](i, j)) * v(i, i) * v(j, j);
        }
      second_order(k) = s;
      if (r.output_covariance(k, k) + s < 0.0)
        throw NumericalError("output '" + r.output_names[k] +
                             "': the second-order terms make the variance negative (" +
                             std::to_string(s) +
                             "); the model is too non-linear for the "
                             "GUM framework here, use Monte Carlo");
    }
  }

  const auto groups = correlated_groups(v);
  r.budgets.resize(m);
  for (int k = 0; k < m; ++k) {
    OutputBudget& b = r.budgets[k];
    b.output = r.output_names[k];
    b.estimate = r.output_estimates(k);
    const double var1 = std::max(r.output_covariance(k, k), 0.0);
    b.first_order_uncertainty = std::sqrt(var1);
    b.second_order_variance = second_order(k);
    b.standard_uncertainty = std::sqrt(var1 + second_order(k));
    if (!std::isfinite(b.standard_uncertainty))
      throw NumericalError("output '" + b.output +
                           "': the combined variance is not finite (it overflows the double "
                           "range: check the units and magnitudes of the inputs)");
    const double uc1 = b.first_order_uncertainty;
    for (int i = 0; i < n; ++i) {
      const InputQuantity& q = inputs.quantity(r.input_names[i]);
      BudgetEntry e;
      e.input = q.name;
      e.estimate = x(i);
      e.standard_uncertainty = u(i);
      e.dof = q.dof;
      e.distribution = q.distribution.kind;
      e.sensitivity = r.jacobian(k, i);
      e.contribution = e.sensitivity * u(i);
      e.variance_share = var1 > 0.0 ? e.contribution * e.contribution / var1 : 0.0;
      e.negligible_first_order =
          u(i) > 0.0 && std::abs(e.contribution) <= options.negligible_contribution_ratio * uc1;
      // An exactly zero sensitivity whose Hessian row is exactly zero too is an input that y does
      // not depend on (another output's input, e.g. the other steps of a step master): nothing
      // is hidden from first order there, so it is not flagged. A zero c_i with a non-zero
      // second derivative is the GUM H.1 case the flag exists for.
      // y = x³ at 0 has both zero too, so y must also be exactly unchanged at x_i ± 3u(x_i).
      if (e.negligible_first_order && e.sensitivity == 0.0) {
        if (hessians.empty()) hessians = model.hessians_automatic(x);
        if ((hessians[k].row(i).array() == 0.0).all() && unchanged_at_3u(model, x, u, i, k)) {
          e.negligible_first_order = false;
          e.independent = true;
        }
      }
      if (e.negligible_first_order) b.negligible_inputs.push_back(q.name);
      b.entries.push_back(e);
    }
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) {
        if (v(i, j) == 0.0) continue;
        CrossTerm c;
        c.input_a = r.input_names[i];
        c.input_b = r.input_names[j];
        c.correlation = v(i, j) / (u(i) * u(j));
        c.value = 2.0 * r.jacobian(k, i) * r.jacobian(k, j) * v(i, j);
        c.variance_share = var1 > 0.0 ? c.value / var1 : 0.0;
        b.cross_terms.push_back(c);
      }
    if (!b.negligible_inputs.empty()) {
      std::string names;
      for (const auto& s : b.negligible_inputs) names += (names.empty() ? "'" : ", '") + s + "'";
      r.summary.warnings.push_back(
          "output '" + b.output + "': " + names +
          " have non-zero uncertainty but (almost) no first-order sensitivity; their effect is "
          "invisible to the law of propagation: check with Monte Carlo or second-order terms");
    }

    // Welch–Satterthwaite over the groups of correlated inputs (see gum.h).
    double denominator = 0.0;
    for (const auto& g : groups) {
      double var_g = 0.0, dof_g = kInfiniteDof;
      for (int i : g) {
        for (int j : g) var_g += r.jacobian(k, i) * r.jacobian(k, j) * v(i, j);
        if (r.jacobian(k, i) * u(i) != 0.0)
          dof_g = std::min(dof_g, inputs.quantity(r.input_names[i]).dof);
      }
      var_g = std::max(var_g, 0.0);
      if (std::isfinite(dof_g)) denominator += var_g * var_g / dof_g;
    }
    b.effective_dof = denominator > 0.0 ? var1 * var1 / denominator : kInfiniteDof;
    b.effective_dof_floor =
        std::isfinite(b.effective_dof) ? std::floor(b.effective_dof) : kInfiniteDof;
    b.coverage_dof =
        options.dof_rounding == DofRounding::kFloor ? b.effective_dof_floor : b.effective_dof;
    if (!(b.coverage_dof >= 1.0)) {
      b.coverage_dof = b.effective_dof;
      r.summary.warnings.push_back("output '" + b.output +
                                   "': nu_eff = " + std::to_string(b.effective_dof) +
                                   " < 1, k is computed with the unrounded value");
    }
    b.coverage_probability = options.coverage_probability;
    b.coverage_factor = coverage_factor(options.coverage_probability, b.coverage_dof);
    b.expanded_uncertainty = b.coverage_factor * b.standard_uncertainty;
  }

  // Second-order variances enter the output covariance's diagonal only.
  for (int k = 0; k < m; ++k) r.output_covariance(k, k) += second_order(k);
  r.output_correlation = Eigen::MatrixXd::Identity(m, m);
  for (int a = 0; a < m; ++a)
    for (int b = 0; b < m; ++b) {
      if (a == b) continue;
      const double s = std::sqrt(r.output_covariance(a, a) * r.output_covariance(b, b));
      r.output_correlation(a, b) = s > 0.0 ? r.output_covariance(a, b) / s : 0.0;
    }
  r.summary.run = true;
  return r;
}

}  // namespace tracemet::uncertainty
