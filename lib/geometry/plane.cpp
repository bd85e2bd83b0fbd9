#include "geometry/plane.h"

#include <Eigen/SVD>
#include <cmath>

#include "core/error.h"

namespace tracemet {

std::optional<double> intersect(const Ray& ray, const Plane& plane, double min_cos) {
  const double denom = plane.normal.dot(ray.direction);
  if (std::abs(denom) < min_cos) return std::nullopt;
  return -(plane.normal.dot(ray.origin) + plane.d) / denom;
}

PlaneFit fit_plane(const std::vector<Eigen::Vector3d>& points,
                   const Eigen::Vector3d& preferred_normal) {
  if (points.size() < 3)
    throw NumericalError("plane fit needs at least 3 points, got " + std::to_string(points.size()));
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : points) centroid += p;
  centroid /= static_cast<double>(points.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& p : points) scatter += (p - centroid) * (p - centroid).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(scatter, Eigen::ComputeFullU);
  const Eigen::Vector3d s = svd.singularValues();
  if (s(1) <= 1e-12 * std::max(s(0), 1e-300))
    throw NumericalError("plane fit: the " + std::to_string(points.size()) +
                         " points are collinear or coincident");
  PlaneFit fit;
  Eigen::Vector3d n = svd.matrixU().col(2);
  if (n.dot(preferred_normal) < 0) n = -n;
  fit.plane.normal = n;
  fit.plane.d = -n.dot(centroid);
  fit.centroid = centroid;
  fit.count = points.size();
  double sum_sq = 0.0;
  for (const auto& p : points) {
    const double r = fit.plane.signed_distance(p);
    sum_sq += r * r;
    fit.max_abs_mm = std::max(fit.max_abs_mm, std::abs(r));
  }
  fit.rms_mm = std::sqrt(sum_sq / static_cast<double>(points.size()));
  return fit;
}

}  // namespace tracemet
