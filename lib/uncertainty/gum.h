// The GUM uncertainty framework (JCGM 100:2008): law of propagation of uncertainty, budgets,
// effective degrees of freedom and expanded uncertainty.
//
// Propagation (GUM 5.1, 5.2; JCGM 102 6.2.1.3): y = f(x), V(y) = J·V(x)·Jᵀ with J = ∂f/∂x at the
// input estimates (automatic differentiation by default).
//
// Budget of each output y (all in the unit of y unless stated):
//   sensitivity c_i = ∂f/∂x_i (unit of y per unit of x_i), signed;
//   contribution u_i(y) = c_i·u(x_i), signed (its sign says in which direction x_i pushes y);
//   share = u_i(y)² / u_c²(y) ∈ [0, 1];
//   cross terms: for every correlated pair i < j, 2·c_i·c_j·u(x_i, x_j) and its share (may be
//   negative). The shares of all entries and cross terms sum to 1 (first-order variance).
//   An input with u(x_i) > 0 whose |u_i(y)| ≤ negligible_contribution_ratio·u_c(y) is flagged:
//   first order cannot see it (e.g. GUM H.1's θ and α_s); check with Monte Carlo or the
//   second-order terms. Not flagged (BudgetEntry::independent) when c_i and the whole Hessian
//   row i of y are exactly 0 and y is exactly unchanged at x_i ± 3u(x_i): another output's
//   input (y = x³ at 0 keeps its flag).
//
// Second-order terms (GUM 5.1.2 note, eq 10 note), optional: for uncorrelated inputs
//   u_c² += Σ_i Σ_j [½(∂²f/∂x_i∂x_j)² + ∂f/∂x_i·∂³f/∂x_i∂x_j²]·u²(x_i)·u²(x_j).
// The formula assumes normal inputs: other shapes are used with a warning in the summary.
// Second derivatives by nested Jets (exact); third derivatives by central differences of the AD
// Hessian (step ∛ε·max(|x_j|, u(x_j))). Correlated inputs are rejected (InputError). For vector
// outputs the second-order term is added to each variance only; covariances stay first order.
//
// Effective degrees of freedom (Welch–Satterthwaite, GUM G.4.1 eq G.2b), computed from the
// first-order budget, ν_eff = u_c⁴ / Σ_g u_g(y)⁴/ν_g, not rounded internally. Correlated inputs
// (joint blocks, correlation coefficients; connected through any non-zero covariance) form one
// group g with u_g²(y) = Σ_{i,j∈g} c_i·c_j·u(x_i,x_j) and ν_g = the smallest ν of the group's
// contributing inputs: the conservative choice (Willink 2007 gives a sharper value in special
// cases; G.2b itself holds only for independent contributions). Uncorrelated inputs are their
// own group, so for them this is exactly G.2b.
// Coverage factor k_p = t_{(1+p)/2}(ν) from Boost.Math, ν = ⌊ν_eff⌋ (GUM G.4.1 truncation,
// DofRounding::kFloor, default) or ν_eff itself (kNone); normal quantile for infinite ν.
// Expanded uncertainty U_p = k_p·u_c; coverage interval y ± U_p (GUM 6.2).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "uncertainty/input_set.h"
#include "uncertainty/model.h"

namespace tracemet::uncertainty {

enum class JacobianMethod { kAutomatic, kCentralDifference };
enum class DofRounding { kFloor, kNone };

struct GumOptions {
  // Coverage probability p of the expanded uncertainty, in (0, 1). 0.95 or 0.99 usually.
  double coverage_probability = 0.95;
  // How J is obtained. kCentralDifference exists for models that cannot be templated; it is an
  // approximation (O(h²)), use it as a cross-check.
  JacobianMethod jacobian = JacobianMethod::kAutomatic;
  // Also compute J by the other method and report the largest difference, expressed as
  // |ΔJ_ki|·u(x_i)/u_c(y_k), in the summary; a warning when above the tolerance below.
  bool cross_check_jacobian = false;
  double jacobian_cross_check_tolerance = 1e-6;
  // Add the second-order terms (see above). Needs uncorrelated inputs.
  bool second_order_terms = false;
  // ν used for k_p: ⌊ν_eff⌋ as GUM G.4.1 does, or ν_eff unrounded.
  DofRounding dof_rounding = DofRounding::kFloor;
  // Flag an input whose |c_i·u(x_i)| ≤ ratio·u_c(y) while u(x_i) > 0. In [0, 1).
  double negligible_contribution_ratio = 1e-4;
  CovarianceTolerance covariance_tolerance;

  // Throws InputError "GumOptions.<field>: ..." for an out-of-range value.
  void validate() const;
};

struct BudgetEntry {
  std::string input;
  double estimate = 0.0;
  double standard_uncertainty = 0.0;  // u(x_i)
  double dof = kInfiniteDof;
  DistributionKind distribution = DistributionKind::kNormal;
  double sensitivity = 0.0;     // c_i = ∂f/∂x_i
  double contribution = 0.0;    // u_i(y) = c_i·u(x_i), signed
  double variance_share = 0.0;  // u_i(y)²/u_c²(y) (first order); 0 if u_c = 0
  bool negligible_first_order = false;
  // ∂f/∂x_i and every ∂²f/∂x_i∂x_j are exactly 0 at x and y(x ± 3u(x_i)·e_i) = y(x) exactly:
  // y does not depend on x_i, so x_i is listed with a zero contribution but not flagged.
  bool independent = false;
};

struct CrossTerm {
  std::string input_a, input_b;
  double correlation = 0.0;     // r(x_a, x_b)
  double value = 0.0;           // 2·c_a·c_b·u(x_a, x_b), unit of y²
  double variance_share = 0.0;  // value / u_c²(y) (first order), may be negative
};

struct OutputBudget {
  std::string output;
  double estimate = 0.0;                      // y = f(x)
  double first_order_uncertainty = 0.0;       // √(J V Jᵀ)_kk
  double second_order_variance = 0.0;         // 0 unless GumOptions::second_order_terms
  double standard_uncertainty = 0.0;          // u_c(y): first order (+ second order if on)
  double effective_dof = kInfiniteDof;        // ν_eff, unrounded
  double effective_dof_floor = kInfiniteDof;  // ⌊ν_eff⌋ (GUM G.4.1)
  double coverage_dof = kInfiniteDof;         // ν that k_p was computed with
  double coverage_probability = 0.95;
  double coverage_factor = 0.0;                // k_p
  double expanded_uncertainty = 0.0;           // U_p = k_p·u_c
  std::vector<BudgetEntry> entries;            // model input order
  std::vector<CrossTerm> cross_terms;          // correlated pairs, i < j in model order
  std::vector<std::string> negligible_inputs;  // names with negligible_first_order
};

struct GumSummary {
  bool run = false;
  std::string jacobian_method = "not run";  // "automatic" or "central_difference"
  bool jacobian_cross_checked = false;
  double jacobian_max_difference = 0.0;  // see GumOptions::cross_check_jacobian
  std::vector<std::string> warnings;
};

struct GumResult {
  std::vector<std::string> input_names, output_names;
  Eigen::VectorXd input_estimates;
  Eigen::MatrixXd input_covariance;
  Eigen::VectorXd output_estimates;
  Eigen::MatrixXd jacobian;            // outputs × inputs
  Eigen::MatrixXd output_covariance;   // first order J V Jᵀ (diagonal + second order if on)
  Eigen::MatrixXd output_correlation;  // 1 on the diagonal; 0 where an output has u = 0
  std::vector<OutputBudget> budgets;   // one per output
  GumSummary summary;
  GumOptions options;
};

// Propagates the inputs through the model. Throws InputError for invalid options, inputs that
// do not match the model's input names, an invalid joint covariance, or second-order terms with
// correlated inputs; NumericalError if the model or its derivatives are not finite at x or the
// second-order variance makes u_c² negative.
[[nodiscard]] GumResult propagate(const Model& model, const InputSet& inputs,
                                  const GumOptions& options = {});

// ν_eff by Welch–Satterthwaite over independent components u_i(y) with ν_i (GUM G.2b);
// components with infinite ν contribute nothing; infinite when all do. Throws InputError for
// mismatched sizes or ν ≤ 0.
[[nodiscard]] double welch_satterthwaite(const std::vector<double>& contributions,
                                         const std::vector<double>& dofs);

// k_p = t_{(1+p)/2}(ν) (Boost.Math students_t; normal quantile for infinite ν). ν > 0, p ∈ (0, 1),
// else InputError.
[[nodiscard]] double coverage_factor(double coverage_probability, double dof);

}  // namespace tracemet::uncertainty
