// Shared by flatness_test.cpp (unit) and flatness_mc_test.cpp (slow Monte Carlo checks):
// random rotations, exactly placed point sets and constructed sets of known minimum zone.
#pragma once

#include <Eigen/Geometry>
#include <vector>

#include "core/random.h"

namespace tracemet::flatness_test {

using Points = std::vector<Eigen::Vector3d>;

inline Eigen::Matrix3d random_rotation(Rng& rng) {
  Eigen::Quaterniond q(rng.normal(), rng.normal(), rng.normal(), rng.normal());
  q.normalize();
  return q.toRotationMatrix();
}

inline double uniform(Rng& rng, double lo, double hi) { return lo + (hi - lo) * rng.uniform(); }

// Rotation + offset evaluated in long double and rounded once, so every stored coordinate is
// within half an ulp of the ideal point (|coordinate| < 1024 mm: ≤ 5.7e-14 mm).
inline Points place(const Points& local, const Eigen::Matrix3d& r, const Eigen::Vector3d& offset) {
  using M3 = Eigen::Matrix<long double, 3, 3>;
  using V3 = Eigen::Matrix<long double, 3, 1>;
  const M3 rl = r.cast<long double>();
  const V3 ol = offset.cast<long double>();
  Points out;
  out.reserve(local.size());
  for (const auto& p : local) out.push_back((rl * p.cast<long double>() + ol).cast<double>());
  return out;
}

enum class Certificate { kFaceVertex, kEdgeEdge };

// Points between the planes z = 0 and z = w of a local frame, footprint ~90 x 90 mm, with a
// certificate that the width is exactly w: (3 + 1) three points on z = w whose triangle
// contains the xy of a point on z = 0 (in [-5, 5]²) at >= 13.4 mm from its edges (the slanted
// edges 2|x| + y = 45: (45 − 15)/√5 = 13.4 mm at the corner (±5, 5); >= 30 mm from the base
// y = −35), or (2 + 2) two segments on z = 0 and z = w crossing at ~90° with all four ends
// >= 40 mm from the crossing. For a tilt θ of the zone normal the certificate points span
// >= d·sin θ + w·cos θ >= w when d >= w·tan(θ/2) (d = 13.4 or 40 mm > w <= 5 mm, and
// tan(θ/2) <= 1 for θ <= 90°), so no tilted zone is narrower; the other points lie inside the
// slab. Extra points exactly on both planes make many near-ties. The first 4 points are the
// certificate.
inline Points known_zone_local(Rng& rng, double w, Certificate cert, int inner, int on_planes) {
  Points p;
  if (cert == Certificate::kFaceVertex) {
    p.push_back({-40.0, -35.0, w});
    p.push_back({40.0, -35.0, w});
    p.push_back({0.0, 45.0, w});
    p.push_back({uniform(rng, -5, 5), uniform(rng, -5, 5), 0.0});
  } else {
    const double s = uniform(rng, -0.2, 0.2);
    p.push_back({-45.0, -45.0 * s, w});
    p.push_back({45.0, 45.0 * s, w});
    p.push_back({-45.0 * s, 45.0, 0.0});
    p.push_back({45.0 * s, -45.0, 0.0});
  }
  for (int i = 0; i < inner; ++i)
    p.push_back({uniform(rng, -45, 45), uniform(rng, -45, 45), w * uniform(rng, 0.02, 0.98)});
  for (int i = 0; i < on_planes; ++i)
    p.push_back({uniform(rng, -45, 45), uniform(rng, -45, 45), (i % 2) ? w : 0.0});
  return p;
}

}  // namespace tracemet::flatness_test
