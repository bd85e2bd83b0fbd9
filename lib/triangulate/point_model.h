// The scan point model of point_uncertainty.h as GUM engine models (lib/uncertainty): budgets,
// Monte Carlo validation and the `tracemet budget --scan` command use these.
//
// point_model(camera model): y = P (scan frame, mm) = f(u, v, d, θ) (seed 000 eq 18 for the
// telecentric camera, generalised to the distortion models and the pinhole / Scheimpflug camera
// with a laser plane n_p·p + d_p = 0 not through the origin):
//   inputs  "u_px", "v_px", "stage_position_mm", then sensor_parameter_names(model)
//           (camera.*, laser_plane.nx, ny, nz, d_mm, stage.dx, dy, dz)
//   outputs "x_mm", "y_mm", "z_mm"
// point_pair_model(camera model): seed 000 eq 19, the difference of two points measured with
// the same calibration (one set of sensor inputs, so its errors are fully correlated between
// them) and their distance:
//   inputs  "u1_px", "v1_px", "stage_position1_mm", "u2_px", "v2_px", "stage_position2_mm",
//           then sensor_parameter_names(model)
//   outputs "dx_mm", "dy_mm", "dz_mm" (P₁ − P₂), "distance_mm" (|P₁ − P₂|)
//
// The functor is written once for double and ceres::Jet: its own forward camera model (the
// formulas of camera.h, checked against project() in the tests), the undistortion by Newton
// iteration on it (values converged to 1e-10 px, then two more steps so that the derivatives
// are those of the converged solution), the ray-plane intersection, and P = p − d·n_d. The unit
// vectors n_p and n_d are normalised inside the model, as point_uncertainty.h's Jacobian does.
// It evaluates to false (NumericalError from the engine) where the undistortion does not
// converge, the distortion is not one-to-one, or a central ray meets the plane behind the camera.
#pragma once

#include <string>
#include <vector>

#include "triangulate/point_uncertainty.h"
#include "uncertainty/input_set.h"
#include "uncertainty/model.h"

namespace tracemet {

[[nodiscard]] std::vector<std::string> point_model_input_names(CameraModel model);
[[nodiscard]] uncertainty::Model point_model(CameraModel model);

// The inputs of point_model for one observation: joint block "stripe_position" (u_px, v_px)
// with uv_covariance_px2; "stage_position_mm" normal with u = options.stage_position_u_mm;
// joint block "calibration" with the sensor's parameters and sensor.covariance (all zero if
// that is empty or options.calibration is false). Throws what InputSet::add throws.
[[nodiscard]] uncertainty::InputSet point_inputs(const SheetOfLightSensor& sensor,
                                                 const PointObservation& observation,
                                                 const PointUncertaintyOptions& options = {});

[[nodiscard]] std::vector<std::string> point_pair_model_input_names(CameraModel model);
[[nodiscard]] uncertainty::Model point_pair_model(CameraModel model);

// Inputs of point_pair_model: blocks "stripe_position1", "stripe_position2", the two stage
// readings (correlation 1 when both points have the same frame >= 0), and "calibration".
[[nodiscard]] uncertainty::InputSet point_pair_inputs(const SheetOfLightSensor& sensor,
                                                      const PointObservation& first,
                                                      const PointObservation& second,
                                                      const PointUncertaintyOptions& options = {});

// The sensor's parameters in sensor_parameter_names() order (the estimates of "calibration").
[[nodiscard]] Eigen::VectorXd sensor_parameter_vector(const SheetOfLightSensor& sensor);

}  // namespace tracemet
