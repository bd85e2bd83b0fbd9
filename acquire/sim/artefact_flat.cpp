#include "acquire/sim/artefact_flat.h"

#include <algorithm>
#include <cmath>

namespace tracemet::sim {
namespace {

// Roots of a t² + b t + c = 0 in ascending order (numerically stable form); count 0..2.
int solve_quadratic(double a, double b, double c, double roots[2]) {
  const double scale = std::max({std::abs(a), std::abs(b), std::abs(c)});
  if (scale == 0.0) return 0;
  if (std::abs(a) <= 1e-15 * scale) {
    if (b == 0.0) return 0;
    roots[0] = -c / b;
    return 1;
  }
  const double disc = b * b - 4.0 * a * c;
  if (disc < 0.0) return 0;
  const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  double r0 = q / a;
  double r1 = (q != 0.0) ? c / q : r0;
  if (r0 > r1) std::swap(r0, r1);
  roots[0] = r0;
  roots[1] = r1;
  return 2;
}

}  // namespace

OpticalFlat::OpticalFlat(const FlatParams& params) : params_(params) {
  ArtefactConfig check;
  check.type = ArtefactType::kFlat;
  check.flat = params;
  check.validate("flat");
  curvature_ = params.bow_mm / (params.radius_mm * params.radius_mm);
}

double OpticalFlat::top_z(double x, double y) const {
  return params_.bow_mm - curvature_ * (x * x + y * y);
}

std::optional<SurfaceHit> OpticalFlat::intersect(const Ray& ray) const {
  // The boundary is top ∪ side ∪ bottom; a ray from outside first meets the solid at its first
  // boundary crossing.
  const Eigen::Vector3d& o = ray.origin;
  const Eigen::Vector3d& d = ray.direction;
  const double r_max2 = params_.radius_mm * params_.radius_mm;
  std::optional<SurfaceHit> best;
  auto consider = [&](double t, int id) {
    if (!(t > 0.0) || (best && t >= best->t)) return;
    SurfaceHit h;
    h.t = t;
    h.point = ray.at(t);
    h.surface_id = id;
    if (id == 0) {
      h.normal =
          Eigen::Vector3d(2.0 * curvature_ * h.point.x(), 2.0 * curvature_ * h.point.y(), 1.0)
              .normalized();
    } else if (id == 1) {
      h.normal = Eigen::Vector3d(h.point.x(), h.point.y(), 0.0).normalized();
    } else {
      h.normal = -Eigen::Vector3d::UnitZ();
    }
    best = h;
  };
  double roots[2];
  // Top: z - bow + k (x² + y²) = 0.
  {
    const double k = curvature_;
    const double a = k * (d.x() * d.x() + d.y() * d.y());
    const double b = 2.0 * k * (o.x() * d.x() + o.y() * d.y()) + d.z();
    const double c = k * (o.x() * o.x() + o.y() * o.y()) + o.z() - params_.bow_mm;
    const int n = solve_quadratic(a, b, c, roots);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d p = ray.at(roots[i]);
      if (p.x() * p.x() + p.y() * p.y() <= r_max2) consider(roots[i], 0);
    }
  }
  // Side wall: x² + y² = R², -thickness <= z <= 0 (the top meets the rim at z = 0).
  {
    const double a = d.x() * d.x() + d.y() * d.y();
    const double b = 2.0 * (o.x() * d.x() + o.y() * d.y());
    const double c = o.x() * o.x() + o.y() * o.y() - r_max2;
    if (a > 0.0) {
      const int n = solve_quadratic(a, b, c, roots);
      for (int i = 0; i < n; ++i) {
        const double z = o.z() + roots[i] * d.z();
        if (z >= -params_.thickness_mm && z <= 0.0) consider(roots[i], 1);
      }
    }
  }
  // Bottom: z = -thickness, r <= R.
  if (d.z() != 0.0) {
    const double t = (-params_.thickness_mm - o.z()) / d.z();
    const Eigen::Vector3d p = ray.at(t);
    if (p.x() * p.x() + p.y() * p.y() <= r_max2) consider(t, 2);
  }
  return best;
}

Aabb OpticalFlat::bounds() const {
  const double r = params_.radius_mm;
  return {{-r, -r, -params_.thickness_mm}, {r, r, std::max(0.0, params_.bow_mm)}};
}

ScanExtent OpticalFlat::scan_extent() const {
  return {{-params_.radius_mm, 0.0, 0.0}, {params_.radius_mm, 0.0, 0.0}};
}

Json OpticalFlat::truth_json() const {
  return {{"form", "z = bow_mm * (1 - (x^2 + y^2) / radius_mm^2)"},
          {"radius_mm", params_.radius_mm},
          {"bow_mm", params_.bow_mm},
          {"thickness_mm", params_.thickness_mm},
          {"peak_to_valley_mm", std::abs(params_.bow_mm)}};
}

}  // namespace tracemet::sim
