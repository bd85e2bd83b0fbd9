#include "evaluate/datum_frame.h"

#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <sstream>

#include "core/error.h"

namespace tracemet {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string angle_text(double rad) {
  std::ostringstream s;
  s.precision(3);
  s << rad << " rad (" << rad * 180.0 / kPi << "°)";
  return s.str();
}

std::string datum_label(const std::string& role, const std::string& name) {
  return role + " datum '" + name + "'";
}

DatumPlaneFit fit_datum_plane(const DatumCloud& cloud, const std::string& role,
                              const DatumFrameOptions& options) {
  const std::string who = datum_label(role, cloud.name);
  const std::size_t n_points = cloud.points.size();
  if (n_points < options.min_points)
    throw InputError(who + ": " + std::to_string(n_points) + " points, at least " +
                     std::to_string(options.min_points) +
                     " are needed (DatumFrameOptions::min_points)");
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n_points; ++i) {
    if (!cloud.points[i].allFinite())
      throw InputError(who + ": point " + std::to_string(i) + " is not finite");
    mean += cloud.points[i];
  }
  mean /= static_cast<double>(n_points);
  const Eigen::Vector3d towards_viewpoint =
      cloud.outward_hint ? *cloud.outward_hint : Eigen::Vector3d(options.viewpoint_mm - mean);
  if (!towards_viewpoint.allFinite() || !(towards_viewpoint.norm() > 0))
    throw InputError(who + (cloud.outward_hint
                                ? ": the outward hint is zero or not finite (DatumCloud::outward_hint)"
                                : ": the viewpoint is at the datum's centroid, so the normal's side "
                                  "is undefined (DatumFrameOptions::viewpoint_mm)"));
  std::vector<std::vector<std::size_t>> levels(1, std::vector<std::size_t>(n_points));
  std::iota(levels[0].begin(), levels[0].end(), std::size_t{0});
  ParallelPlanesFit f;
  try {
    f = fit_parallel_planes(cloud.points, levels, towards_viewpoint, options.plane_fit);
  } catch (const NumericalError& e) {
    throw NumericalError(who + ": " + e.what());
  }
  const ParallelPlaneLevel& level = f.levels[0];
  const std::vector<double>& w = f.weights[0];

  DatumPlaneFit out;
  out.name = cloud.name;
  out.role = role;
  out.plane.normal = f.normal;
  out.plane.d = -level.offset_mm;
  out.centroid = level.centroid;
  out.rms_mm = level.rms_mm;
  out.points = n_points;
  out.rejected = level.rejected;
  out.termination = f.termination;

  if (options.plane_fit.loss == RobustLoss::kNone) {
    double ss = 0;
    for (const Eigen::Vector3d& p : cloud.points) {
      const double r = f.normal.dot(p) - level.offset_mm;
      ss += r * r;
    }
    out.sigma_mm = std::sqrt(ss / static_cast<double>(std::max<std::size_t>(n_points - 3, 1)));
  } else {
    // 1.4826·MAD of the residuals of the last IRLS step (the converged fit's to convergence_mm).
    out.sigma_mm = level.robust_scale_mm;
  }

  out.tangent_x = f.normal.unitOrthogonal();
  out.tangent_y = f.normal.cross(out.tangent_x);
  const Eigen::RowVector3d ax = out.tangent_x.transpose() * f.tangent_inverse;
  const Eigen::RowVector3d ay = out.tangent_y.transpose() * f.tangent_inverse;
  Eigen::Matrix3d info = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n_points; ++i) {
    const Eigen::Vector3d d = cloud.points[i] - level.centroid;
    const Eigen::Vector3d g(-w[i] * ax.dot(d), -w[i] * ay.dot(d), w[i] / level.weight_sum);
    info += g * g.transpose();
  }
  out.covariance = out.sigma_mm * out.sigma_mm * info;
  return out;
}

// The 3-2-1 frame of three planes given by unit normals and points on them.
Eigen::Isometry3d frame_from_planes(const std::array<Eigen::Vector3d, 3>& n,
                                    const std::array<Eigen::Vector3d, 3>& m) {
  const Eigen::Vector3d z = n[0].normalized();
  const Eigen::Vector3d x = (n[1] - n[1].dot(z) * z).normalized();
  Eigen::Matrix3d a;
  Eigen::Vector3d b;
  for (int k = 0; k < 3; ++k) {
    a.row(k) = n[k].transpose();
    b(k) = n[k].dot(m[k]);
  }
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear().col(0) = x;
  t.linear().col(1) = z.cross(x);
  t.linear().col(2) = z;
  t.translation() = a.fullPivLu().solve(b);
  return t;
}

// Folded angle in [0, π/2] between two unit directions (sign-free).
double line_angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), std::abs(a.dot(b)));
}

struct DatumAngles {
  double primary_secondary_rad = 0.0, tertiary_rad = 0.0;
};

// Degenerate datum systems: each pair, then the tertiary against the primary-secondary line.
// InputError naming the datums; the angles otherwise.
DatumAngles check_datum_system(const std::array<Eigen::Vector3d, 3>& n,
                               const std::array<std::string, 3>& names, double min_angle_rad) {
  static const std::array<const char*, 3> roles = {"primary", "secondary", "tertiary"};
  DatumAngles out;
  const std::array<std::array<int, 2>, 3> pairs = {{{0, 1}, {0, 2}, {1, 2}}};
  for (const auto& p : pairs) {
    const double angle = line_angle(n[p[0]], n[p[1]]);
    if (p[0] == 0 && p[1] == 1) out.primary_secondary_rad = angle;
    if (angle < min_angle_rad)
      throw InputError(datum_label(roles[p[1]], names[p[1]]) + " is nearly parallel to " +
                       datum_label(roles[p[0]], names[p[0]]) + " (angle between normals " +
                       angle_text(angle) + ", at least " + angle_text(min_angle_rad) +
                       " needed: DatumFrameOptions::min_angle_rad)");
  }
  const Eigen::Vector3d line = n[0].cross(n[1]).normalized();
  out.tertiary_rad = std::asin(std::min(1.0, std::abs(n[2].dot(line))));
  if (out.tertiary_rad < min_angle_rad)
    throw InputError(datum_label(roles[2], names[2]) + " is nearly parallel to the line where " +
                     datum_label(roles[0], names[0]) + " and " + datum_label(roles[1], names[1]) +
                     " meet (its normal is " + angle_text(out.tertiary_rad) +
                     " out of their plane, at least " + angle_text(min_angle_rad) +
                     " needed): the three planes do not fix an origin");
  return out;
}

}  // namespace

void DatumFrameOptions::validate() const {
  const std::string w = "datum frame options";
  plane_fit.validate();
  require(viewpoint_mm.allFinite(), w, "viewpoint_mm must be finite");
  require(min_points >= 3, w, "min_points must be >= 3 (a plane needs three points)");
  require(std::isfinite(min_angle_rad) && min_angle_rad > 0 && min_angle_rad <= kPi / 2, w,
          "min_angle_rad must be in (0, π/2]");
  require(std::isfinite(jacobian_step_rad) && jacobian_step_rad > 0, w,
          "jacobian_step_rad must be > 0");
  require(std::isfinite(jacobian_step_mm) && jacobian_step_mm > 0, w,
          "jacobian_step_mm must be > 0");
}

DatumFrame fit_datum_frame_321(const DatumCloud& primary, const DatumCloud& secondary,
                               const DatumCloud& tertiary, const DatumFrameOptions& options) {
  options.validate();
  const std::array<const DatumCloud*, 3> clouds = {&primary, &secondary, &tertiary};
  const std::array<const char*, 3> roles = {"primary", "secondary", "tertiary"};
  DatumFrame result;
  DatumFrameSummary& s = result.summary;
  for (int k = 0; k < 3; ++k) s.planes.push_back(fit_datum_plane(*clouds[k], roles[k], options));
  std::array<Eigen::Vector3d, 3> n, m;
  for (int k = 0; k < 3; ++k) {
    n[k] = s.planes[k].plane.normal;
    m[k] = s.planes[k].centroid;
  }

  const DatumAngles angles = check_datum_system(
      n, {primary.name, secondary.name, tertiary.name}, options.min_angle_rad);
  s.primary_secondary_angle_rad = angles.primary_secondary_rad;
  s.tertiary_angle_rad = angles.tertiary_rad;

  const Eigen::Isometry3d frame = frame_from_planes(n, m);
  result.cloud_from_datum.value = frame;

  // 6×9 Jacobian by central differences over (α, β, δ) of each plane.
  Eigen::Matrix<double, 6, 9> jac;
  for (int k = 0; k < 3; ++k)
    for (int q = 0; q < 3; ++q) {
      const double h = q < 2 ? options.jacobian_step_rad : options.jacobian_step_mm;
      std::array<Vector6d, 2> side;
      for (int sign = 0; sign < 2; ++sign) {
        std::array<Eigen::Vector3d, 3> np = n, mp = m;
        const double step = sign == 0 ? h : -h;
        if (q == 0) np[k] = (n[k] + step * s.planes[k].tangent_x).normalized();
        if (q == 1) np[k] = (n[k] + step * s.planes[k].tangent_y).normalized();
        if (q == 2) mp[k] = m[k] + step * n[k];
        side[sign] = pose_difference(frame_from_planes(np, mp), frame);
      }
      jac.col(3 * k + q) = (side[0] - side[1]) / (2 * h);
    }
  Eigen::Matrix<double, 9, 9> plane_cov = Eigen::Matrix<double, 9, 9>::Zero();
  for (int k = 0; k < 3; ++k) plane_cov.block<3, 3>(3 * k, 3 * k) = s.planes[k].covariance;
  const Matrix6d cov = jac * plane_cov * jac.transpose();
  result.cloud_from_datum.covariance = 0.5 * (cov + cov.transpose());

  for (const DatumPlaneFit& p : s.planes)
    if (p.termination != "converged" && p.termination.rfind("least squares", 0) != 0)
      s.warnings.push_back(datum_label(p.role, p.name) + ": plane fit: " + p.termination);
  s.status = "ok";
  return result;
}

NominalDatumFrame nominal_datum_frame_321(const NominalDatumPlane& primary,
                                          const NominalDatumPlane& secondary,
                                          const NominalDatumPlane& tertiary,
                                          const DatumFrameOptions& options) {
  options.validate();
  const std::array<const NominalDatumPlane*, 3> planes = {&primary, &secondary, &tertiary};
  static const std::array<const char*, 3> roles = {"primary", "secondary", "tertiary"};
  std::array<Eigen::Vector3d, 3> n, m;
  for (int k = 0; k < 3; ++k) {
    const std::string who = datum_label(roles[k], planes[k]->name);
    if (!planes[k]->point_mm.allFinite() || !planes[k]->normal.allFinite())
      throw InputError(who + ": the nominal plane has a non-finite point or normal");
    if (std::abs(planes[k]->normal.norm() - 1.0) > 1e-6)
      throw InputError(who + ": the nominal plane's normal is not a unit vector (length " +
                       std::to_string(planes[k]->normal.norm()) + ")");
    n[k] = planes[k]->normal;
    m[k] = planes[k]->point_mm;
  }
  const DatumAngles angles = check_datum_system(
      n, {primary.name, secondary.name, tertiary.name}, options.min_angle_rad);
  NominalDatumFrame out;
  out.model_from_datum = frame_from_planes(n, m);
  out.primary_secondary_angle_rad = angles.primary_secondary_rad;
  out.tertiary_angle_rad = angles.tertiary_rad;
  return out;
}

Json to_json(const DatumFrameOptions& o) {
  return {{"plane_fit", to_json(o.plane_fit)},
          {"viewpoint_mm", to_json(o.viewpoint_mm)},
          {"min_points", o.min_points},
          {"min_angle_rad", o.min_angle_rad},
          {"jacobian_step_rad", o.jacobian_step_rad},
          {"jacobian_step_mm", o.jacobian_step_mm}};
}

Json to_json(const DatumFrameSummary& s) {
  Json planes = Json::array();
  for (const DatumPlaneFit& p : s.planes)
    planes.push_back({{"name", p.name},
                      {"role", p.role},
                      {"normal", to_json(p.plane.normal)},
                      {"d_mm", p.plane.d},
                      {"centroid_mm", to_json(p.centroid)},
                      {"sigma_mm", p.sigma_mm},
                      {"rms_mm", p.rms_mm},
                      {"points", p.points},
                      {"rejected", p.rejected},
                      {"termination", p.termination}});
  return {{"status", s.status},
          {"planes", planes},
          {"primary_secondary_angle_rad", s.primary_secondary_angle_rad},
          {"tertiary_angle_rad", s.tertiary_angle_rad},
          {"warnings", s.warnings}};
}

}  // namespace tracemet
