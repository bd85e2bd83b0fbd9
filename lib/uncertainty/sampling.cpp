#include "uncertainty/sampling.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/error.h"

namespace tracemet::uncertainty {

namespace {

template <class Matrix, class Vector>
Matrix factor_of(const Matrix& v, Vector* eigenvalues) {
  Eigen::SelfAdjointEigenSolver<Matrix> eig(v);
  if (eig.info() != Eigen::Success || !v.allFinite())
    throw NumericalError("covariance factor: the eigen-decomposition of a " +
                         std::to_string(v.rows()) + " x " + std::to_string(v.cols()) +
                         " covariance failed (non-finite terms?)");
  if (eigenvalues) *eigenvalues = eig.eigenvalues();
  return eig.eigenvectors() * eig.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
}

}  // namespace

Eigen::MatrixXd covariance_factor(const Eigen::MatrixXd& v, Eigen::VectorXd* eigenvalues) {
  return factor_of(v, eigenvalues);
}

Eigen::Matrix3d covariance_factor(const Eigen::Matrix3d& v, Eigen::Vector3d* eigenvalues) {
  return factor_of(v, eigenvalues);
}

Eigen::Matrix3d point_covariance_factor(const Eigen::Matrix3d& v, const std::string& what,
                                        double psd_tolerance) {
  if (!v.allFinite()) throw InputError(what + " has a non-finite covariance term");
  Eigen::Vector3d l;
  const Eigen::Matrix3d f = factor_of(v, &l);
  if (l(0) < -psd_tolerance * std::max(l(2), 0.0) || l(2) < 0.0) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", l(0));
    throw InputError(what + ": covariance is not positive semi-definite (eigenvalue " + buf +
                     " mm²)");
  }
  return f;
}

long long coverage_count(double p, long long m) {
  const double pm = p * static_cast<double>(m);
  const double rounded = std::round(pm);
  if (std::abs(pm - rounded) < 1e-9 * std::max(1.0, pm)) return static_cast<long long>(rounded);
  return static_cast<long long>(std::floor(pm + 0.5));
}

std::pair<long long, long long> symmetric_indices(double p, long long m) {
  const long long q = coverage_count(p, m);
  const long long r = ((m - q) % 2 == 0) ? (m - q) / 2 : (m - q + 1) / 2;  // 1-based
  return {std::max(r - 1, 0LL), std::min(r - 1 + q, m - 1)};
}

}  // namespace tracemet::uncertainty
