#include "uncertainty/input_set.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include "core/error.h"

namespace tracemet::uncertainty {

namespace {
std::string entry_name(const std::vector<std::string>& names, int i, int j) {
  std::ostringstream s;
  s << "(" << i << "," << j << ") ['" << names[i] << "', '" << names[j] << "']";
  return s.str();
}
}  // namespace

void validate_covariance(const Eigen::MatrixXd& v, const std::vector<std::string>& names,
                         const std::string& what, const CovarianceTolerance& tolerance) {
  const int n = static_cast<int>(names.size());
  if (v.rows() != n || v.cols() != n) {
    std::ostringstream s;
    s << what << ": covariance is " << v.rows() << "x" << v.cols() << ", expected " << n << "x" << n
      << " (one row per component)";
    throw InputError(s.str());
  }
  if (n == 0) return;  // nothing to check (and no eigenvalues to take)
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      if (!std::isfinite(v(i, j)))
        throw InputError(what + ": covariance entry " + entry_name(names, i, j) +
                         " is not a finite number");
  for (int i = 0; i < n; ++i)
    if (v(i, i) < 0.0) {
      std::ostringstream s;
      s << what << ": variance of '" << names[i] << "' is negative (" << v(i, i) << ")";
      throw InputError(s.str());
    }
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      const double scale = std::max(std::sqrt(v(i, i) * v(j, j)), 1e-300);
      if (std::abs(v(i, j) - v(j, i)) > tolerance.symmetry * scale) {
        std::ostringstream s;
        s << what << ": covariance is not symmetric at " << entry_name(names, i, j) << ": "
          << v(i, j) << " vs " << v(j, i);
        throw InputError(s.str());
      }
      if (v(i, i) == 0.0 || v(j, j) == 0.0) {
        if (v(i, j) != 0.0)
          throw InputError(what + ": covariance entry " + entry_name(names, i, j) +
                           " is non-zero while one of the variances is zero (not positive "
                           "semi-definite)");
      }
    }
  // PSD test on the correlation-scaled matrix, so that components in different units (mm, rad,
  // 1e-12 mm² next to 1 rad²) are judged alike.
  Eigen::VectorXd scale(n);
  for (int i = 0; i < n; ++i) scale(i) = v(i, i) > 0.0 ? 1.0 / std::sqrt(v(i, i)) : 0.0;
  const Eigen::MatrixXd sym = 0.5 * (v + v.transpose());
  const Eigen::MatrixXd r = scale.asDiagonal() * sym * scale.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(r);
  if (eig.info() != Eigen::Success)
    throw NumericalError(what + ": eigen-decomposition of the covariance failed");
  const double lambda_max = std::max(eig.eigenvalues().maxCoeff(), 0.0);
  const double lambda_min = eig.eigenvalues().minCoeff();
  if (lambda_min < -tolerance.psd * std::max(lambda_max, 1.0)) {
    const Eigen::VectorXd dir = eig.eigenvectors().col(0);
    std::ostringstream s;
    s << what << ": covariance is not positive semi-definite: its correlation matrix has "
      << "eigenvalue " << lambda_min << " (largest " << lambda_max << ", tolerance "
      << tolerance.psd << "), along";
    for (int i = 0; i < n; ++i)
      if (std::abs(dir(i)) > 0.1) s << " '" << names[i] << "' (" << dir(i) << ")";
    s << "; check the correlations or the matrix entries";
    throw InputError(s.str());
  }
}

void JointInput::validate(const CovarianceTolerance& tolerance) const {
  const std::string where = "joint input '" + name + "'";
  require(!name.empty(), "joint input", "name must not be empty");
  const int n = static_cast<int>(component_names.size());
  require(n > 0, where, "has no components");
  std::set<std::string> seen;
  for (const auto& c : component_names) {
    require(!c.empty(), where, "a component name is empty");
    require(seen.insert(c).second, where, "component '" + c + "' appears twice");
  }
  require(estimates.size() == n, where,
          "estimates has " + std::to_string(estimates.size()) + " values for " + std::to_string(n) +
              " components");
  for (int i = 0; i < n; ++i)
    require(std::isfinite(estimates(i)), where,
            "estimate of '" + component_names[i] + "' must be finite");
  if (!(dof > 0.0)) {
    std::ostringstream s;
    s << "dof must be > 0 or infinite (got " << dof << ")";
    throw InputError(where + ": " + s.str());
  }
  require(distribution == DistributionKind::kNormal || distribution == DistributionKind::kStudentT,
          where, "a joint input is normal or student_t (got " + to_string(distribution) + ")");
  if (distribution == DistributionKind::kStudentT)
    require(std::isfinite(dof), where, "a student_t joint input needs finite dof > 0");
  validate_covariance(covariance, component_names, where, tolerance);
}

JointInput from_joint_observations(const std::string& block_name,
                                   const std::vector<std::string>& names,
                                   const std::vector<std::vector<double>>& readings) {
  const std::string where = "joint input '" + block_name + "'";
  const int m = static_cast<int>(names.size());
  require(static_cast<int>(readings.size()) == m, where,
          "readings has " + std::to_string(readings.size()) + " series for " + std::to_string(m) +
              " quantities");
  require(m > 0, where, "has no quantities");
  const std::size_t n = readings[0].size();
  require(n >= 2, where, "a Type A evaluation needs at least 2 readings per quantity");
  Eigen::MatrixXd q(m, n);
  for (int i = 0; i < m; ++i) {
    require(readings[i].size() == n, where,
            "quantity '" + names[i] + "' has " + std::to_string(readings[i].size()) +
                " readings, '" + names[0] + "' has " + std::to_string(n) +
                " (simultaneous observations come in equal numbers)");
    for (std::size_t k = 0; k < n; ++k) {
      require(std::isfinite(readings[i][k]), where,
              "reading " + std::to_string(k) + " of '" + names[i] + "' is not a finite number");
      q(i, static_cast<Eigen::Index>(k)) = readings[i][k];
    }
  }
  JointInput block;
  block.name = block_name;
  block.component_names = names;
  block.estimates = q.rowwise().mean();
  const Eigen::MatrixXd centred = q.colwise() - block.estimates;
  const double nd = static_cast<double>(n);
  block.covariance = centred * centred.transpose() / (nd * (nd - 1.0));  // GUM eq 17
  block.dof = nd - 1.0;
  block.distribution = DistributionKind::kStudentT;
  block.validate();
  return block;
}

void InputSet::check_new_name(const std::string& name) const {
  require(index_of(name) < 0, "input '" + name + "'", "is defined twice");
}

int InputSet::index_of(const std::string& name) const {
  for (std::size_t i = 0; i < quantities_.size(); ++i)
    if (quantities_[i].name == name) return static_cast<int>(i);
  return -1;
}

void InputSet::add(const InputQuantity& quantity) {
  quantity.validate();
  check_new_name(quantity.name);
  const int n = size();
  quantities_.push_back(quantity);
  block_.emplace_back();
  Eigen::MatrixXd grown = Eigen::MatrixXd::Zero(n + 1, n + 1);
  grown.topLeftCorner(n, n) = covariance_;
  grown(n, n) = quantity.standard_uncertainty * quantity.standard_uncertainty;
  covariance_ = grown;
}

void InputSet::add(const JointInput& block) {
  block.validate();
  for (const auto& c : block.component_names) check_new_name(c);
  for (const auto& q : quantities_)
    require(q.name != block.name, "joint input '" + block.name + "'",
            "its name is already an input name");
  const int n = size();
  const int m = static_cast<int>(block.component_names.size());
  for (int i = 0; i < m; ++i) {
    InputQuantity q;
    q.name = block.component_names[i];
    q.estimate = block.estimates(i);
    q.standard_uncertainty = std::sqrt(block.covariance(i, i));
    q.dof = block.dof;
    q.distribution.kind = block.distribution;
    quantities_.push_back(q);
    block_.push_back(block.name);
  }
  Eigen::MatrixXd grown = Eigen::MatrixXd::Zero(n + m, n + m);
  grown.topLeftCorner(n, n) = covariance_;
  grown.bottomRightCorner(m, m) = 0.5 * (block.covariance + block.covariance.transpose());
  covariance_ = grown;
}

void InputSet::set_correlation(const std::string& a, const std::string& b, double r) {
  const std::string where = "correlation('" + a + "', '" + b + "')";
  const int i = index_of(a), j = index_of(b);
  require(i >= 0, where, "'" + a + "' is not an input");
  require(j >= 0, where, "'" + b + "' is not an input");
  require(i != j, where, "an input's correlation with itself is 1 by definition");
  require(std::isfinite(r) && std::abs(r) <= 1.0, where, "r must be in [-1, 1]");
  require(block_[i].empty() || block_[i] != block_[j], where,
          "both are components of joint input '" + block_[i] +
              "': their correlation comes from its covariance");
  const double c = r * quantities_[i].standard_uncertainty * quantities_[j].standard_uncertainty;
  covariance_(i, j) = c;
  covariance_(j, i) = c;
}

const InputQuantity& InputSet::quantity(const std::string& name) const {
  const int i = index_of(name);
  require(i >= 0, "input '" + name + "'", "is not defined");
  return quantities_[i];
}

const std::string& InputSet::block_of(const std::string& name) const {
  const int i = index_of(name);
  require(i >= 0, "input '" + name + "'", "is not defined");
  return block_[i];
}

namespace {
std::vector<int> indices_for(const InputSet& set, const std::vector<std::string>& names) {
  std::vector<int> idx;
  std::set<std::string> wanted;
  for (const auto& n : names) {
    const int i = set.index_of(n);
    require(i >= 0, "model input '" + n + "'", "is not defined in the input set");
    require(wanted.insert(n).second, "model input '" + n + "'", "is listed twice");
    idx.push_back(i);
  }
  for (const auto& q : set.quantities())
    require(wanted.count(q.name) > 0, "input '" + q.name + "'",
            "is not used by the model (misspelt?)");
  return idx;
}
}  // namespace

Eigen::VectorXd InputSet::estimates(const std::vector<std::string>& names) const {
  const auto idx = indices_for(*this, names);
  Eigen::VectorXd x(static_cast<Eigen::Index>(idx.size()));
  for (std::size_t k = 0; k < idx.size(); ++k) x(k) = quantities_[idx[k]].estimate;
  return x;
}

Eigen::MatrixXd InputSet::covariance(const std::vector<std::string>& names) const {
  const auto idx = indices_for(*this, names);
  const auto n = static_cast<Eigen::Index>(idx.size());
  Eigen::MatrixXd v(n, n);
  for (Eigen::Index a = 0; a < n; ++a)
    for (Eigen::Index b = 0; b < n; ++b) v(a, b) = covariance_(idx[a], idx[b]);
  return v;
}

void InputSet::validate(const CovarianceTolerance& tolerance) const {
  std::vector<std::string> names;
  for (const auto& q : quantities_) names.push_back(q.name);
  validate_covariance(covariance_, names, "inputs (with their correlations)", tolerance);
}

}  // namespace tracemet::uncertainty
