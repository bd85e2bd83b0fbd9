// Stage-direction calibration: the unit direction n_d, in the camera frame, along which the
// linear stage moves the part as its reading increases (SheetOfLightSensor::stage_direction_in_cam
// of triangulate/sensor.h: a point seen at reading d is at p_cam − d·n_d in the scan frame, i.e.
// the part moves by +d·n_d in the camera frame), with its covariance.
//
// Two estimators:
//  A. calibrate_stage_direction(): a planar target fixed on the stage is photographed at known
//     stage readings ("series"; only the stage moves within a series), seed 000 §3.3:
//     1. Initial value (eq 10-11): with the calibrated camera, the target points of every
//        capture in the camera frame (central: a pose per capture by PnP on back-projected
//        rays; telecentric: (x, y) of each point directly by back-projection, eq 5); per series
//        the least-squares slope of the point centroid against the reading, i.e. displacement
//        per mm; the slopes of all series averaged (weighted by Σ(d − d̄)²) and normalised.
//     2. Refinement (eq 12, generalised to all captures of all series at once): Ceres
//        Levenberg-Marquardt of one base pose cam_from_target per series (the pose at reading
//        0) and the direction, minimising Σ |(project(camera, R_s X_k + t_s + d_i·n_d) −
//        uv_ik) / σ_i|² over every capture i and target point k, analytic Jacobians (camera.h
//        and calib/pose.h). The camera is held fixed. The readings are taken as exact mm (the
//        stage scale is not estimated: seeds 000 and 001 trust it; a scale error shows up as
//        residual for central cameras and as a wrong |n_z| for telecentric ones, see below).
//        Central cameras: n_d = normalize(n_0 + E_0·θ), θ ∈ R², E_0 a tangent basis at the
//        initial n_0 (the full 3D direction is observable through the perspective).
//     3. Covariance: ceres::Covariance of θ scaled by the a-posteriori variance factor
//        s0² = 2·final_cost / (N_residuals − N_free_params) (the detection σ estimated from
//        the residuals, as the camera calibrations do), plus the camera-parameter covariance
//        propagated to first order: the camera is held fixed, so by the implicit-function
//        theorem on the normal equations JₓᵀW r = 0 the solution moves by
//        dx/dc = −(JₓᵀW Jₓ)⁻¹ JₓᵀW J_c, and Σ_x += (dx/dc) Σ_cam (dx/dc)ᵀ (x = all free
//        parameters, c = camera parameters; only the direction rows are kept). The camera
//        images and the motion images are independent, so no cross term.
//        Plus the target pitch, u_s = u_pitch/pitch: the points scale as (1 + s)·X_k, which
//        for central cameras scales the base poses' depth but not the readings, so n_d tilts
//        (dθ/ds by the same implicit-function step, with ∂r/∂s = ∂r/∂t·R·X_k). When the stage
//        target is the camera calibration's (same id and pitch), the camera covariance's own
//        rank-one pitch term (zero for central cameras; m, k1, ... for telecentric ones) is
//        moved out of the camera part into this one, fully correlated with the direct effect:
//        Σ_θ += u_s²·(dθ/ds + dθ/dc·g_c)(…)ᵀ. Without it a central camera's stage covariance
//        was ~2x too small along the direction that mixes image-v and depth motion (coverage
//        test; 0.5 µm on a 1.5 mm pitch).
//
//  B. stage_direction_from_gauge_edges(): seed 001 §3.3 eq 9-14. A gauge whose straight edges
//     have known directions is scanned; the laser points on the edges are reconstructed in the
//     camera frame at every reading (without motion compensation). See the function below.
//
// Telecentric cameras (seed 000's sensor): the image does not depend on z, so the component
// n_z along the optical axis is NOT observable from target images; only the in-image
// displacement per mm (a, b) = (n_x, n_y) is (the base poses hold tz = 0, the convention of
// calib/telecentric.h; the mirror branch of the base pose does not change (a, b)). The
// estimator fits θ = (a, b) and then takes n_z from another source, chosen by
// StageDirectionOptions::telecentric_depth:
//   kUnitNorm (default; seed 000 eq 10-11): the stage scale is trusted, so |n_d| = 1 gives
//     |n_z| = sqrt(1 − a² − b²); its sign cannot be seen and must be given (depth_sign: +1 if
//     the part moves away from the camera as the reading increases, seed 000's "z_cj1 <
//     z_cj2"). Unset (0) is an InputError: the sign is never guessed. σ(n_z) follows by first
//     order, |a σ_a + b σ_b| / |n_z|-like, large when the motion is nearly in the image plane;
//     a² + b² >= 1 is a NumericalError (stage scale or magnification inconsistent).
//   kExternal: n_z from an external measurement (e.g. stage_direction_from_gauge_edges, or a
//     laser-plane step), external_nz ± external_nz_sigma; n_d = normalize(a, b, n_z). The
//     summary reports |(a, b, n_z)| (1 when the stage scale and the magnification agree with
//     the external value).
// In both cases the covariance states what came from where: tangent_covariance_images and
// tangent_covariance_camera hold the image-noise and camera parts of (a, b), mapped to n_d
// as above; with kExternal the rest of tangent_covariance is the external n_z's. The central
// estimate needs no extra input and the options above are ignored.
// Note on the a-posteriori scaling: a camera error also shows up in the motion residuals, so
// s0² absorbs part of it and the image term then overlaps the camera term a little
// (conservative; the Monte Carlo in tests/calib gives normalised-error stds of 0.9-1.1).
// Scheimpflug cameras: the tilt is weakly observable (calib/intrinsics.h), the camera frame's
// orientation with it, so the camera term of n_d can be large (sim preset: σ ≈ 0.07 rad).
//
// Conventions of the result: n_d is unit; its covariance is 3x3 of rank 2 (the unit-norm
// constraint), in camera-frame components (dx, dy, dz); tangent_basis E = [e1 e2] (3x2)
// at n_d with e1 = normalize(c × n_d), e2 = n_d × e1, c the camera axis (x, y or z, in that
// order of preference on ties) with the smallest |c·n_d|; the 2x2 tangent covariance is
// Eᵀ Σ E, the covariance of the tangent coordinates t = Eᵀ δn (δn ≈ E t; t in rad).
// Target point numbering: OpenCV may number a capture from another corner (calib/target.h);
// within a series every capture is renumbered to the series' first capture by the grid
// symmetry (180°, and ±90° for square grids) that makes the image displacement most uniform,
// with a warning naming the capture.
//
// Failure modes (nothing returned):
//  - InputError: invalid options; an invalid camera or a camera covariance of the wrong size
//    or not finite; a capture with a non-finite reading, a detection with the wrong point
//    count, non-finite points, sigma_px <= 0, or an image size different from the camera's
//    (series and capture named); fewer than 2 distinct readings over all usable series (the
//    series named); telecentric kUnitNorm without depth_sign.
//  - NumericalError: a series whose readings differ but whose image does not move (below
//    min_image_motion_px; "zero motion", series named); a capture whose pose cannot be found;
//    Ceres fails or does not converge; no redundancy; the covariance is rank-deficient
//    (e.g. a fronto-parallel base pose of a telecentric series); telecentric a² + b² >= 1.
// Captures whose target was not found are skipped with a warning (naming series and
// capture); a series left with fewer than 2 distinct readings is skipped with a warning.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "calib/detect.h"
#include "calib/intrinsics.h"
#include "calib/pose.h"
#include "calib/target.h"
#include "core/json_reader.h"

namespace tracemet {

// ---- A. From target images at known stage readings (seed 000 §3.3).

struct StageCapture {
  // Detection in full-sensor pixel coordinates (add the ROI offset first), image size equal to
  // the camera's. found = false: skipped with a warning.
  TargetDetection detection;
  double stage_reading_mm = 0;  // stage reading when the image was taken, mm
};

struct StageSeries {
  std::string name;  // e.g. "motion_00"; used in messages and the JSON
  std::vector<StageCapture> captures;
};

enum class TelecentricDepth {
  kUnitNorm,  // |n_d| = 1 with depth_sign (seed 000 eq 11)
  kExternal,  // n_z = external_nz ± external_nz_sigma from another method
};
// "unit_norm" | "external"
[[nodiscard]] std::string to_string(TelecentricDepth depth);

struct StageDirectionOptions {
  // Telecentric cameras only (file comment). Central cameras ignore these four.
  TelecentricDepth telecentric_depth = TelecentricDepth::kUnitNorm;
  // kUnitNorm: +1 if the part moves away from the camera (n_z > 0) as the reading increases,
  // −1 if towards it; 0 = not set (InputError for a telecentric camera).
  int depth_sign = 0;
  // kExternal: n_z (dimensionless component of the unit direction, |n_z| < 1) and its standard
  // uncertainty (>= 0).
  double external_nz = 0;
  double external_nz_sigma = 0;
  // Add the propagated camera covariance (file comment, step 3). false: image noise only
  // (the calibration's covariance may then be empty).
  bool include_camera_covariance = true;
  // A series whose readings span a non-zero range but whose target image moves less than this
  // (mean point displacement between its two most distant readings, px) is an error: the
  // stage did not move, or the readings are wrong. >= 0; 0 disables the check.
  double min_image_motion_px = 0.5;
  // Ceres Levenberg-Marquardt limits (ceres::Solver::Options fields of the same names).
  int max_iterations = 100;
  double function_tolerance = 1e-14;   // relative cost change
  double gradient_tolerance = 1e-14;   // max-norm of the projected gradient, relative
  double parameter_tolerance = 1e-14;  // relative step size

  // InputError "<where>: ..." naming the offending field.
  void validate(const std::string& where) const;
};

struct StageSeriesResult {
  std::string name;
  AngleAxisPose cam_from_target_at_zero;  // base pose (reading 0); tz = 0 for telecentric
  std::vector<std::string> captures_used;  // image names
  int num_renumbered = 0;                  // captures renumbered to the first one's corner
  double rms_px = 0;                       // over this series' points
};

struct StageDirectionSummary {
  // "not run" until the solver ran; then Ceres' termination type and message.
  std::string termination = "not run";
  int iterations = 0;
  double initial_cost = 0;
  double final_cost = 0;
  double initial_rms_px = 0;  // RMS reprojection error at the initial estimate (step 1), px
  // Step 1's mean displacement per mm of reading before normalisation (central: its norm is the
  // stage scale seen through the target pitch, 1 for a true stage; telecentric: (a, b, 0)).
  Eigen::Vector3d initial_displacement_per_mm = Eigen::Vector3d::Zero();
  // Telecentric kExternal: |(a, b, n_z)|, the stage scale implied by the external n_z; else 0.
  double implied_scale = 0;
  std::vector<std::string> warnings;  // skipped captures/series, renumbered captures, ...
};

struct StageDirectionResult {
  Eigen::Vector3d direction_in_cam = Eigen::Vector3d::UnitY();  // unit n_d
  // Total covariance of (dx, dy, dz), rank 2.
  Eigen::Matrix3d direction_covariance = Eigen::Matrix3d::Zero();
  Eigen::Matrix<double, 3, 2> tangent_basis = Eigen::Matrix<double, 3, 2>::Zero();  // E
  Eigen::Matrix2d tangent_covariance = Eigen::Matrix2d::Zero();  // Eᵀ Σ E, total
  // Its parts from the image noise (s0²-scaled ceres::Covariance), from the camera (without
  // its pitch term) and from the target pitch (step 3). Telecentric: the parts of (a, b)
  // mapped as the total is; kExternal's n_z term is the rest.
  Eigen::Matrix2d tangent_covariance_images = Eigen::Matrix2d::Zero();
  Eigen::Matrix2d tangent_covariance_camera = Eigen::Matrix2d::Zero();
  Eigen::Matrix2d tangent_covariance_pitch = Eigen::Matrix2d::Zero();
  // The linear sensitivities behind the camera and pitch parts, for the sensor's joint
  // covariance (step 3): δn_d = direction_camera_jacobian·δc + direction_pitch_jacobian·δs +
  // image noise, c the camera parameters (camera.h order; zero if include_camera_covariance is
  // false), s the relative pitch error of the stage target with the camera held (var(s) =
  // (u_pitch/pitch)² of `target`).
  Eigen::MatrixXd direction_camera_jacobian;
  Eigen::Vector3d direction_pitch_jacobian = Eigen::Vector3d::Zero();
  // "images" (central), "unit_norm" or "external" (telecentric): where n_z comes from.
  std::string depth_source;
  std::vector<StageSeriesResult> series;  // the series used, input order
  double rms_px = 0;           // sqrt(Σ |r_px|² / N_points)
  double sigma_px = 0;         // sqrt(Σ |r_px|² / (N_residuals − N_free_params))
  double variance_factor = 0;  // s0²
  int num_captures = 0;
  int num_points = 0;
  int num_residuals = 0;
  int num_free_params = 0;  // 5 or 6 per series + 2
  StageDirectionOptions options;
  StageDirectionSummary summary;

  [[nodiscard]] int num_series() const { return static_cast<int>(series.size()); }
  // sqrt of the diagonal of direction_covariance.
  [[nodiscard]] Eigen::Vector3d direction_sigma() const;
};

// See the file comment. `camera_calibration` gives the camera, its covariance (camera.h
// storage order) and its target; `target` is the target on the stage (its pitch and u_pitch
// enter step 3's pitch term).
[[nodiscard]] StageDirectionResult calibrate_stage_direction(
    const CameraCalibrationResult& camera_calibration, const Target& target,
    const std::vector<StageSeries>& series, const StageDirectionOptions& options = {});

// The tangent basis of the conventions above for a unit vector n.
[[nodiscard]] Eigen::Matrix<double, 3, 2> stage_tangent_basis(const Eigen::Vector3d& n);

// ---- B. From gauge edges (seed 001 §3.3 eq 9-14).
//
// A gauge with straight edges lies still on the stage while the stage moves; at reading d_i the
// laser sheet crosses edge k at one point, reconstructed in the camera frame (no motion
// compensation) as p_i. Edge k is a line in the scan frame with known unit direction e_k (seed
// 001: every edge is parallel to the Y axis of the frame the gauge defines), so
//     p_i = X_k + s_i·e_k + d_i·n_d       (X_k a point of the edge, s_i unknown),
// and the components perpendicular to e_k, B_kᵀ p_i = c_k + d_i·B_kᵀ n_d (B_k a 3x2 basis ⊥
// e_k), are linear in the reading: their slopes are the direction cosines of eq 14 (for e_k = Y:
// n_x and n_z; the seed prints the second as cos β, but its eq 13 fixes x and z, so it is
// cos γ). The along-edge component follows from the unit norm (eq 11), with the sign
// along_edge_sign, when all edges are parallel; edges of two or more directions observe all
// three components. The estimator is the weighted least-squares generalisation of the seed's
// per-point average: Gauss-Newton on the unit sphere for n_d and the offsets c_k, weights
// (B_kᵀ Σ_i B_k)⁻¹ from each point's covariance. Its covariance is (JᵀWJ)⁻¹ for the tangent
// coordinates of n_d (offsets eliminated), times s0² = rᵀWr / (N_residuals − N_params) when
// scale_by_variance_factor.
// Failure modes: InputError for a non-unit or non-finite edge direction, non-finite points or
// readings, a covariance that is not symmetric positive definite across the edge, an edge with
// fewer than 2 distinct readings (edge named), invalid options; NumericalError when there is
// no redundancy, when the perpendicular slopes exceed 1 (|B_kᵀ n_d| >= 1 with parallel edges:
// readings or reconstruction scale wrong), or Gauss-Newton does not converge.

struct GaugeEdgePoint {
  double stage_reading_mm = 0;
  Eigen::Vector3d p_in_cam = Eigen::Vector3d::Zero();  // mm, camera frame at that reading
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity() * 1e-6;  // mm², of p_in_cam
};

struct GaugeEdge {
  std::string name;                                          // used in messages
  Eigen::Vector3d direction_in_scan = Eigen::Vector3d::UnitY();  // unit e_k, scan frame
  std::vector<GaugeEdgePoint> points;
};

struct GaugeEdgeOptions {
  // Sign of n_d·e_0 (e_0 = the first edge's direction) when all edges are parallel (+1: the
  // stage moves along the edges' direction, seed 001's cos β > 0). ±1. Ignored when the edges
  // observe all three components.
  int along_edge_sign = 1;
  bool scale_by_variance_factor = true;
  // Edges whose directions all lie within this angle of each other are "parallel", rad, >= 0.
  double parallel_tolerance_rad = 1e-3;
  int max_iterations = 50;          // Gauss-Newton, >= 1
  double step_tolerance = 1e-14;    // stop when |tangent step| (rad) is below this, > 0

  void validate(const std::string& where) const;
};

struct GaugeEdgeResult {
  Eigen::Vector3d direction_in_cam = Eigen::Vector3d::UnitY();
  Eigen::Matrix3d direction_covariance = Eigen::Matrix3d::Zero();  // rank 2
  Eigen::Matrix<double, 3, 2> tangent_basis = Eigen::Matrix<double, 3, 2>::Zero();
  Eigen::Matrix2d tangent_covariance = Eigen::Matrix2d::Zero();
  bool along_edge_from_unit_norm = false;  // true: parallel edges, eq 11 with along_edge_sign
  double rms_mm = 0;                       // perpendicular residual, RMS over points
  double variance_factor = 0;              // s0²
  int num_points = 0;
  int num_edges = 0;
  int iterations = 0;
};

[[nodiscard]] GaugeEdgeResult stage_direction_from_gauge_edges(
    const std::vector<GaugeEdge>& edges, const GaugeEdgeOptions& options = {});

// ---- JSON (docs/formats.md "Stage-direction calibration").
[[nodiscard]] Json to_json(const StageDirectionOptions& options);
// {"schema": "tracemet.stage_direction/1", "direction": [3], "direction_covariance": [[3x3]],
//  "direction_sigma": [3], "tangent_basis": [[3x2]], "tangent_covariance": [[2x2]],
//  "tangent_covariance_images", "tangent_covariance_camera", "tangent_covariance_pitch",
//  "depth_source",
//  "rms_px", "sigma_px", "variance_factor", "num_captures", "num_points", "num_free_params",
//  "series": [{"name", "captures", "num_renumbered", "rms_px",
//              "cam_from_target_at_zero": {"angle_axis", "translation_mm"}}],
//  "options": {...}, "summary": {"termination", "iterations", "initial_cost", "final_cost",
//  "initial_rms_px", "initial_displacement_per_mm", "implied_scale", "warnings"}}
[[nodiscard]] Json to_json(const StageDirectionResult& result);

}  // namespace tracemet
