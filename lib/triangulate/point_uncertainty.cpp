#include "triangulate/point_uncertainty.h"

#include <Eigen/Dense>
#include <cmath>
#include <string>

#include "core/error.h"

namespace tracemet {
namespace {

// A = [∂uv/∂p; n_pᵀ] is singular when the viewing ray lies in the laser plane. Relative to the
// product of its row norms, |det A| is the sine-like conditioning of the intersection; below
// this the point has no meaningful covariance (triangulate_pixel rejects such rays far earlier,
// at |cos| < min_ray_plane_cos).
constexpr double kMinRelativeDeterminant = 1e-12;

bool invert_intersection_matrix(const Eigen::Matrix<double, 2, 3>& d_uv_d_point,
                                const Eigen::Vector3d& normal, Eigen::Matrix3d* a_inverse) {
  Eigen::Matrix3d a;
  a.topRows<2>() = d_uv_d_point;
  a.row(2) = normal.transpose();
  const double scale = a.row(0).norm() * a.row(1).norm() * a.row(2).norm();
  const double det = a.determinant();
  if (!std::isfinite(det) || !(std::abs(det) > kMinRelativeDeterminant * scale)) return false;
  *a_inverse = a.inverse();
  return true;
}

void check_uv_covariance(const Eigen::Matrix2d& c, const std::string& where) {
  if (!c.allFinite()) throw InputError(where + ": uv_covariance_px2 is not finite");
  if (std::abs(c(0, 1) - c(1, 0)) > 1e-12 * std::max(1.0, c.cwiseAbs().maxCoeff()))
    throw InputError(where + ": uv_covariance_px2 is not symmetric");
  if (c(0, 0) < 0 || c(1, 1) < 0 || c(0, 0) * c(1, 1) - c(0, 1) * c(0, 1) < -1e-12 * c.squaredNorm())
    throw InputError(where + ": uv_covariance_px2 is not positive semi-definite");
}

}  // namespace

void PointUncertaintyOptions::validate() const {
  require(std::isfinite(stage_position_u_mm) && stage_position_u_mm >= 0,
          "point uncertainty options", "stage_position_u_mm must be finite and >= 0 (1 sigma, mm)");
  triangulation.validate();
}

PointObservation PointObservation::from_stripe(const Eigen::Vector2d& uv_px,
                                               double stage_position_mm, double sigma_v_px,
                                               int frame) {
  PointObservation o;
  o.uv_px = uv_px;
  o.stage_position_mm = stage_position_mm;
  o.uv_covariance_px2(1, 1) = sigma_v_px * sigma_v_px;
  o.frame = frame;
  return o;
}

std::optional<PointJacobian> point_jacobian_at(const SheetOfLightSensor& sensor,
                                               const Eigen::Vector3d& p_in_cam,
                                               double stage_position_mm,
                                               bool with_sensor_parameters) {
  Eigen::Matrix<double, 2, 3> d_uv_d_point;
  Eigen::Matrix<double, 2, Eigen::Dynamic> d_uv_d_camera;
  if (!project(sensor.camera, p_in_cam, &d_uv_d_point,
               with_sensor_parameters ? &d_uv_d_camera : nullptr))
    return std::nullopt;
  const Eigen::Vector3d& n_p = sensor.laser_plane_in_cam.normal;
  const Eigen::Vector3d& n_d = sensor.stage_direction_in_cam;
  Eigen::Matrix3d a_inv;
  if (!invert_intersection_matrix(d_uv_d_point, n_p, &a_inv)) return std::nullopt;

  PointJacobian j;
  j.p_in_scan = scan_from_cam_at(sensor, p_in_cam, stage_position_mm);
  j.d_p_d_uv = a_inv.leftCols<2>();
  j.d_p_d_stage_position = -n_d;
  if (with_sensor_parameters) {
    const int n_cam = num_params(sensor.camera.model);
    const int i_plane = laser_plane_parameter_index(sensor.camera.model);
    const int i_stage = stage_parameter_index(sensor.camera.model);
    j.d_p_d_sensor.resize(3, n_cam + 7);
    j.d_p_d_sensor.leftCols(n_cam) = -j.d_p_d_uv * d_uv_d_camera;
    const Eigen::Matrix3d tangent_p = Eigen::Matrix3d::Identity() - n_p * n_p.transpose();
    j.d_p_d_sensor.middleCols<3>(i_plane) = -a_inv.col(2) * (p_in_cam.transpose() * tangent_p);
    j.d_p_d_sensor.col(i_plane + 3) = -a_inv.col(2);
    j.d_p_d_sensor.middleCols<3>(i_stage) =
        -stage_position_mm * (Eigen::Matrix3d::Identity() - n_d * n_d.transpose());
  }
  return j;
}

std::optional<PointJacobian> point_jacobian(const SheetOfLightSensor& sensor,
                                            const Eigen::Vector2d& uv_px,
                                            double stage_position_mm,
                                            const TriangulationOptions& options,
                                            bool with_sensor_parameters) {
  const auto p_cam = triangulate_pixel(sensor, uv_px, options);
  if (!p_cam) return std::nullopt;
  return point_jacobian_at(sensor, *p_cam, stage_position_mm, with_sensor_parameters);
}

std::optional<PointCovariance> point_covariance(const SheetOfLightSensor& sensor,
                                                const PointObservation& observation,
                                                const PointUncertaintyOptions& options) {
  options.validate();
  check_uv_covariance(observation.uv_covariance_px2, "point observation");
  const bool calibration = options.calibration && sensor.covariance.size() > 0;
  const auto j = point_jacobian(sensor, observation.uv_px, observation.stage_position_mm,
                                options.triangulation, calibration);
  if (!j) return std::nullopt;
  PointCovariance c;
  c.p_in_scan = j->p_in_scan;
  c.stripe = j->d_p_d_uv * observation.uv_covariance_px2 * j->d_p_d_uv.transpose();
  const double u_d = options.stage_position_u_mm;
  c.stage = (u_d * u_d) * j->d_p_d_stage_position * j->d_p_d_stage_position.transpose();
  if (calibration) {
    c.calibration = j->d_p_d_sensor * sensor.covariance * j->d_p_d_sensor.transpose();
    c.calibration_known = true;
  }
  return c;
}

bool random_point_covariance_at(const SheetOfLightSensor& sensor, const Eigen::Vector3d& p_in_cam,
                                double sigma_v_px, double stage_position_u_mm,
                                Eigen::Matrix3d* covariance_mm2) {
  Eigen::Matrix<double, 2, 3> d_uv_d_point;
  if (!project(sensor.camera, p_in_cam, &d_uv_d_point)) return false;
  Eigen::Matrix3d a_inv;
  if (!invert_intersection_matrix(d_uv_d_point, sensor.laser_plane_in_cam.normal, &a_inv))
    return false;
  const Eigen::Vector3d d_p_d_v = a_inv.col(1);
  const Eigen::Vector3d& n_d = sensor.stage_direction_in_cam;
  *covariance_mm2 = (sigma_v_px * sigma_v_px) * d_p_d_v * d_p_d_v.transpose() +
                    (stage_position_u_mm * stage_position_u_mm) * n_d * n_d.transpose();
  return true;
}

double PointPairUncertainty::u_distance_mm() const {
  return std::hypot(u_distance_random_mm, u_distance_calibration_mm);
}

PointPairUncertainty point_pair_uncertainty(const SheetOfLightSensor& sensor,
                                            const PointObservation& first,
                                            const PointObservation& second,
                                            const PointUncertaintyOptions& options) {
  options.validate();
  check_uv_covariance(first.uv_covariance_px2, "point 1");
  check_uv_covariance(second.uv_covariance_px2, "point 2");
  const bool calibration = options.calibration && sensor.covariance.size() > 0;
  const auto j1 = point_jacobian(sensor, first.uv_px, first.stage_position_mm,
                                 options.triangulation, calibration);
  const auto j2 = point_jacobian(sensor, second.uv_px, second.stage_position_mm,
                                 options.triangulation, calibration);
  auto pixel = [](const PointObservation& o) {
    return "(" + std::to_string(o.uv_px.x()) + ", " + std::to_string(o.uv_px.y()) + ")";
  };
  if (!j1) throw InputError("point 1: pixel " + pixel(first) + " cannot be triangulated");
  if (!j2) throw InputError("point 2: pixel " + pixel(second) + " cannot be triangulated");

  PointPairUncertainty r;
  r.difference_mm = j1->p_in_scan - j2->p_in_scan;
  r.distance_mm = r.difference_mm.norm();
  if (!(r.distance_mm > 0))
    throw NumericalError("point pair: the two points coincide, the distance has no gradient");
  r.random = j1->d_p_d_uv * first.uv_covariance_px2 * j1->d_p_d_uv.transpose() +
             j2->d_p_d_uv * second.uv_covariance_px2 * j2->d_p_d_uv.transpose();
  // The stage term: independent readings, or one shared reading (same frame: d₁ − d₂ = 0
  // exactly, and both points move together).
  const double u_d2 = options.stage_position_u_mm * options.stage_position_u_mm;
  const bool same_frame = first.frame >= 0 && first.frame == second.frame;
  if (same_frame) {
    const Eigen::Vector3d g = j1->d_p_d_stage_position - j2->d_p_d_stage_position;
    r.random += u_d2 * g * g.transpose();
  } else {
    r.random += u_d2 * (j1->d_p_d_stage_position * j1->d_p_d_stage_position.transpose() +
                        j2->d_p_d_stage_position * j2->d_p_d_stage_position.transpose());
  }
  if (calibration) {
    const Eigen::Matrix<double, 3, Eigen::Dynamic> j_cal = j1->d_p_d_sensor - j2->d_p_d_sensor;
    r.calibration = j_cal * sensor.covariance * j_cal.transpose();
    r.calibration_known = true;
  }
  const Eigen::Vector3d g = r.difference_mm / r.distance_mm;
  r.u_distance_random_mm = std::sqrt(std::max(0.0, g.dot(r.random * g)));
  r.u_distance_calibration_mm = std::sqrt(std::max(0.0, g.dot(r.calibration * g)));
  return r;
}

}  // namespace tracemet
