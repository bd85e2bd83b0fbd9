#include "acquire/sim/artefact_sphere.h"

#include <algorithm>
#include <cmath>

#include "acquire/sim/box_intersect.h"

namespace tracemet::sim {

SphereArtefact::SphereArtefact(const SphereParams& params) : params_(params) {
  ArtefactConfig check;
  check.type = ArtefactType::kSphere;
  check.sphere = params;
  check.validate("sphere");
}

namespace {

// Entry of a ray (starting outside) into the ball |p - c| <= r, or nullopt.
std::optional<SurfaceHit> ball_entry(const Ray& ray, const Eigen::Vector3d& c, double r,
                                     int surface_id) {
  // |o + t d - c|² = r² with |d| = 1: t = -b ∓ sqrt(b² - q); entry is the smaller root.
  const Eigen::Vector3d oc = ray.origin - c;
  const double b = oc.dot(ray.direction);
  const double q = oc.squaredNorm() - r * r;
  const double disc = b * b - q;
  if (disc < 0.0 || q <= 0.0) return std::nullopt;  // q > 0: origin outside the ball
  // Smaller root t1 = -b - s; for b < 0 its stable form is q / (-b + s). For b >= 0 the ball is
  // behind the origin (t1 < 0).
  const double s = std::sqrt(disc);
  const double t = (b < 0.0) ? q / (-b + s) : -b - s;
  if (t <= 0.0) return std::nullopt;
  SurfaceHit h;
  h.t = t;
  h.point = ray.at(t);
  h.normal = (h.point - c) / r;
  h.normal.normalize();
  h.surface_id = surface_id;
  return h;
}

}  // namespace

std::optional<SurfaceHit> SphereArtefact::intersect(const Ray& ray) const {
  // Union of two convex solids: the first hit is the smaller of the two entries.
  std::optional<SurfaceHit> best =
      ball_entry(ray, Eigen::Vector3d(0.0, 0.0, params_.centre_z_mm), params_.radius_mm, 0);
  if (params_.plate_half_size_mm > 0.0) {
    const double a = params_.plate_half_size_mm;
    const auto e = box_entry(ray, {-a, -a, -params_.plate_thickness_mm}, {a, a, 0.0});
    if (e && (!best || e->t < best->t)) {
      SurfaceHit h;
      h.t = e->t;
      h.point = ray.at(e->t);
      h.normal = e->normal();
      h.surface_id = 1 + e->face;
      best = h;
    }
  }
  return best;
}

Aabb SphereArtefact::bounds() const {
  const double r = params_.radius_mm;
  const double a = std::max(params_.plate_half_size_mm, r);
  const double bottom = params_.plate_half_size_mm > 0.0 ? -params_.plate_thickness_mm : 1e300;
  return {{-a, -a, std::min(bottom, params_.centre_z_mm - r)},
          {a, a, std::max(params_.centre_z_mm + r, 0.0)}};
}

ScanExtent SphereArtefact::scan_extent() const {
  const double r = params_.radius_mm;
  return {{-r, 0.0, params_.centre_z_mm}, {r, 0.0, params_.centre_z_mm}};
}

Json SphereArtefact::truth_json() const {
  return {{"centre_mm", Json::array({0.0, 0.0, params_.centre_z_mm})},
          {"radius_mm", params_.radius_mm},
          {"plate_half_size_mm", params_.plate_half_size_mm},
          {"plate_thickness_mm", params_.plate_thickness_mm}};
}

BallBarArtefact::BallBarArtefact(const BallBarParams& params) : params_(params) {
  ArtefactConfig check;
  check.type = ArtefactType::kBallBar;
  check.ball_bar = params;
  check.validate("ball_bar");
}

std::optional<SurfaceHit> BallBarArtefact::intersect(const Ray& ray) const {
  std::optional<SurfaceHit> a = ball_entry(ray, params_.centre_a_mm, params_.radius_mm, 0);
  std::optional<SurfaceHit> b = ball_entry(ray, params_.centre_b_mm, params_.radius_mm, 1);
  if (a && (!b || a->t <= b->t)) return a;
  return b;
}

Aabb BallBarArtefact::bounds() const {
  const Eigen::Vector3d r = Eigen::Vector3d::Constant(params_.radius_mm);
  return {params_.centre_a_mm.cwiseMin(params_.centre_b_mm) - r,
          params_.centre_a_mm.cwiseMax(params_.centre_b_mm) + r};
}

ScanExtent BallBarArtefact::scan_extent() const {
  const Eigen::Vector3d& a = params_.centre_a_mm;
  const Eigen::Vector3d& b = params_.centre_b_mm;
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX() * params_.radius_mm;
  return a.x() <= b.x() ? ScanExtent{a - x, b + x} : ScanExtent{b - x, a + x};
}

Json BallBarArtefact::truth_json() const {
  return {{"centre_a_mm", to_json(params_.centre_a_mm)},
          {"centre_b_mm", to_json(params_.centre_b_mm)},
          {"radius_mm", params_.radius_mm},
          {"centre_distance_mm", params_.centre_distance_mm()}};
}

}  // namespace tracemet::sim
