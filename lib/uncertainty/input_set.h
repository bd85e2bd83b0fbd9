// The set of input quantities of a model with their joint covariance V(X) (GUM 5.2).
//
// Inputs are scalars (InputQuantity) or joint blocks (JointInput: several named components with a
// full covariance matrix, e.g. a fitted plane normal, a camera's parameters). Scalars may be
// correlated pairwise by a correlation coefficient r (GUM 5.2.2: u(xi, xj) = r·u(xi)·u(xj)).
//
// Covariance validation (validate_covariance, InputSet::validate): symmetric within a relative
// tolerance, positive semi-definite within tolerance (every eigenvalue ≥ −tol·λ_max).
// Rank-deficient matrices are ALLOWED: a unit vector has a rank-2 covariance, a point on a plane
// a rank-2 one, and these are normal inputs. NaN, a negative variance, an asymmetric or an
// indefinite matrix throw InputError naming the block and the offending entry or eigenvalue.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "uncertainty/input_quantity.h"

namespace tracemet::uncertainty {

struct CovarianceTolerance {
  // |V(i,j) − V(j,i)| ≤ symmetry·max(√(V(i,i)·V(j,j)), tiny): relative to the entries' scale.
  double symmetry = 1e-9;
  // Smallest eigenvalue ≥ −psd·λ_max: rounding in a computed covariance leaves tiny negatives.
  double psd = 1e-9;
};

// Throws InputError "<what>: ..." if `covariance` (square, with `names.size()` rows) is not a
// valid covariance: NaN/inf entry (names it), negative variance, asymmetric pair, negative
// eigenvalue beyond tolerance (states it and the components that carry it).
void validate_covariance(const Eigen::MatrixXd& covariance, const std::vector<std::string>& names,
                         const std::string& what, const CovarianceTolerance& tolerance = {});

// A block of inputs with a full covariance matrix (component order = names order). Monte Carlo
// samples it as a multivariate normal, or as a multivariate t with `dof` (JCGM 101 6.4.8/6.4.9)
// when distribution is kStudentT (then covariance is the scale matrix S/n, as for a scalar t).
struct JointInput {
  std::string name;  // block name, used in error messages
  std::vector<std::string> component_names;
  Eigen::VectorXd estimates;
  Eigen::MatrixXd covariance;  // units: products of the components' units
  double dof = kInfiniteDof;   // ν of every component's u
  DistributionKind distribution = DistributionKind::kNormal;  // kNormal or kStudentT

  // Sizes, names, finite estimates, dof, distribution and validate_covariance().
  void validate(const CovarianceTolerance& tolerance = {}) const;
};

// Several quantities observed simultaneously, n readings each (readings[q][k] = reading k of
// quantity q): means, covariance of the means s(q̄i, q̄j) = Σ_k (q_ik − q̄i)(q_jk − q̄j)/(n(n−1))
// (GUM 5.2.3 eq 17), ν = n − 1, multivariate t for Monte Carlo. Needs n ≥ 2 and equal counts.
[[nodiscard]] JointInput from_joint_observations(const std::string& block_name,
                                                 const std::vector<std::string>& names,
                                                 const std::vector<std::vector<double>>& readings);

class InputSet {
 public:
  // Each throws InputError for an invalid quantity or block, or a name already present.
  void add(const InputQuantity& quantity);
  void add(const JointInput& block);
  // Correlation coefficient of two scalar inputs (|r| ≤ 1). Components of a joint block take their
  // correlation from its covariance; setting one here throws.
  void set_correlation(const std::string& a, const std::string& b, double r);

  [[nodiscard]] int size() const { return static_cast<int>(quantities_.size()); }
  [[nodiscard]] bool contains(const std::string& name) const { return index_of(name) >= 0; }
  // Index in insertion order, −1 if absent.
  [[nodiscard]] int index_of(const std::string& name) const;
  // The quantity of a scalar input or of a block component (u = √V(i,i), the block's dof and
  // distribution). Throws InputError for an unknown name.
  [[nodiscard]] const InputQuantity& quantity(const std::string& name) const;
  [[nodiscard]] const std::vector<InputQuantity>& quantities() const { return quantities_; }
  // Name of the joint block a component belongs to, "" for a scalar input.
  [[nodiscard]] const std::string& block_of(const std::string& name) const;

  // Estimates and covariance in the order of `names` (a model's input names). Throws InputError
  // for a name that is not an input, and for an input that is not in `names` (an unused input is
  // almost always a misspelt one).
  [[nodiscard]] Eigen::VectorXd estimates(const std::vector<std::string>& names) const;
  [[nodiscard]] Eigen::MatrixXd covariance(const std::vector<std::string>& names) const;

  // The whole V(X) is PSD within tolerance (pairwise correlations can make it indefinite even
  // when every r is in [−1, 1]); throws InputError naming the inputs of the negative eigenvalue.
  void validate(const CovarianceTolerance& tolerance = {}) const;

 private:
  void check_new_name(const std::string& name) const;
  std::vector<InputQuantity> quantities_;
  std::vector<std::string> block_;  // per quantity: owning block name or ""
  Eigen::MatrixXd covariance_;      // insertion order
};

}  // namespace tracemet::uncertainty
