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

// Total-least-squares plane through points (orthogonal distances), by SVD of the centred
// points. The normal's sign is chosen so that normal·(0,0,1) >= 0 unless `preferred_normal`
// says otherwise.
struct PlaneFit {
  Plane plane;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double rms_mm = 0.0;      // RMS orthogonal residual
  double max_abs_mm = 0.0;  // largest |residual|
  std::size_t count = 0;
};
// Throws NumericalError with fewer than 3 points or (near-)collinear points.
[[nodiscard]] PlaneFit fit_plane(const std::vector<Eigen::Vector3d>& points,
                                 const Eigen::Vector3d& preferred_normal = Eigen::Vector3d::UnitZ());

}  // namespace tracemet
