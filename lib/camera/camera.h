// Camera models of tracemet: project a point in the camera frame to a pixel, back-project a
// pixel to a ray, with Jacobians for the uncertainty layer.
//
// Frames and units (docs/conventions.md): the camera frame has +z along the optical axis
// (towards the scene), +x along image columns, +y along image rows; mm. Pixels (u, v) =
// (column, row), origin at the centre of the top-left pixel (OpenCV convention).
//
// Models and the storage order of `Camera::params` (this order is also the column order of
// every d_uv_d_params Jacobian):
//
//  kTelecentric (seed 000 eq 4-5, orthographic, plus radial distortion about a centre):
//      [0] m_px_per_mm  magnification / pixel pitch (M/δu), px per mm on the object
//      [1] u0, [2] v0   image of the optical axis, px
//      [3] k1 (1/mm²), [4] k2 (1/mm⁴)  radial distortion in the object-side metric plane
//      [5] xd_mm, [6] yd_mm            distortion centre in the camera frame, mm
//    x_u = (x, y) - c, r² = |x_u|², x_d = c + x_u (1 + k1 r² + k2 r⁴), u = m x_d + u0,
//    v = m y_d + v0. z does not affect the pixel. Back-projection gives a ray parallel to +z
//    starting in the plane z = 0.
//
//  kPinhole (Brown–Conrady, identical to OpenCV's 5-coefficient model):
//      [0] fx, [1] fy (px), [2] cx, [3] cy (px), [4] k1, [5] k2, [6] p1, [7] p2, [8] k3
//
//  kScheimpflug (pinhole + tilted sensor, identical to OpenCV's CALIB_TILTED_MODEL, seed 003
//    eq 13-15): the 9 pinhole parameters, then [9] tau_x, [10] tau_y (rad). With both
//    tilts 0 it equals kPinhole.
//    Back-projection of pinhole and Scheimpflug gives a ray from the origin (the projection
//    centre) through the undistorted point, direction normalised.
//
// Failure modes: project() of a point with z <= 0 for the central models returns nullopt;
// back_project() returns nullopt when the Newton undistortion does not converge (pixels far
// outside the calibrated field). Neither throws on numeric input.
//   Both also return nullopt where the model is not one-to-one, because a pixel there has a
// second, physical preimage and the value would be silently wrong: the radial factor
// (1 + k1 r² + ...) <= 0, det(d x_distorted / d x_undistorted) <= 0 (past the fold of the
// distortion polynomial), or, for kScheimpflug, the point lies behind the tilted sensor
// (third component of matTilt·(x_d, y_d, 1) <= 0). Inside a calibrated field none of these
// happen; OpenCV's projectPoints returns a meaningless pixel there instead. Non-finite input
// gives nullopt. A camera whose params has the wrong size is an InputError (validate() it).
// When nullopt is returned the Jacobian outputs are left untouched.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/json_reader.h"
#include "geometry/ray.h"

namespace tracemet {

enum class CameraModel { kTelecentric, kPinhole, kScheimpflug };

// "telecentric" | "pinhole" | "scheimpflug"
[[nodiscard]] std::string to_string(CameraModel model);
// InputError naming `where` for an unknown name.
[[nodiscard]] CameraModel camera_model_from_string(const std::string& name,
                                                   const std::string& where);
[[nodiscard]] int num_params(CameraModel model);
// Names of the parameters in storage order, as used in JSON ("m_px_per_mm", "u0", ...).
[[nodiscard]] const std::vector<std::string>& param_names(CameraModel model);

struct Camera {
  CameraModel model = CameraModel::kTelecentric;
  int width = 0;   // full sensor, px
  int height = 0;  // full sensor, px
  Eigen::VectorXd params;  // see the storage order above

  [[nodiscard]] bool is_telecentric() const { return model == CameraModel::kTelecentric; }
  // Throws InputError "<where>: ..." for a wrong parameter count, non-finite values,
  // non-positive magnification/focal length, non-positive size, |tau| >= pi/4.
  void validate(const std::string& where) const;
};

// Convenience constructors (all distortion terms default to zero).
[[nodiscard]] Camera make_telecentric_camera(int width, int height, double m_px_per_mm, double u0,
                                             double v0, double k1 = 0, double k2 = 0,
                                             double xd_mm = 0, double yd_mm = 0);
[[nodiscard]] Camera make_pinhole_camera(int width, int height, double fx, double fy, double cx,
                                         double cy, double k1 = 0, double k2 = 0, double p1 = 0,
                                         double p2 = 0, double k3 = 0);
[[nodiscard]] Camera make_scheimpflug_camera(int width, int height, double fx, double fy,
                                             double cx, double cy, double tau_x, double tau_y,
                                             double k1 = 0, double k2 = 0, double p1 = 0,
                                             double p2 = 0, double k3 = 0);

// Projects a point in the camera frame (mm) to a pixel. Optional Jacobians (may be null):
// d_uv_d_point is 2x3 (rows u, v; columns x, y, z), d_uv_d_params is 2 x num_params in the
// storage order above. Analytic, checked against finite differences in tests/camera.
// d_uv_d_params is resized to 2 x num_params (this allocates only when its size differs, so
// reuse one matrix in loops); with both pointers null nothing is allocated.
[[nodiscard]] std::optional<Eigen::Vector2d> project(
    const Camera& camera, const Eigen::Vector3d& p_in_cam,
    Eigen::Matrix<double, 2, 3>* d_uv_d_point = nullptr,
    Eigen::Matrix<double, 2, Eigen::Dynamic>* d_uv_d_params = nullptr);

struct BackProjectOptions {
  // Newton iterations of the undistortion, >= 0 (0 accepts only the distortion-free guess).
  int max_iterations = 20;
  // Stop when |reprojection error| (Euclidean, px) is below this; > 0. The rounding of
  // u = fx·x + cx is ~1e-12 px, so values down to ~1e-11 are reachable.
  double tolerance_px = 1e-10;
  // InputError "<where>: ..." for max_iterations < 0 or a non-positive/non-finite tolerance.
  // back_project() does not call it (invalid options just give nullopt).
  void validate(const std::string& where) const;
};

// The ray in the camera frame on which every point imaging to `uv` lies. The distortion is
// inverted by Newton iteration on the full forward model (not cv::undistortPoints, which is
// unreliable for the tilted model). nullopt if Newton does not reach tolerance_px.
[[nodiscard]] std::optional<Ray> back_project(const Camera& camera, const Eigen::Vector2d& uv,
                                              const BackProjectOptions& options = {});

// JSON: {"model": "telecentric", "width": W, "height": H, "params": {"m_px_per_mm": ..., ...}}
// Every parameter of the model is required; unknown fields are an InputError naming them.
// Json (nlohmann::json) keeps members sorted, so files list the params alphabetically; reading
// does not depend on the order. camera_from_json() ends with validate(where).
[[nodiscard]] Json to_json(const Camera& camera);
[[nodiscard]] Camera camera_from_json(const Json& json, const std::string& where);

}  // namespace tracemet
