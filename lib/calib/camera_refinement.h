// Internal to lib/calib: the steps that the central (intrinsics.h) and the telecentric
// (telecentric.h) camera calibrations share, so that both check their input, refine and compute
// the covariance in exactly one way. Not for use outside lib/calib (the public contracts are
// those of calibrate_central and calibrate_telecentric).
//
// Refinement: Ceres Levenberg-Marquardt (dense Schur) of the camera parameters and the poses
// cam_from_target [ω, t] of all views, minimising Σ |(project(camera, R(ω_i) X_k + t_i) - uv_ik)
// / σ_i|² with calib/reprojection_cost.h (analytic Jacobians). Each parameter block is scaled by
// 1 / (RMS Jacobian column at the initial estimate), so that the covariance rank test sees
// correlations, not units. Parameters marked constant are held at their initial values; their
// rows and columns of every covariance are zero.
// Covariance: ceres::Covariance (dense SVD, no null space allowed) scaled by the a-posteriori
// variance factor s0² = 2·final_cost / (N_residuals − N_free_params). The pitch uncertainty of
// the target is not included: it depends on the camera model, the callers add it.
// Linearisation check: a covariance describes the estimate only if the model is linear over
// about ±1σ. Along every eigenvector of the (scaled) normal matrix the cost is evaluated at the
// solution ±1σ; it must rise by s0²/2 (the quadratic model) within a factor of 10, else a
// NumericalError names the camera parameters that step moves by ≥ 0.5 of their σ. Well-posed
// sets give factors of 0.99-1.03 (pinhole, telecentric, real data in tests/calib) and up to
// ~4.5 (the narrow-field Scheimpflug camera of the simulator, 8 views); a parameter that the
// data fix only through second-order effects gives 10² to 10⁸ (the same camera with tilt and
// tangential terms, whose normal matrix still passes the rank test at rcond ~1e-13). Skipped
// for exact data (a-posteriori σ < 1e-6 px).
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "calib/detect.h"
#include "calib/intrinsics.h"
#include "calib/pose.h"
#include "calib/target.h"
#include "camera/camera.h"

namespace tracemet::calib_detail {

// "%.<precision>g" of x, for messages.
[[nodiscard]] std::string format_number(double x, int precision = 6);

// The detections with the target found, in input order, after checking each: point count equal
// to the target's, finite image points, finite sigma_px > 0, one image size for all, positive.
// Each view not found appends "skipped <image>: <message>" to `warnings`. InputError naming
// the image(s) for a bad detection, and for fewer than `min_views` usable views (naming those
// where the target was not found).
[[nodiscard]] std::vector<const TargetDetection*> usable_views(
    const Target& target, const std::vector<TargetDetection>& detections, int min_views,
    std::vector<std::string>* warnings);

struct RefinementSetup {
  CameraModel model = CameraModel::kPinhole;
  int width = 0, height = 0;          // px
  Eigen::VectorXd initial_camera;     // num_params(model), camera.h storage order
  std::vector<bool> camera_constant;  // num_params(model) entries
  // Pose entries [ωx, ωy, ωz, tx, ty, tz] held constant in every view (the telecentric model
  // holds tz: its projection does not depend on it).
  std::array<bool, 6> pose_constant{};
  int max_iterations = 200;
  double function_tolerance = 1e-12;
  double gradient_tolerance = 1e-12;
  double parameter_tolerance = 1e-12;
  // Says which parameter is likely unobservable and what to do; ends the NumericalError
  // thrown for a rank-deficient normal matrix or a failed linearisation check.
  std::string rank_deficiency_hint;
  // false: solve only; camera_covariance stays empty and the view covariances zero (a first
  // pass whose result decides which views to keep).
  bool compute_covariance = true;
  // false: stopping at max_iterations is accepted (for such a first pass: nearly singular views
  // make LM crawl, and it only has to say which views they are). Other failures still throw.
  bool require_convergence = true;
};

// Refines the camera and the poses (initial_poses[i] for views[i]) and fills `result`: camera,
// camera_covariance, views (name, hash, pose, per-view RMS, pose and camera-pose covariance),
// sigma_px, variance_factor, rms_px, the counts, and summary.termination / iterations /
// initial_cost / final_cost. The caller sets target, options, date, initial_rms_px, warnings and
// solve time. NumericalError when an initial point does not project, Ceres fails or (with
// require_convergence) does not converge within max_iterations, there is no redundancy, the
// camera becomes invalid, or the covariance is rank-deficient or fails the linearisation check
// (both with the hint).
void refine_camera_and_poses(const RefinementSetup& setup,
                             const std::vector<Eigen::Vector3d>& object_points_mm,
                             const std::vector<const TargetDetection*>& views,
                             const std::vector<Vector6d>& initial_poses,
                             CameraCalibrationResult* result);

// sqrt(Σ_views Σ_points |project(camera, pose_i X_k) - uv_ik|² / N_points), px; NumericalError
// naming the view if a point does not project.
[[nodiscard]] double rms_reprojection_px(const Camera& camera,
                                         const std::vector<Eigen::Vector3d>& object_points_mm,
                                         const std::vector<const TargetDetection*>& views,
                                         const std::vector<Vector6d>& poses);

// ---- The pitch of the target: g = d(parameters)/d(ln pitch).
// Scaling the target by s gives the same images with the parameters moved along g (the scale
// invariance of calib/intrinsics.h and calib/telecentric.h "Pitch"). Each calibration adds
// (u_pitch/pitch)² g gᵀ to camera_covariance, pose_covariance and camera_pose_covariance (the
// per-view blocks of one rank-one term that is fully correlated between views); the laser-plane
// calibration (calib/laser_plane.h) uses the same g to rebuild the correlation between views.
//   central:     camera 0 (the intrinsics do not depend on the pitch), pose (0, 0, 0, t).
//   telecentric: camera (−m, 0, 0, −2 k1, −4 k2, xd, yd), pose (0, 0, 0, tx, ty, 0).
[[nodiscard]] Eigen::VectorXd pitch_gradient_camera(const Camera& camera);
[[nodiscard]] Vector6d pitch_gradient_pose(CameraModel model, const AngleAxisPose& cam_from_target);
// Adds (rel_u_pitch)² g gᵀ to the covariances of `result` (camera, every view, cross terms).
void add_pitch_covariance(double rel_u_pitch, CameraCalibrationResult* result);

}  // namespace tracemet::calib_detail
