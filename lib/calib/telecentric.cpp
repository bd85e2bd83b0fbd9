#include "calib/telecentric.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>

#include "calib/camera_refinement.h"
#include "core/error.h"
#include "core/utc_time.h"

namespace tracemet {
namespace {

using calib_detail::format_number;

constexpr double kPi = 3.14159265358979323846;

// Indices in the camera.h storage order of the telecentric model.
constexpr int kM = 0, kU0 = 1, kV0 = 2, kK1 = 3, kK2 = 4, kXd = 5, kYd = 6;
// Index of tz in a pose vector [ω, t].
constexpr int kTz = 5;

// Linear map of the mirror on [ω, t]: ω ↦ (−ωx, −ωy, ωz), t ↦ D t (pose.h, telecentric.h).
const Eigen::Matrix<double, 6, 1> kMirrorSigns =
    (Eigen::Matrix<double, 6, 1>() << -1, -1, 1, 1, 1, -1).finished();

std::vector<bool> constant_params(const TelecentricCalibrationOptions& o) {
  std::vector<bool> c(static_cast<std::size_t>(num_params(CameraModel::kTelecentric)), false);
  const bool radial = o.estimate_k1 || o.estimate_k2;
  c[kU0] = c[kV0] = o.fix_principal_point;
  c[kK1] = !o.estimate_k1;
  c[kK2] = !o.estimate_k2;
  // Exactly one of principal point and distortion centre is free (the other is its gauge);
  // without a radial term the centre has no effect at all.
  c[kXd] = c[kYd] = !(o.fix_principal_point && radial);
  return c;
}

// The affine fit and its singular values for one view.
TelecentricViewEstimate fit_affine(const TargetDetection& d,
                                   const std::vector<Eigen::Vector3d>& object) {
  const std::size_t n = object.size();
  // Centred coordinates keep the 2x2 normal matrix well conditioned for any target origin.
  Eigen::Vector2d x_mean = Eigen::Vector2d::Zero(), uv_mean = Eigen::Vector2d::Zero();
  for (std::size_t k = 0; k < n; ++k) {
    x_mean += object[k].head<2>();
    uv_mean += d.image_points_px[k];
  }
  x_mean /= static_cast<double>(n);
  uv_mean /= static_cast<double>(n);
  Eigen::Matrix2d sxx = Eigen::Matrix2d::Zero(), sux = Eigen::Matrix2d::Zero();
  for (std::size_t k = 0; k < n; ++k) {
    const Eigen::Vector2d dx = object[k].head<2>() - x_mean;
    const Eigen::Vector2d du = d.image_points_px[k] - uv_mean;
    sxx += dx * dx.transpose();
    sux += du * dx.transpose();
  }
  TelecentricViewEstimate e;
  e.image_name = d.image_name;
  // sxx is the (positive definite) scatter of a grid with rows, cols >= 2.
  e.affine_px_per_mm = sux * sxx.inverse();
  e.offset_px = uv_mean - e.affine_px_per_mm * x_mean;
  double sq = 0;
  for (std::size_t k = 0; k < n; ++k)
    sq += (e.affine_px_per_mm * object[k].head<2>() + e.offset_px - d.image_points_px[k])
              .squaredNorm();
  e.affine_rms_px = std::sqrt(sq / static_cast<double>(n));
  const Eigen::JacobiSVD<Eigen::Matrix2d> svd(e.affine_px_per_mm);
  const Eigen::Vector2d s = svd.singularValues();
  if (!(s[0] > 0) || !std::isfinite(s[0]))
    throw NumericalError(d.image_name +
                         ": the affine map target -> image is degenerate (singular values " +
                         format_number(s[0]) + ", " + format_number(s[1]) +
                         " px/mm): the image points do not span an area");
  e.m_px_per_mm = s[0];
  e.tilt_rad = std::acos(std::clamp(s[1] / s[0], 0.0, 1.0));
  return e;
}

// The rotation whose first two columns are (A/m | z) with z chosen on the documented branch,
// orthonormalised.
Eigen::Matrix3d rotation_from_affine(const Eigen::Matrix2d& a, double m) {
  // I − AᵀA/m² = z zᵀ for exact data: take its best rank-one positive semi-definite part.
  const Eigen::Matrix2d q = Eigen::Matrix2d::Identity() - a.transpose() * a / (m * m);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(q);
  const double lambda = std::clamp(eig.eigenvalues()[1], 0.0, 1.0);
  const Eigen::Vector2d z = std::sqrt(lambda) * eig.eigenvectors().col(1);
  Eigen::Matrix3d r;
  r.col(0) << a(0, 0) / m, a(1, 0) / m, z[0];
  r.col(1) << a(0, 1) / m, a(1, 1) / m, z[1];
  r.col(2) = r.col(0).cross(r.col(1));
  // Nearest rotation (polar decomposition); det(U Vᵀ) = −1 cannot occur for a near-rotation,
  // but flipping the last singular vector keeps the result a rotation whatever the input.
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d u = svd.matrixU();
  if ((u * svd.matrixV().transpose()).determinant() < 0) u.col(2) *= -1;
  return u * svd.matrixV().transpose();
}

struct ClosedFormViews {
  Camera camera;
  std::vector<TelecentricViewEstimate> views;
};

// Step 1 from the affine fits of the views: pooled m, then every pose with it.
ClosedFormViews closed_form(std::vector<TelecentricViewEstimate> fits, int width, int height) {
  double m = 0;
  for (const auto& f : fits) m += f.m_px_per_mm;
  m /= static_cast<double>(fits.size());
  ClosedFormViews out;
  out.camera = make_telecentric_camera(width, height, m, (width - 1) * 0.5, (height - 1) * 0.5);
  const Eigen::Vector2d centre(out.camera.params[kU0], out.camera.params[kV0]);
  for (auto& f : fits) {
    AngleAxisPose pose;
    pose.angle_axis = rotation_to_angle_axis(rotation_from_affine(f.affine_px_per_mm, m));
    pose.translation_mm << (f.offset_px - centre) / m, 0.0;  // tz = 0 by convention
    if (!on_telecentric_branch(pose.rotation())) pose = mirror_telecentric_pose(pose);
    f.cam_from_target = pose;
  }
  out.views = std::move(fits);
  return out;
}

std::vector<Vector6d> pose_vectors(const std::vector<TelecentricViewEstimate>& views) {
  std::vector<Vector6d> poses;
  for (const auto& v : views) poses.push_back(v.cam_from_target.to_vector());
  return poses;
}

}  // namespace

void TelecentricCalibrationOptions::validate(const std::string& where) const {
  require(model == CameraModel::kTelecentric, where,
          "model must be telecentric for the telecentric calibration, got " + to_string(model) +
              " (calibrate pinhole and Scheimpflug cameras with calibrate_central)");
  require(fix_principal_point || estimate_k1 || estimate_k2, where,
          "fix_principal_point must be true when neither k1 nor k2 is estimated: the image of "
          "the optical axis (u0, v0) is observable only through the radial distortion");
  require(min_views >= 1, where, "min_views must be >= 1, got " + std::to_string(min_views));
  require(std::isfinite(min_tilt_rad) && min_tilt_rad > 0 && min_tilt_rad < kPi / 2, where,
          "min_tilt_rad must be in (0, pi/2), got " + format_number(min_tilt_rad));
  require(max_iterations >= 1, where,
          "max_iterations must be >= 1, got " + std::to_string(max_iterations));
  for (const auto& [name, value] :
       {std::pair<const char*, double>{"function_tolerance", function_tolerance},
        {"gradient_tolerance", gradient_tolerance},
        {"parameter_tolerance", parameter_tolerance}})
    require(std::isfinite(value) && value > 0 && value < 1, where,
            std::string(name) + " must be in (0, 1), got " + format_number(value));
}

bool on_telecentric_branch(const Eigen::Matrix3d& r) {
  const Eigen::Vector3d n = r.col(2);
  return n.x() > 0 || (n.x() == 0 && n.y() >= 0);
}

AngleAxisPose mirror_telecentric_pose(const AngleAxisPose& p) {
  return AngleAxisPose::from_vector(kMirrorSigns.cwiseProduct(p.to_vector()));
}

CalibratedView mirror_telecentric_view(const CalibratedView& view) {
  CalibratedView out = view;
  out.cam_from_target = mirror_telecentric_pose(view.cam_from_target);
  const Eigen::DiagonalMatrix<double, 6> t(kMirrorSigns);
  out.pose_covariance = t * view.pose_covariance * t;
  if (view.camera_pose_covariance.size() > 0)
    out.camera_pose_covariance = view.camera_pose_covariance * t;
  return out;
}

TelecentricClosedForm telecentric_closed_form(const Target& target,
                                              const std::vector<TargetDetection>& detections,
                                              const TelecentricCalibrationOptions& options) {
  options.validate("telecentric calibration options");
  target.validate("target '" + target.id + "'");
  std::vector<std::string> warnings;
  const auto views = calib_detail::usable_views(target, detections, options.min_views, &warnings);
  const std::vector<Eigen::Vector3d> object = object_points(target);
  std::vector<TelecentricViewEstimate> fits;
  for (const TargetDetection* d : views) fits.push_back(fit_affine(*d, object));
  ClosedFormViews cf =
      closed_form(std::move(fits), views.front()->image_width, views.front()->image_height);
  TelecentricClosedForm out;
  out.rms_px = calib_detail::rms_reprojection_px(cf.camera, object, views, pose_vectors(cf.views));
  out.camera = std::move(cf.camera);
  out.views = std::move(cf.views);
  return out;
}

TelecentricCalibrationResult calibrate_telecentric(const Target& target,
                                                   const std::vector<TargetDetection>& detections,
                                                   const TelecentricCalibrationOptions& options) {
  options.validate("telecentric calibration options");
  target.validate("target '" + target.id + "'");
  const auto t_start = std::chrono::steady_clock::now();

  TelecentricCalibrationResult result;
  result.target = target;
  result.options = options;
  result.date_utc = utc_now_iso8601();

  // ---- Views: skip those without the target, check sizes and point counts.
  const std::vector<const TargetDetection*> found =
      calib_detail::usable_views(target, detections, options.min_views, &result.summary.warnings);
  const int width = found.front()->image_width;
  const int height = found.front()->image_height;
  const std::vector<Eigen::Vector3d> object = object_points(target);

  // ---- 1. Closed form over every view with the target.
  std::vector<TelecentricViewEstimate> fits;
  for (const TargetDetection* d : found) fits.push_back(fit_affine(*d, object));
  const ClosedFormViews cf = closed_form(std::move(fits), width, height);
  const std::vector<Vector6d> initial_poses = pose_vectors(cf.views);
  result.summary.initial_rms_px =
      calib_detail::rms_reprojection_px(cf.camera, object, found, initial_poses);

  // ---- 2. Ceres refinement of all those views, without covariance.
  calib_detail::RefinementSetup setup;
  setup.model = CameraModel::kTelecentric;
  setup.width = width;
  setup.height = height;
  setup.initial_camera = cf.camera.params;
  setup.camera_constant = constant_params(options);
  setup.pose_constant[kTz] = true;  // not observable (file comment)
  setup.max_iterations = options.max_iterations;
  setup.function_tolerance = options.function_tolerance;
  setup.gradient_tolerance = options.gradient_tolerance;
  setup.parameter_tolerance = options.parameter_tolerance;
  setup.rank_deficiency_hint =
      "e.g. the principal point (u0, v0) or the distortion centre without lens distortion: "
      "set fix_principal_point, or do not estimate k2";
  setup.compute_covariance = false;
  setup.require_convergence = false;  // judged again in step 3
  CameraCalibrationResult first;
  calib_detail::refine_camera_and_poses(setup, object, found, initial_poses, &first);

  // ---- Skip nearly fronto-parallel views. Their tilt is judged on the refined poses: the
  // closed form's acos(σ_min/σ_max) also sees the anisotropic scale of the lens distortion
  // (2·|k1|·r², ~1e-3 for a view 7 mm off-axis at k1 = 3e-5 /mm²: an apparent tilt of ~2.6°).
  std::vector<const TargetDetection*> views;
  std::vector<Vector6d> kept_poses;
  std::string flat_views;
  for (std::size_t v = 0; v < found.size(); ++v) {
    const AngleAxisPose& pose = first.views[v].cam_from_target;
    const double tilt_rad = std::acos(std::min(1.0, std::abs(pose.rotation()(2, 2))));
    if (tilt_rad < options.min_tilt_rad) {
      const std::string tilt = format_number(tilt_rad * 180 / kPi, 3) + " deg";
      result.summary.warnings.push_back(
          "skipped " + found[v]->image_name + ": the target is nearly fronto-parallel (tilt " +
          tilt +
          " < min_tilt_rad): its out-of-plane rotation is not observable by a "
          "telecentric camera");
      flat_views += " " + found[v]->image_name + " (" + tilt + ")";
      continue;
    }
    views.push_back(found[v]);
    kept_poses.push_back(pose.to_vector());
  }
  if (static_cast<int>(views.size()) < options.min_views)
    throw NumericalError(
        "degenerate calibration views: only " + std::to_string(views.size()) + " of " +
        std::to_string(found.size()) + " views are tilted by at least " +
        format_number(options.min_tilt_rad * 180 / kPi, 3) + " deg (min_tilt_rad), need " +
        std::to_string(options.min_views) +
        " (min_views): a telecentric image changes only with the cosine of the tilt, so the "
        "out-of-plane rotation of a nearly fronto-parallel target is not observable; tilt the "
        "target by 10-40 deg. Nearly fronto-parallel:" +
        flat_views);

  // ---- 3. Refinement of the kept views from the first solution (one or two iterations when
  // no view was skipped) and covariance (calib/camera_refinement.h).
  setup.initial_camera = first.camera.params;
  setup.compute_covariance = true;
  setup.require_convergence = true;
  calib_detail::refine_camera_and_poses(setup, object, views, kept_poses, &result);
  result.summary.iterations += first.summary.iterations;
  result.summary.initial_cost = first.summary.initial_cost;

  // The refinement cannot change a branch (both give the same cost everywhere), but a pose
  // near n_x = 0 may cross the documented boundary: put it back. The map is exact and linear.
  for (CalibratedView& v : result.views)
    if (!on_telecentric_branch(v.cam_from_target.rotation())) v = mirror_telecentric_view(v);

  // ---- Pitch uncertainty: g = d(parameters)/d(ln pitch) (file comment), rank-one term.
  calib_detail::add_pitch_covariance(target.u_pitch_mm / target.pitch_mm, &result);
  result.summary.solve_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return result;
}

Json to_json(const TelecentricCalibrationOptions& o) {
  return Json{{"model", to_string(o.model)},
              {"estimate_k1", o.estimate_k1},
              {"estimate_k2", o.estimate_k2},
              {"fix_principal_point", o.fix_principal_point},
              {"min_views", o.min_views},
              {"min_tilt_rad", o.min_tilt_rad},
              {"max_iterations", o.max_iterations},
              {"function_tolerance", o.function_tolerance},
              {"gradient_tolerance", o.gradient_tolerance},
              {"parameter_tolerance", o.parameter_tolerance}};
}

Json to_json(const TelecentricCalibrationResult& r) {
  const Json convention{{"tz_mm", 0.0},
                        {"tz_observable", false},
                        {"mirror_branch", "n_x > 0 or (n_x = 0 and n_y >= 0), n = R e_z"}};
  return to_json(static_cast<const CameraCalibrationResult&>(r), to_json(r.options),
                 Json{{"pose_convention", convention}});
}

}  // namespace tracemet
