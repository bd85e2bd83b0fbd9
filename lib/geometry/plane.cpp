#include "geometry/plane.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace tracemet {

std::optional<double> intersect(const Ray& ray, const Plane& plane, double min_cos) {
  const double denom = plane.normal.dot(ray.direction);
  if (std::abs(denom) < min_cos) return std::nullopt;
  return -(plane.normal.dot(ray.origin) + plane.d) / denom;
}

namespace {

// The fit of the n points at(0) … at(n − 1).
template <class At>
PlaneFit fit_plane_of(std::size_t n, const At& at, const Eigen::Vector3d& preferred_normal) {
  if (n < 3) throw NumericalError("plane fit needs at least 3 points, got " + std::to_string(n));
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < n; ++k) centroid += at(k);
  centroid /= static_cast<double>(n);
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (std::size_t k = 0; k < n; ++k) scatter += (at(k) - centroid) * (at(k) - centroid).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(scatter, Eigen::ComputeFullU);
  const Eigen::Vector3d s = svd.singularValues();
  if (s(1) <= 1e-12 * std::max(s(0), 1e-300))
    throw NumericalError("plane fit: the " + std::to_string(n) +
                         " points are collinear or coincident");
  PlaneFit fit;
  Eigen::Vector3d normal = svd.matrixU().col(2);
  // Orientation: normal·preferred_normal > 0. When |normal·preferred_normal| <= kTieCos (the
  // plane is perpendicular to preferred_normal to rounding, e.g. a vertical plane and the default
  // +z, whose normal's z is then rounding noise) the first of the normal's z, y, x components
  // with a magnitude above kTieCos is made positive instead, so the sign is never arbitrary.
  constexpr double kTieCos = 1e-9;
  const double side = normal.dot(preferred_normal);
  double sign_of = side;
  if (std::abs(side) <= kTieCos)
    sign_of = std::abs(normal.z()) > kTieCos ? normal.z()
              : std::abs(normal.y()) > kTieCos ? normal.y()
                                               : normal.x();
  if (sign_of < 0) normal = -normal;
  fit.plane.normal = normal;
  fit.plane.d = -normal.dot(centroid);
  fit.centroid = centroid;
  fit.scatter_singular_values = s;
  fit.count = n;
  double sum_sq = 0.0;
  fit.residual_min_mm = INFINITY;
  fit.residual_max_mm = -INFINITY;
  for (std::size_t k = 0; k < n; ++k) {
    const double r = fit.plane.signed_distance(at(k));
    sum_sq += r * r;
    fit.max_abs_mm = std::max(fit.max_abs_mm, std::abs(r));
    fit.residual_min_mm = std::min(fit.residual_min_mm, r);
    fit.residual_max_mm = std::max(fit.residual_max_mm, r);
  }
  fit.rms_mm = std::sqrt(sum_sq / static_cast<double>(n));
  return fit;
}

}  // namespace

PlaneFit fit_plane(const std::vector<Eigen::Vector3d>& points,
                   const Eigen::Vector3d& preferred_normal) {
  return fit_plane_of(
      points.size(), [&](std::size_t k) -> const Eigen::Vector3d& { return points[k]; },
      preferred_normal);
}

PlaneFit fit_plane(const std::vector<Eigen::Vector3d>& points,
                   const std::vector<std::size_t>& indices,
                   const Eigen::Vector3d& preferred_normal) {
  return fit_plane_of(
      indices.size(),
      [&](std::size_t k) -> const Eigen::Vector3d& { return points[indices[k]]; },
      preferred_normal);
}

}  // namespace tracemet
