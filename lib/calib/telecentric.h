// Intrinsic calibration of a telecentric camera (camera/camera.h kTelecentric: orthographic
// projection, magnification m, image of the axis (u0, v0), radial distortion k1, k2 about the
// centre (xd_mm, yd_mm)) from views of a planar target, with the covariance of every estimated
// parameter. The telecentric counterpart of calibrate_central (calib/intrinsics.h): same input,
// same result layout, same JSON.
//
// Method (seed 000 §3.1, two steps):
//  1. Closed form, per view: the affine map target plane (mm) -> image (px), u = A·(x, y) + b,
//     by linear least squares. Without distortion A = m·R_s, R_s the upper-left 2x2 block of
//     cam_from_target's rotation, so AᵀA = m²(I − z zᵀ) with z = (r_31, r_32), the camera-z
//     components of the target's x and y axes: m is the larger singular value of A (the target
//     is not foreshortened along its tilt axis), cos(tilt) = σ_min/σ_max, and ±z is the
//     eigenvector of I − AᵀA/m² with |z| = sin(tilt). m is pooled (mean) over the views; the
//     rotation is completed with r_3 = r_1 × r_2 and orthonormalised; (tx, ty) = (b − (u0, v0))/m
//     with (u0, v0) at the image centre; no distortion.
//  2. Ceres refinement (Levenberg-Marquardt, dense Schur) of m, (u0, v0) or (xd, yd), the
//     selected distortion terms and every pose (ω, tx, ty: 5 dof per view), minimising
//     Σ |(project(camera, R(ω_i) X_k + t_i) − uv_ik) / σ_i|² with tracemet's camera model and
//     analytic Jacobians (calib/reprojection_cost.h, shared with calibrate_central). Views
//     whose refined tilt is below min_tilt_rad are then dropped (below) and the rest refined
//     again from that solution.
//  3. Covariance from ceres::Covariance (dense SVD) scaled by the a-posteriori variance factor
//     s0² = 2·final_cost / (N_residuals − N_free_params), as calibrate_central does, plus the
//     pitch uncertainty (below).
//
// Pose convention and observability notes (what the covariance will tell you):
//  - Depth: the telecentric image does not depend on z, so tz of cam_from_target is not
//    observable. It is held at tz = 0 (the target origin, object point 0, lies in the plane
//    z = 0 of the camera frame, where back_project() starts its rays) and is not a parameter:
//    estimating it would make the normal matrix singular. Its covariance rows/columns are 0.
//  - Mirror ambiguity: the poses R and D·R·D, t and D·t (D = diag(1, 1, −1), i.e. the target
//    tilted by +θ or −θ about the same in-plane axis; ω ↦ (−ωx, −ωy, ωz)) give every target
//    point the same (x, y) and so the same image, with or without distortion. "Target normal
//    towards the camera" cannot choose between them: both branches have the same n_z. The
//    branch returned is the one whose target normal n = R·e_z (camera frame) has n_x > 0, or
//    n_x = 0 and n_y >= 0 (for a target seen from the front, n_z > 0: its image-right edge is
//    nearer to the camera); on_telecentric_branch() tests it. The intrinsics do not depend on the
//    choice; a later step that sees depth (the laser-plane calibration: only one combination of
//    branches puts all laser lines in one plane) resolves it per view with
//    mirror_telecentric_view().
//  - Principal point: shifting the optical axis is indistinguishable from shifting every
//    target, so only the image of the distortion centre, (u0, v0) + m·(xd, yd), is observable,
//    and only through the radial distortion. One of the two is estimated (fix_principal_point);
//    with weak distortion its σ is large (the virtual scanner's k1 = −5e-6 /mm²: σ(u0) ≈
//    1.3 px from the calib_telecentric preset's 15 views), with none it is not observable (an
//    InputError for the options, a NumericalError for the covariance).
//  - Parallel target planes are NOT degenerate here (unlike the central case, where they hide
//    the focal length): one tilted or fronto-parallel view already fixes m = σ_max(A), given
//    the pitch. What a telecentric camera cannot see is the tilt of a (nearly) fronto-parallel
//    view: the image changes with cos(tilt), so the out-of-plane rotation of such a view has
//    no first-order effect (and both mirror branches merge). Views with tilt < min_tilt_rad
//    are therefore skipped with a warning; if too few remain, NumericalError. The tilt is
//    judged on the refined poses: the closed form's acos(σ_min/σ_max) also contains the
//    anisotropic scale 2·|k1|·r² of the distortion (an apparent tilt of a few degrees for a
//    view off-axis on a lens with 0.1 % distortion).
//  - Pitch: scaling the target by s gives the same images with m/s, k1/s², k2/s⁴, (xd, yd)·s
//    and (tx, ty)·s. So u_pitch_mm enters m (relative u/p), k1 (2 u/p), k2 (4 u/p), (xd, yd)
//    and (tx, ty) (u/p each), never (u0, v0) or the rotations. It is added as the rank-one
//    term (u/p)² g gᵀ, g = d(parameters)/d(ln pitch), to camera_covariance, pose_covariance
//    and camera_pose_covariance (fully correlated between views; only per-view blocks stored).
//    It often dominates: for the virtual scanner's 1 mm target with u = 0.5 µm, σ(m) is
//    0.062 px/mm with it and 1.3e-4 px/mm from the detection noise alone.
//
// Failure modes (nothing is returned, no file is written):
//  - InputError: invalid options (model not telecentric, principal point free without a
//    radial term, ...); a detection whose point count differs from the target; views of
//    different image sizes (both named); fewer than min_views views with the target found (the
//    missing ones named); non-finite points or sigma.
//  - NumericalError: fewer than min_views views left after skipping the nearly
//    fronto-parallel ones (named, with their tilts); a view whose affine map is degenerate (image
//    points collapsed); Ceres fails or does not converge within max_iterations; the covariance
//    cannot be computed (rank-deficient: a parameter is not observable).
// Views whose target was not found are skipped with a warning in the summary when enough
// views remain.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "calib/detect.h"
#include "calib/intrinsics.h"
#include "calib/pose.h"
#include "calib/target.h"
#include "camera/camera.h"
#include "core/json_reader.h"

namespace tracemet {

struct TelecentricCalibrationOptions {
  // Only kTelecentric (pinhole and Scheimpflug cameras: calibrate_central).
  CameraModel model = CameraModel::kTelecentric;
  // Which radial terms are estimated; the others stay 0. k2 (1/mm⁴) is rarely observable on
  // the small, low-distortion field of a telecentric lens: enable it for wide fields.
  bool estimate_k1 = true;
  bool estimate_k2 = false;
  // false: (u0, v0) estimated, the distortion centre (xd_mm, yd_mm) held at (0, 0) (the
  //        distortion centre defines the optical axis). Needs estimate_k1 or estimate_k2.
  // true:  (u0, v0) held at the image centre ((width − 1)/2, (height − 1)/2) px and (xd_mm,
  //        yd_mm) estimated when a radial term is (seed 000's parametrisation).
  // The two describe the same cameras (see "Principal point" above).
  bool fix_principal_point = false;
  // Minimum number of views with the target found and tilted by at least min_tilt_rad, >= 1
  // (one tilted view determines the model; more views average detection noise and distortion).
  int min_views = 4;
  // Views whose target normal is closer than this to the optical axis are skipped, rad, in
  // (0, pi/2): their out-of-plane rotation is not observable (file comment). The default
  // 0.05 rad ≈ 2.9°; calibration sets tilt the target by 10-40°.
  double min_tilt_rad = 0.05;
  // Ceres Levenberg-Marquardt limits (ceres::Solver::Options fields of the same names).
  int max_iterations = 200;
  double function_tolerance = 1e-12;   // relative cost change
  double gradient_tolerance = 1e-12;   // max-norm of the projected gradient, relative
  double parameter_tolerance = 1e-12;  // relative step size

  // InputError "<where>: ..." naming the offending field.
  void validate(const std::string& where) const;
};

struct TelecentricCalibrationResult : CameraCalibrationResult {
  TelecentricCalibrationOptions options;
};

// Calibrates the telecentric camera from target detections (one per image; those with
// found = false, and those tilted less than min_tilt_rad, are skipped with a warning). See the
// file comment for method, conventions and failure modes.
[[nodiscard]] TelecentricCalibrationResult calibrate_telecentric(
    const Target& target, const std::vector<TargetDetection>& detections,
    const TelecentricCalibrationOptions& options = {});

// ---- Step 1 alone (for diagnostics and tests).

struct TelecentricViewEstimate {
  std::string image_name;
  // u = affine_px_per_mm · (x, y) + offset_px for target points (x, y, 0), least squares.
  Eigen::Matrix2d affine_px_per_mm = Eigen::Matrix2d::Zero();
  Eigen::Vector2d offset_px = Eigen::Vector2d::Zero();
  double affine_rms_px = 0;       // RMS of that fit (lens distortion shows up here)
  double m_px_per_mm = 0;         // σ_max of the affine matrix: this view's magnification
  double tilt_rad = 0;            // acos(σ_min / σ_max), in [0, pi/2]
  AngleAxisPose cam_from_target;  // with the pooled m, documented branch, tz = 0
};

struct TelecentricClosedForm {
  // Pooled m, (u0, v0) at the image centre, no distortion.
  Camera camera;
  std::vector<TelecentricViewEstimate> views;  // the views with the target found, input order
  double rms_px = 0;  // reprojection RMS of camera and poses over all those views, px
};

// The closed-form solution (step 1) over every view with the target found, without the tilt
// filter. InputError as calibrate_telecentric for bad input and options; NumericalError for a
// degenerate affine map.
[[nodiscard]] TelecentricClosedForm telecentric_closed_form(
    const Target& target, const std::vector<TargetDetection>& detections,
    const TelecentricCalibrationOptions& options = {});

// ---- The mirror ambiguity.

// True if the rotation cam_from_target is on the documented branch: n = R·e_z has n_x > 0, or
// n_x = 0 and n_y >= 0.
[[nodiscard]] bool on_telecentric_branch(const Eigen::Matrix3d& cam_from_target_rotation);
// The other branch: R' = D·R·D, t' = D·t, D = diag(1, 1, −1) (ω' = (−ωx, −ωy, ωz), tz' = −tz).
// Every target point has the same (x, y) in the camera frame under both, so the same image.
[[nodiscard]] AngleAxisPose mirror_telecentric_pose(const AngleAxisPose& cam_from_target);
// The view on the other branch; its covariances are transformed exactly (the map is linear).
[[nodiscard]] CalibratedView mirror_telecentric_view(const CalibratedView& view);

[[nodiscard]] Json to_json(const TelecentricCalibrationOptions& options);
// The "tracemet.camera_calibration/1" layout of to_json(CameraCalibrationResult, ...) in
// calib/intrinsics.h, with the telecentric options and the member
//   "pose_convention": {"tz_mm": 0, "tz_observable": false,
//                       "mirror_branch": "n_x > 0 or (n_x = 0 and n_y >= 0), n = R e_z"}.
[[nodiscard]] Json to_json(const TelecentricCalibrationResult& result);

}  // namespace tracemet
