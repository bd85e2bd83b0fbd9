// Internal to lib/calib (calibrate_central): the starting point of the Scheimpflug (tilted
// sensor, OpenCV CALIB_TILTED_MODEL) refinement from a pinhole calibration of the same views.
//
// Why a pinhole fit determines the tilt (camera/camera.h: u = K·Tilt(τ)·distort(x), Tilt =
// projZ(R)·R, R = Ry(τy)·Rx(τx)):
//  - Without distortion the tilted camera equals a pinhole camera exactly, with
//      fx' = fx·R22, fy' = fy·R22, cx' = cx − fx·R02, cy' = cy − fy·R12
//    and every pose rotated by R (a ray x of the tilted frame is the ray y = R x of the
//    pinhole frame), so the tilt is not observable from the perspective alone.
//  - The distortion of the tilted camera is centred on its own axis, i.e. at
//    c(τ) = (R02/R22, R12/R22) in the pinhole's normalised coordinates, not at the pinhole's
//    principal point. Radial distortion k1 decentred by c is, to first order in c, exactly the
//    pinhole's radial distortion plus the tangential terms p1 = −k1·c_y, p2 = −k1·c_x (what is
//    left is of second order in c: a scale, mostly absorbed by fx, fy, and a shift). So a
//    pinhole fit with tangential terms measures c, hence τ:
//      c = (−p2/k1, −p1/k1),  τy = −atan(c_x),  τx = atan(c_y·cos τy).
//    The same identity is why tangential terms and a free tilt cannot be estimated together
//    (calib/intrinsics.h): they describe the same first-order image change.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "calib/pose.h"

namespace tracemet::calib_detail {

// R(τ) = Ry(τy)·Rx(τx) of OpenCV's computeTiltProjectionMatrix (rad).
[[nodiscard]] Eigen::Matrix3d tilt_rotation(double tau_x, double tau_y);

// The tilt (τx, τy), rad, implied by the decentred radial distortion of a pinhole solution
// (params in camera.h pinhole storage order: fx, fy, cx, cy, k1, k2, p1, p2, k3), see above.
// nullopt when k1 is 0 or the result is not finite or not within |τ| < π/4 (no radial
// distortion to be decentred: the tilt is not observable).
[[nodiscard]] std::optional<Eigen::Vector2d> tilt_from_decentering(
    const Eigen::VectorXd& pinhole_params);

struct TiltedStart {
  Eigen::VectorXd camera;       // Scheimpflug params, camera.h storage order (11)
  std::vector<Vector6d> poses;  // cam_from_target [ω, t] in the tilted camera's frame
};

// The Scheimpflug camera with tilt (tau_x, tau_y) and poses that reproduce the pinhole
// solution (pinhole_params as above, poses [ω, t] of cam_from_target) exactly where the
// distortion is zero, with k1, k2, k3 kept and the tangential terms reduced by the
// decentring that the tilt accounts for (p1 + k1·c_y(τ), p2 + k1·c_x(τ)); with
// keep_tangential false they are 0. |τ| < π/4 (the caller checks).
[[nodiscard]] TiltedStart tilted_equivalent(const Eigen::VectorXd& pinhole_params,
                                            const std::vector<Vector6d>& pinhole_poses,
                                            double tau_x, double tau_y, bool keep_tangential);

}  // namespace tracemet::calib_detail
