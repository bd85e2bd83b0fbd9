#include "calib/tilt_start.h"

#include <cmath>

namespace tracemet::calib_detail {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Pinhole storage order (camera.h).
constexpr int kFx = 0, kFy = 1, kCx = 2, kCy = 3, kK1 = 4, kK2 = 5, kP1 = 6, kP2 = 7, kK3 = 8;

}  // namespace

Eigen::Matrix3d tilt_rotation(double tau_x, double tau_y) {
  // As camera.cpp's tilt_matrices (OpenCV's matRotX, matRotY).
  const double cx = std::cos(tau_x), sx = std::sin(tau_x);
  const double cy = std::cos(tau_y), sy = std::sin(tau_y);
  Eigen::Matrix3d rot_x, rot_y;
  rot_x << 1, 0, 0, 0, cx, sx, 0, -sx, cx;
  rot_y << cy, 0, -sy, 0, 1, 0, sy, 0, cy;
  return rot_y * rot_x;
}

std::optional<Eigen::Vector2d> tilt_from_decentering(const Eigen::VectorXd& p) {
  if (!(p[kK1] != 0.0)) return std::nullopt;
  const double c_x = -p[kP2] / p[kK1], c_y = -p[kP1] / p[kK1];
  const double tau_y = -std::atan(c_x);
  const double tau_x = std::atan(c_y * std::cos(tau_y));
  if (!std::isfinite(tau_x) || !std::isfinite(tau_y) || !(std::abs(tau_x) < kPi / 4) ||
      !(std::abs(tau_y) < kPi / 4))
    return std::nullopt;
  return Eigen::Vector2d(tau_x, tau_y);
}

TiltedStart tilted_equivalent(const Eigen::VectorXd& p, const std::vector<Vector6d>& poses,
                              double tau_x, double tau_y, bool keep_tangential) {
  const Eigen::Matrix3d r = tilt_rotation(tau_x, tau_y);
  TiltedStart s;
  s.camera = Eigen::VectorXd::Zero(11);
  const double fx = p[kFx] / r(2, 2), fy = p[kFy] / r(2, 2);
  s.camera << fx, fy, p[kCx] + fx * r(0, 2), p[kCy] + fy * r(1, 2), p[kK1], p[kK2], 0, 0, p[kK3],
      tau_x, tau_y;
  if (keep_tangential) {
    // The decentring c(τ) that the tilt models is no longer needed in p1, p2.
    s.camera[6] = p[kP1] + p[kK1] * r(1, 2) / r(2, 2);
    s.camera[7] = p[kP2] + p[kK1] * r(0, 2) / r(2, 2);
  }
  // A ray y of the pinhole frame is x = Rᵀ y in the tilted frame.
  for (const Vector6d& pose : poses) {
    Vector6d t;
    t.head<3>() = rotation_to_angle_axis(r.transpose() * angle_axis_to_rotation(pose.head<3>()));
    t.tail<3>() = r.transpose() * pose.tail<3>();
    s.poses.push_back(t);
  }
  return s;
}

}  // namespace tracemet::calib_detail
