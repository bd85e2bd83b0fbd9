// Planes n·p + d = 0 with |n| = 1 (n: unit normal, d: mm), ray intersection and the
// least-squares plane fit used by triangulation tests and step-height evaluation.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "geometry/ray.h"

namespace tracemet {

struct Plane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit length
  double d = 0.0;                                     // mm; n·p + d = 0 on the plane

  [[nodiscard]] double signed_distance(const Eigen::Vector3d& p) const {
    return normal.dot(p) + d;
  }
};

// Ray parameter t at which the ray meets the plane, or nullopt when the ray is parallel to it
// within |n·direction| < min_cos. t may be negative (behind the origin); callers decide.
[[nodiscard]] std::optional<double> intersect(const Ray& ray, const Plane& plane,
                                              double min_cos = 1e-12);

// Total-least-squares plane through points (orthogonal distances), by SVD of the scatter matrix
// S = Σ (p − c)(p − c)ᵀ of the points about their centroid c. The normal's sign is chosen so that
// normal·preferred_normal > 0 (default (0,0,1)); when |normal·preferred_normal| <= 1e-9 (e.g. a
// vertical plane, whose normal's z is rounding noise) the first of the normal's z, y, x with a
// magnitude above 1e-9 is positive instead, so the sign is never arbitrary.
struct PlaneFit {
  Plane plane;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double rms_mm = 0.0;      // RMS orthogonal residual
  double max_abs_mm = 0.0;  // largest |residual|
  // Smallest and largest signed residual plane.signed_distance(p) (so the peak-to-valley about
  // the plane is residual_max_mm − residual_min_mm).
  double residual_min_mm = 0.0, residual_max_mm = 0.0;
  // Singular values of S (= its eigenvalues), descending, mm²: σ0 along the major in-plane
  // direction, σ1 the minor in-plane one, σ2 along the normal. sqrt(σk / count) is the RMS
  // extent of the points in that direction.
  Eigen::Vector3d scatter_singular_values = Eigen::Vector3d::Zero();
  std::size_t count = 0;
};
// Throws NumericalError with fewer than 3 points or (near-)collinear points (σ1 <= 1e-12·σ0,
// i.e. the minor in-plane RMS extent below 1e-6 of the major one; callers may demand more from
// scatter_singular_values).
[[nodiscard]] PlaneFit fit_plane(const std::vector<Eigen::Vector3d>& points,
                                 const Eigen::Vector3d& preferred_normal = Eigen::Vector3d::UnitZ());
// The same fit of points[indices[0]], points[indices[1]], ... (indices must be < points.size()).
[[nodiscard]] PlaneFit fit_plane(const std::vector<Eigen::Vector3d>& points,
                                 const std::vector<std::size_t>& indices,
                                 const Eigen::Vector3d& preferred_normal = Eigen::Vector3d::UnitZ());

}  // namespace tracemet
