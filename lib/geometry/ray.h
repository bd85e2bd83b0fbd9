// A ray p(t) = origin + t * direction, |direction| = 1, mm. Central cameras use t > 0 only;
// telecentric viewing rays are lines (the camera-frame origin along z is arbitrary), so their
// users accept any t.
#pragma once

#include <Eigen/Core>

namespace tracemet {

struct Ray {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // unit length
  [[nodiscard]] Eigen::Vector3d at(double t) const { return origin + t * direction; }
};

}  // namespace tracemet
