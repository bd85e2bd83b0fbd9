// Spheres in point clouds: detection (RANSAC with a nominal radius) and the geometric
// least-squares fit with its normal matrix, for the probing and sphere-spacing checks of
// VDI/VDE 2634-2. Units: mm.
//
// Fit (Gauss–Newton on the orthogonal distances): θ = (c, r) minimises Σ e_i², e_i = |p_i − c| − r.
// With J_i = ∂e_i/∂θ = [−n_iᵀ, −1] (n_i the unit radial direction of p_i), the normal matrix is
// N = Σ J_iᵀJ_i; the Type A covariance of θ is s²·N⁻¹ with s² = Σ e_i² / (n − 4), and a point's
// influence on θ (first order, for propagating per-point covariances or calibration Jacobians)
// is ∂θ/∂p_i = N⁻¹·[n_i; 1]·n_iᵀ (4×3).
//
// Failure modes: NumericalError for fewer than 4 points or a degenerate point set (all points
// on a plane or a line: N singular); InputError for invalid options. detect_spheres returns
// fewer spheres than asked when no candidate with enough inliers exists (callers name that).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <vector>

namespace tracemet {

struct Sphere {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double radius = 0.0;
};

// The algebraic (linear) least-squares sphere |p|² = 2c·p + (r² − |c|²) through the points
// `indices` of `points` (>= 4). nullopt when they are degenerate (coplanar, or r² <= 0).
[[nodiscard]] std::optional<Sphere> fit_sphere_algebraic(const std::vector<Eigen::Vector3d>& points,
                                                         const std::vector<std::size_t>& indices);

struct SphereFitOptions {
  int max_iterations = 50;
  // Converged when the Gauss–Newton step's largest component is below this, mm (> 0).
  double step_tolerance_mm = 1e-10;
  void validate() const;  // InputError "sphere fit options: <field> ..."
};

struct SphereFit {
  Sphere sphere;
  std::vector<std::size_t> indices;  // the fitted points (into the caller's array)
  std::vector<double> residuals_mm;  // e_i, in the order of indices
  Eigen::Matrix4d normal_matrix_inverse = Eigen::Matrix4d::Zero();  // N⁻¹, order cx cy cz r
  double residual_variance_mm2 = 0.0;  // s²
  double rms_mm = 0.0;
  int iterations = 0;
  bool converged = false;
  [[nodiscard]] Eigen::Matrix4d type_a_covariance() const {
    return residual_variance_mm2 * normal_matrix_inverse;
  }
  // ∂θ/∂p for fitted point k (position k in indices), see the header comment.
  [[nodiscard]] Eigen::Matrix<double, 4, 3> parameter_gradient(
      const std::vector<Eigen::Vector3d>& points, std::size_t k) const;
};

// Geometric fit of the points `indices`, started at `start`.
[[nodiscard]] SphereFit fit_sphere(const std::vector<Eigen::Vector3d>& points,
                                   std::vector<std::size_t> indices, const Sphere& start,
                                   const SphereFitOptions& options = {});

struct SphereDetectionOptions {
  double nominal_radius_mm = 0.0;           // > 0: candidates must be near it
  double radius_tolerance_relative = 0.1;   // |r − nominal| <= this·nominal, in (0, 1)
  double inlier_distance_mm = 0.02;         // |e_i| for an inlier, > 0
  int trials = 300;                         // RANSAC samples per sphere, >= 1
  std::size_t min_inliers = 200;            // a sphere needs at least this many, >= 4
  std::size_t max_scored_points = 20000;    // candidates are scored on a regular subsample
  std::uint64_t seed = 1;                   // the sampling is deterministic
  int refinements = 3;                      // fit, re-select inliers, fit again (>= 1)
  SphereFitOptions fit;
  void validate() const;  // InputError "sphere detection options: <field> ..."
};

// Finds up to `count` spheres one after the other: the RANSAC candidate with the most inliers
// among the points not yet taken, refined by fit_sphere on its inliers (re-selected with the
// refined sphere `refinements` times). The result's spheres are in the order found (most
// inliers first); their indices do not overlap.
[[nodiscard]] std::vector<SphereFit> detect_spheres(const std::vector<Eigen::Vector3d>& points,
                                                    int count,
                                                    const SphereDetectionOptions& options);

}  // namespace tracemet
