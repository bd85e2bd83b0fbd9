// The pose of a calibration target in the camera frame, as the calibration estimates it:
// an angle-axis rotation (rad; the rotation vector of cv::Rodrigues and ceres::AngleAxis*,
// |ω| = angle, direction = axis) and a translation (mm):
//     p_in_cam = R(ω) · p_in_target + t.
// Parameter vector order (also of its 6x6 covariance and of Jacobian columns): [ωx, ωy, ωz,
// tx, ty, tz].
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace tracemet {

using Vector6d = Eigen::Matrix<double, 6, 1>;

struct AngleAxisPose {
  Eigen::Vector3d angle_axis = Eigen::Vector3d::Zero();      // rad
  Eigen::Vector3d translation_mm = Eigen::Vector3d::Zero();  // mm

  [[nodiscard]] Eigen::Matrix3d rotation() const;
  [[nodiscard]] Eigen::Isometry3d isometry() const;  // b_from_a as an Eigen transform
  [[nodiscard]] Vector6d to_vector() const;
  [[nodiscard]] static AngleAxisPose from_vector(const Vector6d& v);
  [[nodiscard]] static AngleAxisPose from_isometry(const Eigen::Isometry3d& b_from_a);
};

// R(ω) by Rodrigues' formula (series expansion below 1e-4 rad, exact to double precision).
[[nodiscard]] Eigen::Matrix3d angle_axis_to_rotation(const Eigen::Vector3d& angle_axis);
// ω with |ω| in [0, π] for a rotation matrix (Eigen::AngleAxisd).
[[nodiscard]] Eigen::Vector3d rotation_to_angle_axis(const Eigen::Matrix3d& rotation);

// p_in_cam = R(ω) p + t and, if requested, its 3x6 Jacobian with respect to [ω, t]:
//   d(R p)/dω = -R [p]× J_r(ω),  J_r(ω) = I - (1 - cos θ)/θ² [ω]× + (θ - sin θ)/θ³ [ω]×²
// (right Jacobian of SO(3), θ = |ω|), d/dt = I. Checked against finite differences and
// against ceres::AngleAxisRotatePoint in tests/calib.
[[nodiscard]] Eigen::Vector3d transform_point(const Vector6d& pose, const Eigen::Vector3d& p,
                                              Eigen::Matrix<double, 3, 6>* d_p_d_pose = nullptr);

}  // namespace tracemet
