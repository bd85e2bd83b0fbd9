// A ray p(t) = origin + t * direction, t >= 0, |direction| = 1. Units: mm.
#pragma once

#include <Eigen/Core>

namespace tracemet {

struct Ray {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // unit length
  [[nodiscard]] Eigen::Vector3d at(double t) const { return origin + t * direction; }
};

}  // namespace tracemet
