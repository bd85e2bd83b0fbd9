// Intrinsic calibration of a central camera (pinhole + Brown distortion, or Scheimpflug =
// OpenCV's tilted model; camera/camera.h) from views of a planar target, with the covariance
// of every estimated parameter.
//
// Method (seed 004 §3.5.1-3.5.3, Zhang 2000; seed 003 §2.3 for the tilt):
//  1. cv::calibrateCamera (pinhole, the distortion terms selected in the options) gives the
//     initial intrinsics and the poses cam_from_target of every view.
//  2. Degeneracy checks on that solution: the target normals of the views must span at least
//     min_normal_spread_rad (parallel target planes leave the focal length unobservable).
//  3. Ceres refinement (Levenberg-Marquardt, dense Schur) of the intrinsics and all poses,
//     minimising Σ |(project(camera, R(ω_i) X_k + t_i) - uv_ik) / σ_i|² with tracemet's own
//     camera model and analytic Jacobians (calib/reprojection_cost.h). For the Scheimpflug
//     model it starts from the tilted camera that is equivalent to the pinhole solution
//     (calib/tilt_start.h: K and poses transformed exactly, the distortion re-centred), with
//     the tilt that reprojects better of (initial_tau_x, initial_tau_y) and, when the tilt is
//     free, the tilt measured by the pinhole fit's decentred distortion (so OpenCV's fit then
//     estimates p1, p2 even when the refinement does not).
//  4. Covariance of all free parameters from ceres::Covariance (dense SVD), scaled by the
//     a-posteriori variance factor s0² = 2·final_cost / (N_residuals − N_free_params), i.e.
//     the detection σ is estimated from the residuals instead of trusted from the prior, and
//     checked to be a valid linearisation (calib/camera_refinement.h).
//
// Observability notes (what the covariance will tell you):
//  - A planar target scaled by s with all translations scaled by s gives the same images, so
//    the intrinsics do not depend on the pitch; the pitch uncertainty u_pitch_mm enters only
//    the translations: cov(t_i) += (u_pitch/pitch)² t_i t_iᵀ (fully correlated between views;
//    only the per-view blocks are stored).
//  - Without lens distortion the tilted model equals a pinhole camera with a rotated pose
//    and scaled/shifted K (K·Tilt = K·projZ(R)·R), so tau is observable only through the
//    distortion terms; with little distortion its σ is large, and with none the covariance is
//    rank-deficient, which is reported as a NumericalError (fix the tilt or add distortion).
//  - The tilt and the tangential terms p1, p2 have the same first-order effect: the tilt moves
//    the centre of the radial distortion away from the perspective principal point, and a
//    decentred k1 is exactly k1 plus tangential terms to first order (calib/tilt_start.h). So
//    the Scheimpflug model with a free tilt does not estimate p1, p2 by default. Estimated
//    together (estimate_tangential = true), they are told apart only by second-order effects:
//    a pinhole fit with p1, p2 reproduces exact images of the simulator's Scheimpflug camera
//    (f = 7246 px, k1 = -0.08, τx = 0.05 rad) to 0.0002 px RMS, and with 15 views at 0.05 px
//    σ(τ) would be 0.2-0.3 rad; the refinement then crawls to max_iterations or its
//    covariance fails the linearisation check, both NumericalErrors naming the cause.
//
// Failure modes (nothing is returned, no file is written):
//  - InputError: invalid options; model telecentric (calib/telecentric.h); a detection whose point count differs
//    from the target; views of different image sizes (both named); fewer than min_views views
//    with the target found (the missing ones named).
//  - NumericalError: all target planes nearly parallel (the spread is stated); OpenCV's
//    initial calibration fails; Ceres fails or does not converge within max_iterations; the
//    covariance cannot be computed (rank-deficient: a parameter is not observable) or is not a
//    valid linearisation (the parameters involved are named).
// Views whose target was not found are skipped with a warning in the summary when enough
// views remain.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "calib/detect.h"
#include "calib/pose.h"
#include "calib/target.h"
#include "camera/camera.h"
#include "core/json_reader.h"

namespace tracemet {

struct CentralCalibrationOptions {
  // kPinhole or kScheimpflug (kTelecentric is calibrated elsewhere: InputError here).
  CameraModel model = CameraModel::kPinhole;
  // Which Brown distortion terms are estimated; the others stay 0. The defaults are OpenCV's
  // default 5-coefficient model. Drop k3 (and tangential terms) for long focal lengths where
  // they are not observable and only inflate the covariance.
  bool estimate_k1 = true;
  bool estimate_k2 = true;
  bool estimate_k3 = true;
  // p1, p2. Unset: estimated, except for the Scheimpflug model with a free tilt, whose tilt
  // has the same first-order effect (see the observability notes above); tangential_estimated()
  // resolves it.
  std::optional<bool> estimate_tangential;
  // Keep (cx, cy) at the image centre ((width - 1)/2, (height - 1)/2) px.
  bool fix_principal_point = false;
  // Scheimpflug only: keep tau at the initial values instead of estimating it.
  bool fix_tilt = false;
  // Scheimpflug only: starting tilt, rad, |tau| < pi/4 (e.g. the design value of the mount;
  // seed 003 uses the Scheimpflug angle from the optical design). With a free tilt the
  // refinement starts from this or the tilt measured by the pinhole fit, whichever reprojects
  // better (method step 3); with fix_tilt it is the tilt.
  double initial_tau_x = 0;
  double initial_tau_y = 0;
  // Minimum number of views with the target found, >= 3.
  int min_views = 4;
  // Minimum largest angle between the target normals of any two views, rad (> 0). Below it
  // the target planes are "nearly parallel" and the focal length is not observable (Zhang's
  // degenerate configuration). The default 0.05 rad ≈ 2.9°; good sets span 20-60°.
  double min_normal_spread_rad = 0.05;
  // Ceres Levenberg-Marquardt limits (ceres::Solver::Options fields of the same names).
  int max_iterations = 200;
  double function_tolerance = 1e-12;   // relative cost change
  double gradient_tolerance = 1e-12;   // max-norm of the projected gradient, relative
  double parameter_tolerance = 1e-12;  // relative step size

  // InputError "<where>: ..." naming the offending field.
  void validate(const std::string& where) const;
  // estimate_tangential, or its default for the model (see there).
  [[nodiscard]] bool tangential_estimated() const;
};

// ---- Shared by every camera calibration (central here, telecentric in calib/telecentric.h).

struct CalibratedView {
  std::string image_name;
  std::string image_sha256;  // may be empty (synthetic views)
  AngleAxisPose cam_from_target;
  // Covariance of [ω (rad), t (mm)], including the pitch uncertainty in t (see above). Rows and
  // columns of pose entries that the calibration holds fixed (tz of a telecentric view) are 0.
  Eigen::Matrix<double, 6, 6> pose_covariance = Eigen::Matrix<double, 6, 6>::Zero();
  // Cross-covariance camera params (rows, storage order) x pose (columns), num_params x 6.
  Eigen::MatrixXd camera_pose_covariance;
  int num_points = 0;
  double rms_px = 0;  // sqrt(mean over points of |residual|²), px
};

struct CameraCalibrationSummary {
  // "not run" until the solver ran; then Ceres' termination type ("CONVERGENCE") and message.
  std::string termination = "not run";
  int iterations = 0;
  double initial_cost = 0;  // Ceres cost (½ Σ weighted r²) at the initial estimate
  double final_cost = 0;
  // RMS reprojection error of the initial estimate (as rms_px below), px: cv::calibrateCamera's
  // for the central models, the closed-form solution's for the telecentric one.
  double initial_rms_px = 0;
  double solve_time_s = 0;            // initial estimate + Ceres solve + covariance, wall clock
  std::vector<std::string> warnings;  // skipped views, refinement worse than OpenCV, ...
};
using CentralCalibrationSummary = CameraCalibrationSummary;

// What every camera calibration returns; the model-specific result adds its options.
struct CameraCalibrationResult {
  Camera camera;  // params in camera.h storage order
  // num_params x num_params, storage order; rows/columns of fixed parameters are zero.
  Eigen::MatrixXd camera_covariance;
  std::vector<CalibratedView> views;  // the views used, in input order
  // A-posteriori standard deviation of one image coordinate, px:
  // sqrt(Σ |r_px|² / (N_residuals − N_free_params)), pooled over all views.
  double sigma_px = 0;
  // s0² = 2·final_cost / (N_residuals − N_free_params) (dimensionless, weighted residuals);
  // (sigma_px / prior σ)² when all views have the same prior. Scales the covariance.
  double variance_factor = 0;
  // RMS reprojection error sqrt(Σ |r_px|² / N_points), px: cv::calibrateCamera's definition.
  double rms_px = 0;
  int num_points = 0;
  int num_residuals = 0;
  int num_free_params = 0;  // intrinsics estimated + the free pose entries of every view
  Target target;
  CameraCalibrationSummary summary;
  std::string date_utc;  // ISO 8601, e.g. "2025-01-31T12:00:00Z", when the calibration ran

  [[nodiscard]] int num_views() const { return static_cast<int>(views.size()); }
  // Standard uncertainties of the camera params (sqrt of the covariance diagonal).
  [[nodiscard]] Eigen::VectorXd camera_sigma() const;
};

struct CentralCalibrationResult : CameraCalibrationResult {
  CentralCalibrationOptions options;
};

// Calibrates the camera from target detections (one per image; those with found = false are
// skipped with a warning). See the file comment for method and failure modes.
[[nodiscard]] CentralCalibrationResult calibrate_central(
    const Target& target, const std::vector<TargetDetection>& detections,
    const CentralCalibrationOptions& options = {});

[[nodiscard]] Json to_json(const CentralCalibrationOptions& options);

// The calibration file content (schema "tracemet.camera_calibration/1"), for every model:
//   {"schema", "id" (SHA-256 of the content without id and date, first 16 hex digits),
//    "camera": camera JSON exactly as camera_from_json() reads it,
//    "param_names": [...], "camera_covariance": [[...], ...] (row-major, param_names order),
//    "camera_sigma": {"fx": ..., ...}, "rms_px", "sigma_px", "variance_factor",
//    "num_views", "num_points", "num_free_params",
//    "views": [{"image", "sha256", "rms_px", "num_points",
//               "cam_from_target": {"angle_axis": [3], "translation_mm": [3]},
//               "pose_covariance": [[6x6]]}, ...],
//    "target": {"id", "type", "rows", "cols", "pitch_mm", "u_pitch_mm", "certificate_number"},
//    "date_utc", "software": "tracemet <TRACEMET_VERSION>",
//    "options": {...}, "summary": {"termination", "iterations", "initial_cost", "final_cost",
//                                  "initial_rms_px", "warnings": [...]},
//    plus the model's `extra_members` (telecentric: "pose_convention", calib/telecentric.h)}.
// `options` is the model's options JSON; `extra_members` (an object) is merged at the top level
// before the id is computed.
[[nodiscard]] Json to_json(const CameraCalibrationResult& result, const Json& options,
                           const Json& extra_members = Json::object());
// to_json(result, to_json(result.options)).
[[nodiscard]] Json to_json(const CentralCalibrationResult& result);

}  // namespace tracemet
