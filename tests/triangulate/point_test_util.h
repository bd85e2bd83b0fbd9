// Helpers of the point-uncertainty tests: sensors of the three camera models, covariances of unit
// vectors and of whole sensors.
#pragma once

#include <Eigen/Dense>
#include <cmath>

#include "core/random.h"
#include "triangulate/sensor.h"

namespace tracemet::test {

// An orthonormal basis (columns) of the plane ⟂ n.
inline Eigen::Matrix<double, 3, 2> tangent_basis(const Eigen::Vector3d& n) {
  Eigen::Matrix<double, 3, 2> b;
  b.col(0) = n.unitOrthogonal();
  b.col(1) = n.cross(b.col(0)).normalized();
  return b;
}

// The rank-2 covariance (V·n = 0) of a unit vector n whose first two components have
// independent errors with σ₁, σ₂ and whose third follows from n·δn = 0 (n₃ ≠ 0):
// δn = G·(δn₁, δn₂), G = [1 0; 0 1; −n₁/n₃ −n₂/n₃], V = G·diag(σ₁², σ₂²)·Gᵀ.
// Seed 000 Table 1 states three σ's per unit vector, rounded; they are consistent with this
// form (the tests check the derived σ₃), and an exact rank-2 matrix needs one of them derived.
inline Eigen::Matrix3d unit_vector_covariance(const Eigen::Vector3d& n, double sigma1,
                                              double sigma2) {
  Eigen::Matrix<double, 3, 2> g;
  g << 1, 0, 0, 1, -n.x() / n.z(), -n.y() / n.z();
  const Eigen::Matrix3d v =
      g * Eigen::Vector2d(sigma1 * sigma1, sigma2 * sigma2).asDiagonal() * g.transpose();
  // G is tangent only to first order if |n| != 1; project exactly.
  const Eigen::Matrix3d t = Eigen::Matrix3d::Identity() - n * n.transpose() / n.squaredNorm();
  return t * v * t.transpose();
}

// Sensors with every distortion term non-zero, in the seed 000 / simulator geometry.
inline SheetOfLightSensor test_sensor(CameraModel model) {
  SheetOfLightSensor s;
  s.id = "point-uncertainty-test-" + to_string(model);
  s.laser_plane_in_cam.normal = Eigen::Vector3d(-0.00982, -0.86241, 0.50612).normalized();
  s.stage_direction_in_cam = Eigen::Vector3d(-0.02641, -0.86659, 0.49832).normalized();
  if (model == CameraModel::kTelecentric) {
    s.camera = make_telecentric_camera(2456, 2058, 0.4269 / 0.00345, 1227.5, 1028.5, -5e-6, 3e-9,
                                       0.1, -0.2);
    s.laser_plane_in_cam.d = 0.02;
  } else {
    constexpr double kF = 25.0 / 0.00345;
    s.camera = model == CameraModel::kPinhole
                   ? make_pinhole_camera(2456, 2058, kF, kF * 1.001, 1230, 1027, -0.08, 0.1, 1e-4,
                                         -2e-4, 0.02)
                   : make_scheimpflug_camera(2456, 2058, kF, kF * 1.001, 1230, 1027, 0.05, -0.02,
                                             -0.08, 0.1, 1e-4, -2e-4, 0.02);
    s.laser_plane_in_cam.d = -s.laser_plane_in_cam.normal.dot(Eigen::Vector3d(0, 0, 60));
  }
  return s;
}

// A full joint covariance for `sensor`: per-parameter σ's of a plausible calibration, random
// correlations between all parameters (camera ↔ plane ↔ stage too), then the unit-vector rows
// and columns projected onto their tangent planes, so the n_p and n_d blocks are rank 2 as a
// calibration produces them.
inline Eigen::MatrixXd test_sensor_covariance(const SheetOfLightSensor& sensor, Rng& rng) {
  Eigen::VectorXd sigma;
  if (sensor.camera.is_telecentric()) {
    sigma.resize(7);
    sigma << 5e-3, 0.3, 0.3, 1e-6, 1e-9, 0.05, 0.05;
  } else {
    sigma.resize(sensor.camera.model == CameraModel::kPinhole ? 9 : 11);
    sigma.head(9) << 5.0, 5.0, 2.0, 2.0, 1e-3, 1e-2, 1e-5, 1e-5, 1e-2;
    if (sigma.size() == 11) sigma.tail(2) << 1e-4, 1e-4;
  }
  const int n_cam = static_cast<int>(sigma.size());
  Eigen::VectorXd all(n_cam + 7);
  all.head(n_cam) = sigma;
  all.tail(7) << 2e-4, 2e-4, 2e-4, 1e-3, 1e-4, 1e-4, 1e-4;
  const int n = static_cast<int>(all.size());
  Eigen::MatrixXd g(n, n + 3);
  for (int i = 0; i < g.rows(); ++i)
    for (int k = 0; k < g.cols(); ++k) g(i, k) = rng.normal();
  Eigen::MatrixXd c = g * g.transpose();
  const Eigen::VectorXd inv_sd = c.diagonal().cwiseSqrt().cwiseInverse();
  c = inv_sd.asDiagonal() * c * inv_sd.asDiagonal();  // a correlation matrix
  c = all.asDiagonal() * c * all.asDiagonal();
  Eigen::MatrixXd p = Eigen::MatrixXd::Identity(n, n);
  const Eigen::Vector3d& np = sensor.laser_plane_in_cam.normal;
  const Eigen::Vector3d& nd = sensor.stage_direction_in_cam;
  p.block<3, 3>(n_cam, n_cam) = Eigen::Matrix3d::Identity() - np * np.transpose();
  p.block<3, 3>(n_cam + 4, n_cam + 4) = Eigen::Matrix3d::Identity() - nd * nd.transpose();
  const Eigen::MatrixXd v = p * c * p.transpose();
  return 0.5 * (v + v.transpose());
}

// `sensor` moved by δθ (sensor_parameter_names() order): camera parameters added, the laser
// normal and stage direction added and re-normalised, the plane offset added. For tests that
// check a linear prediction S·δθ against a re-reconstruction with the moved sensor.
inline SheetOfLightSensor perturbed_sensor(const SheetOfLightSensor& sensor,
                                           const Eigen::VectorXd& delta) {
  SheetOfLightSensor perturbed = sensor;
  const int lp = laser_plane_parameter_index(sensor.camera.model);
  const int st = stage_parameter_index(sensor.camera.model);
  for (int i = 0; i < lp; ++i) perturbed.camera.params[i] += delta(i);
  perturbed.laser_plane_in_cam.normal =
      (sensor.laser_plane_in_cam.normal + delta.segment<3>(lp)).normalized();
  perturbed.laser_plane_in_cam.d += delta(lp + 3);
  perturbed.stage_direction_in_cam =
      (sensor.stage_direction_in_cam + delta.segment<3>(st)).normalized();
  return perturbed;
}

}  // namespace tracemet::test
