// Laser-plane (light-plane) calibration with covariance: the plane of the laser sheet in the
// camera frame, laser_plane_in_cam of triangulate/sensor.h, from laser images of the planar
// target taken at the poses of a camera calibration (calib/intrinsics.h, calib/telecentric.h).
//
// Input: the CameraCalibrationResult (camera, camera_covariance, and per view cam_from_target,
// pose_covariance, camera_pose_covariance) and, per laser image, the stripe points
// (stripe/stripe.h; LaserStripeView) or the image itself (LaserImageView: extract_stripe with
// LaserPlaneOptions::stripe). Each laser image names the calibrated target view whose pose it
// shares (target_image = CalibratedView::image_name), so views that the camera calibration
// skipped cannot be paired with the wrong pose. Stripe points are in image pixels of the laser
// image, which may be a region of the sensor (Roi: image pixel (u, v) is sensor pixel
// (u + roi.x, v + roi.y), as for the detections of the camera calibration).
//
// Method.
//  Central cameras (pinhole, Scheimpflug; seed 003 §2.3-2.4): every stripe point is
//    back-projected (camera.h) and intersected with its view's target plane (z = 0 of
//    cam_from_target), which gives 3D points in the camera frame; the plane is their
//    total-least-squares fit (orthogonal distances, unweighted: min Σ (n·P + d)², |n| = 1).
//  Telecentric cameras (seed 000 §3.2): the calibration holds tz = 0 in every view and returns
//    each view on one mirror branch (calib/telecentric.h); a view's laser line is then known in
//    x, y, its slope in z up to the sign of the branch, and its depth not at all. Each view i
//    with branch b_i gives the 3D points P_ik(b_i) of its target plane at tz = 0 (the mirror is
//    P ↦ D·P, D = diag(1, 1, −1)) and an unknown depth tz_i. Steps:
//     1. unit line direction l_i(b) per view and branch (principal direction of P_ik(b));
//     2. the branch combination: every pair of non-parallel lines (i, j) and relative branch
//        proposes n = l_i × l_j; every other view takes the branch whose line is nearer to
//        perpendicular to n; the proposal with the smallest Σ_i (n·l_i)² wins. Only one
//        combination puts all lines in one plane, so this needs >= 3 views (two lines always
//        span a plane); a view whose two candidate lines are both close to the plane
//        (its line nearly along its tilt axis) is flagged branch_ambiguous;
//     3. seed 000 eq 9: n_p = the singular vector of the smallest singular value of [l_iᵀ]
//        (summary.closed_form_normal);
//     4. refinement: min Σ_ik (n·(P_ik + tz_i e_z) + d)² over n and every tz_i, which for
//        fixed n is solved by tz_i = −(n·P̄_i + d)/n_z, i.e. n = the smallest eigenvector of the
//        pooled within-view scatter; the branches are re-checked with the refined n;
//     5. the global mirror: D applied to the whole scene (every target and the sheet) leaves
//        every image unchanged, so the data cannot choose between n and D·n. The solution
//        whose sheet contains a direction closer to telecentric_sheet_direction_hint (the
//        direction of the laser light, from the mechanical design) is returned.
//    Depth convention (the global depth offset is not observable): d = 0, i.e. the origin of
//    the camera frame along z is put where the camera's z axis (x = y = 0) meets the laser
//    plane, seed 000 eq 15 and docs/conventions.md. Each view's tz then follows from its laser
//    line (LaserPlaneViewResult::calibrated_view: the pose on the resolved branch with that tz
//    and its covariance), which is what a later stage-direction calibration needs.
//  Both: stripe points whose target-plane point lies outside the target's grid grown by
//  target_margin_pitch pitches (the line goes on beyond the plate in real images) and points
//  whose ray does not meet the target plane are dropped; then points with residuals beyond
//  outlier_threshold robust σ (1.4826 · median |r|) are rejected and the plane is refitted.
//
// Covariance (first order). The estimate x (central: the two tangent angles and d;
// telecentric: the two angles and every tz_i) solves a least-squares problem in the residuals
// r_k = n·P_k(θ) + d, so dx = −(J_xᵀJ_x)⁻¹ J_xᵀ (∂r/∂θ) dθ (implicit function theorem,
// Gauss-Newton form: the omitted terms are products of residuals and perturbations, second
// order). θ holds
//  - every stripe point's v (σ = sigma_px, independent; StripePoint::sigma_px is along the
//    search direction v; for Steger it is along the line normal, taken as v for the nearly
//    row-aligned stripes of this sensor; u, the column index, is exact),
//  - the camera parameters and every pose used, jointly: camera_covariance, pose_covariance and
//    camera_pose_covariance of the calibration. The calibration stores only the per-view
//    blocks; poses are correlated with each other through the camera (the calibration's normal
//    matrix couples poses only via the camera, so cov(p_i, p_j) = cov(p_i, c)·cov(c)⁺·cov(c, p_j)
//    exactly) and through the target pitch (a rank-one term common to all views,
//    calib_detail::pitch_gradient_*), and both are rebuilt here. These per-view correlated
//    errors usually dominate: every point of a view shares the view's pose error.
//  ∂P/∂θ comes from the implicit function project(c, R·(x, y, 0) + t) = uv with camera.h's
//  analytic Jacobians (no differencing).
// Parametrisation of the unit normal: n(α, β) = normalise(n̂ + α e1 + β e2), with the tangent
// basis e1, e2 of tangent_basis(n̂) (columns of LaserPlaneResult::tangent_basis). `covariance`
// is the 3x3 covariance of (α rad, β rad, d mm); `covariance_normal_d` the 4x4 covariance of
// (nx, ny, nz, d) = B·covariance·Bᵀ, B = [e1 e2 0; 0 0 1], of rank 3 (n̂ᵀ·cov·n̂ = 0: the unit
// length is exact to first order). Telecentric: d = 0 by convention, so its row and column
// are 0. The budget covariance_stripe + covariance_camera_poses + covariance_pitch = covariance.
// What the covariance does not contain: model errors of the stripe (speckle, surface texture,
// edges of the print under the stripe), which summary.rms_mm against
// summary.expected_rms_stripe_mm (the residual RMS the stripe σ alone predicts) reveals.
//
// Failure modes (nothing is returned):
//  - InputError: invalid options; an invalid camera calibration (camera, covariance sizes, no
//    views); a laser view whose target_image has no pose in the calibration (named, with the
//    views that have one); a laser image whose size does not match the camera (full sensor) or
//    its ROI, or an ROI outside the sensor; an image that is empty or not 8/16-bit grey;
//    non-finite stripe points or points outside their image (all naming the view); fewer than
//    min_views usable views (the skipped ones named with their reasons).
//  - NumericalError: the plane is not determined: central: all stripe points (nearly) on one
//    line (spread ratio below min_spread_ratio); telecentric: fewer than 3 distinct poses or all
//    laser lines (nearly) parallel (below min_line_angle_rad), or a sheet (nearly) containing
//    the viewing direction (|n_z| < sin(min_sheet_tilt_rad): no depth from a telecentric camera).
// Laser views with fewer than min_points_per_view usable stripe points (no stripe found, stripe
// off the target) are skipped with a warning when enough views remain.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "calib/intrinsics.h"
#include "camera/camera.h"
#include "core/json_reader.h"
#include "geometry/plane.h"
#include "io/scan_dir.h"
#include "stripe/stripe.h"

namespace tracemet {

struct LaserPlaneOptions {
  // Stripe extraction of calibrate_laser_plane(..., LaserImageView ...) (stripe/stripe.h).
  StripeOptions stripe;
  // Minimum number of usable laser views, >= 2 (a telecentric camera needs >= 3 distinct
  // poses in any case, file comment).
  int min_views = 2;
  // A view with fewer usable stripe points is skipped with a warning, >= 3.
  int min_points_per_view = 20;
  // Stripe points are used only where their target-plane point lies within the bounding box of
  // the target's object points grown by this many pitches on every side, in [-0.45, 20]. 0.5
  // keeps the quiet zone of a typical plate; grow it for wide plate margins.
  double target_margin_pitch = 0.5;
  // false: stripe points flagged saturated are dropped.
  bool use_saturated_points = true;
  // Outlier rejection: |r| > outlier_threshold · 1.4826 · median|r| (and > 1 nm) is rejected,
  // then the plane is refitted, up to max_outlier_iterations times. 0 = no rejection, else
  // >= 2.5. The residuals contain each view's pose error, so a tight threshold would cut the
  // ends of the lines of the worst views rather than outliers.
  double outlier_threshold = 5.0;
  int max_outlier_iterations = 5;  // >= 0
  // Central: refuse when sqrt(λ2/λ1) of the points' scatter (in-plane spread across the main
  // line / along it) is below this, in (0, 1): the points are (nearly) collinear, the rotation
  // of the plane about their line is not determined.
  double min_spread_ratio = 0.01;
  // Telecentric: refuse when the largest angle between two laser lines is below this, rad, in
  // (0, pi/2) (only the line directions fix the normal). Central: warning only (the plane's
  // rotation about the common direction then rests on the separation of the lines).
  double min_line_angle_rad = 0.02;
  // Telecentric: refuse when the sheet is within this angle of containing the viewing
  // direction (|n_z| < sin(min_sheet_tilt_rad)), rad, in (0, pi/2).
  double min_sheet_tilt_rad = 0.02;
  // Sign of the normal: n·preferred_normal >= 0 (then d follows). Non-zero.
  Eigen::Vector3d preferred_normal = Eigen::Vector3d::UnitZ();
  // Telecentric global mirror (file comment, step 5): a direction of the laser light in the
  // camera frame, roughly (signs matter): the solution whose sheet makes the smaller angle with
  // it is returned. The default, away from the camera towards +y, is the virtual scanner's and
  // seed 000's arrangement (laser beside the camera at −y, sheet tilted by ~30° to the axis).
  // Non-zero; ignored by central cameras.
  Eigen::Vector3d telecentric_sheet_direction_hint = Eigen::Vector3d(0, 1, 1).normalized();

  // InputError "<where>: <field> ..." naming the offending field (stripe options included).
  void validate(const std::string& where) const;
};

// Stripe points of one laser image.
struct LaserStripeView {
  std::string name;          // the laser image (file name or label): messages and summary
  std::string target_image;  // CalibratedView::image_name of the target view at the same pose
  // Image pixels of the laser image (stripe/stripe.h; any order).
  std::vector<StripePoint> points;
  int image_width = 0;   // of the laser image, px, > 0
  int image_height = 0;  // px, > 0
  // Where the image lies on the sensor; width = height = 0: the full sensor (the image must then
  // be camera.width x camera.height).
  Roi roi;
};

// One laser image (CV_8UC1 or CV_16UC1, e.g. 12-bit data in 16 bits: StripeOptions::bit_depth).
struct LaserImageView {
  std::string name;
  std::string target_image;
  cv::Mat image;
  Roi roi;
  std::string image_sha256;  // of the file, may be empty
};

// Reads a laser image file unchanged in depth (8 or 16 bit); a colour file becomes grey
// (cv::COLOR_BGR2GRAY; pre-process yourself, e.g. take the laser's colour channel, when that
// loses contrast). name = path; IoError if unreadable.
[[nodiscard]] LaserImageView read_laser_image(const std::string& path,
                                              const std::string& target_image,
                                              const Roi& roi = Roi{});

struct LaserPlaneViewResult {
  std::string name;
  std::string target_image;
  int calibration_view = -1;  // index into CameraCalibrationResult::views
  int stripe_points = 0;      // given (or extracted)
  int rejected_saturated = 0;
  int rejected_outside_target = 0;
  int rejected_no_intersection = 0;  // ray misses the target plane or does not back-project
  int rejected_outliers = 0;
  int num_points = 0;  // used in the fit
  double rms_mm = 0;   // RMS point-to-plane distance of this view's points
  // The view's laser line as measured (mean of its points, principal direction), camera frame.
  Eigen::Vector3d line_point_in_cam = Eigen::Vector3d::Zero();
  Eigen::Vector3d line_direction_in_cam = Eigen::Vector3d::UnitX();
  // Telecentric: this view is on the other mirror branch than the calibration returned it on.
  bool mirrored = false;
  // Telecentric: both branches of this view fit the plane nearly as well: branch_margin_rad,
  // the angle between the plane and the rejected branch's line, is below max(5 x the chosen
  // line's angle to the plane, 2 mrad) (the line runs nearly along the target's tilt axis). The
  // plane does not depend on such a view's branch; its pose may be mirrored.
  bool branch_ambiguous = false;
  double branch_margin_rad = 0;
  // The pose used: the calibration's view; telecentric: on the resolved branch and with tz from
  // the laser line (depth convention above), the tz row/column of pose_covariance and the tz
  // column of camera_pose_covariance filled from the propagation.
  CalibratedView calibrated_view;
};

struct LaserPlaneSummary {
  // "not run" until solved, then "solved".
  std::string termination = "not run";
  int num_views = 0;   // views used
  int num_points = 0;  // points used
  double rms_mm = 0;   // RMS point-to-plane distance over all used points
  double max_abs_mm = 0;
  // RMS of the residual σ that the stripe points' sigma_px alone predict (before the fit),
  // mm: rms_mm well above it means stripe model errors or calibration errors.
  double expected_rms_stripe_mm = 0;
  int outlier_iterations = 0;
  int rejected_outliers = 0;
  // Central: the TLS fit before outlier rejection; telecentric: seed 000 eq 9.
  Eigen::Vector3d closed_form_normal = Eigen::Vector3d::Zero();
  double closed_form_angle_rad = 0;  // between closed_form_normal and the final normal
  // Telecentric: how the global mirror was chosen (angle between the hint and the returned
  // sheet, and the mirrored one), rad; and the depth convention.
  double hint_angle_rad = 0;
  double hint_angle_mirrored_rad = 0;
  std::string depth_convention;       // empty for central cameras
  std::vector<std::string> warnings;  // skipped views, ambiguous branches, ...
  double solve_time_s = 0;            // wall clock, stripe extraction included
};

struct LaserPlaneResult {
  CameraModel model = CameraModel::kPinhole;
  Plane plane_in_cam;  // n·p + d = 0, |n| = 1, camera frame, mm (laser_plane_in_cam)
  // Columns e1, e2: the tangent basis of the normal (tangent_basis(plane_in_cam.normal)).
  Eigen::Matrix<double, 3, 2> tangent_basis = Eigen::Matrix<double, 3, 2>::Zero();
  // Covariance of (α rad, β rad, d mm) (file comment) and its budget.
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d covariance_stripe = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d covariance_camera_poses = Eigen::Matrix3d::Zero();  // noise of the calibration
  Eigen::Matrix3d covariance_pitch = Eigen::Matrix3d::Zero();         // target pitch
  // Covariance of (nx, ny, nz, d), rank 3 (file comment).
  Eigen::Matrix4d covariance_normal_d = Eigen::Matrix4d::Zero();
  // What the plane shares with the other calibration blocks, for the sensor's joint covariance:
  // cov((nx, ny, nz, d), camera parameters) (4 x camera parameter count, camera.h order; the
  // plane depends on the camera through the poses and the back-projection), and
  // cov((nx, ny, nz, d), s) with s = the relative error of the target pitch (var(s) =
  // (u_pitch/pitch)²), which the stage direction also depends on.
  Eigen::MatrixXd covariance_normal_d_camera;
  Eigen::Vector4d covariance_normal_d_pitch = Eigen::Vector4d::Zero();
  std::vector<LaserPlaneViewResult> views;  // used views, input order
  LaserPlaneSummary summary;
  LaserPlaneOptions options;

  // sqrt(σ_α² + σ_β²): RMS angle of the normal's error, rad.
  [[nodiscard]] double u_normal_rad() const;
  [[nodiscard]] double u_d_mm() const;  // 0 for telecentric (convention)
};

// The tangent basis of a unit normal: a = the coordinate axis of the smallest |n_i| (lowest
// index on ties), e1 = normalise(a − (a·n) n), e2 = n × e1. Continuous except where the choice
// of a changes; a consumer maps (α, β) back with e1, e2 as stored in the result.
[[nodiscard]] Eigen::Matrix<double, 3, 2> tangent_basis(const Eigen::Vector3d& unit_normal);

// Calibrates the laser plane from stripe points (see the file comment).
[[nodiscard]] LaserPlaneResult calibrate_laser_plane(const CameraCalibrationResult& calibration,
                                                     const std::vector<LaserStripeView>& views,
                                                     const LaserPlaneOptions& options = {});
// Extracts the stripe of every image (options.stripe) and calibrates from the points. A view
// whose image has no stripe is skipped with a warning that names it (when enough remain).
[[nodiscard]] LaserPlaneResult calibrate_laser_plane(const CameraCalibrationResult& calibration,
                                                     const std::vector<LaserImageView>& views,
                                                     const LaserPlaneOptions& options = {});

// JSON ("tracemet.laser_plane_calibration/1", docs/formats.md).
[[nodiscard]] Json to_json(const LaserPlaneOptions& options);
[[nodiscard]] Json to_json(const LaserPlaneResult& result);

}  // namespace tracemet
