// Ray entry into an axis-aligned box (slab method), shared by the analytic artefacts.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <optional>

#include "geometry/ray.h"

namespace tracemet::sim {

struct BoxEntry {
  double t = 0.0;
  int face = 0;  // 0: -x, 1: +x, 2: -y, 3: +y, 4: -z, 5: +z (the face the ray enters through)
  [[nodiscard]] Eigen::Vector3d normal() const {
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    n[face / 2] = (face % 2 == 0) ? -1.0 : 1.0;
    return n;
  }
};

// Where a ray starting outside [lo, hi] enters it with t > 0; nullopt if it misses or starts
// inside (a union of boxes is entered through the box with the smallest entry).
[[nodiscard]] inline std::optional<BoxEntry> box_entry(const Ray& ray, const Eigen::Vector3d& lo,
                                                       const Eigen::Vector3d& hi) {
  double t_enter = -std::numeric_limits<double>::infinity();
  double t_exit = std::numeric_limits<double>::infinity();
  int face = -1;
  for (int k = 0; k < 3; ++k) {
    const double o = ray.origin[k];
    const double d = ray.direction[k];
    if (d == 0.0) {
      // Parallel to this slab: inside it for all t or never.
      if (o < lo[k] || o > hi[k]) return std::nullopt;
      continue;
    }
    const double inv = 1.0 / d;
    double t0 = (lo[k] - o) * inv;
    double t1 = (hi[k] - o) * inv;
    int f = 2 * k;  // entering through the low face when travelling towards +k
    if (t0 > t1) {
      std::swap(t0, t1);
      f = 2 * k + 1;
    }
    if (t0 > t_enter) {
      t_enter = t0;
      face = f;
    }
    if (t1 < t_exit) t_exit = t1;
    if (t_enter > t_exit) return std::nullopt;
  }
  if (face < 0 || !(t_enter > 0.0) || t_enter > t_exit) return std::nullopt;
  return BoxEntry{t_enter, face};
}

}  // namespace tracemet::sim
