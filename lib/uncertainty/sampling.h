// Building blocks of the Monte Carlo method (JCGM 101) shared by run_monte_carlo
// (monte_carlo.h) and the evaluations that run their own trials on a point cloud
// (evaluate/flatness): the factor that turns independent standard normals into correlated
// ones, and the indices of the probabilistically symmetric coverage interval.
#pragma once

#include <Eigen/Core>
#include <string>
#include <utility>

namespace tracemet::uncertainty {

// F = Q·√max(Λ, 0) with V = Q·Λ·Qᵀ the eigen-decomposition of the symmetric covariance V, so
// that F·z (z independent standard normals) has covariance V: valid for rank-deficient V, where
// a Cholesky factor does not exist; negative eigenvalues (rounding, or a V that is not positive
// semi-definite) are set to 0, so callers check `eigenvalues` (ascending, before clamping) against
// their PSD tolerance. NumericalError if the decomposition fails (e.g. a non-finite V).
[[nodiscard]] Eigen::MatrixXd covariance_factor(const Eigen::MatrixXd& v,
                                                Eigen::VectorXd* eigenvalues = nullptr);
// The same for a 3 × 3 covariance (a point's), without allocation.
[[nodiscard]] Eigen::Matrix3d covariance_factor(const Eigen::Matrix3d& v,
                                                Eigen::Vector3d* eigenvalues = nullptr);

// covariance_factor of a point's covariance that must be positive semi-definite, for sampling
// its noise: InputError "<what>: has a non-finite covariance term" or "<what>: covariance is not
// positive semi-definite (eigenvalue ... mm²)" when its smallest eigenvalue is below
// −psd_tolerance·λ_max (float rounding of a PLY's covariance stays above the default).
[[nodiscard]] Eigen::Matrix3d point_covariance_factor(const Eigen::Matrix3d& v,
                                                      const std::string& what,
                                                      double psd_tolerance = 1e-6);

// q of JCGM 101 §7.7.1 for M trials and coverage probability p: pM if it is an integer (to
// 1e-9 relative), else ⌊pM + ½⌋.
[[nodiscard]] long long coverage_count(double p, long long m);
// 0-based [low, high] indices, into the M sorted trial values, of the probabilistically
// symmetric 100p % coverage interval [y_(r), y_(r+q)] (1-based, r = (M − q)/2 or
// (M − q + 1)/2), clamped to [0, M − 1].
[[nodiscard]] std::pair<long long, long long> symmetric_indices(double p, long long m);

}  // namespace tracemet::uncertainty
