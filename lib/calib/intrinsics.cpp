#include "calib/intrinsics.h"

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cfloat>
#include <chrono>
#include <cmath>
#include <ctime>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <sstream>

#include "calib/reprojection_cost.h"
#include "core/error.h"
#include "core/sha256.h"

namespace tracemet {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Indices in the camera.h storage order of the central models.
constexpr int kFx = 0, kFy = 1, kCx = 2, kCy = 3, kK1 = 4, kK2 = 5, kP1 = 6, kP2 = 7, kK3 = 8,
              kTauX = 9, kTauY = 10;

std::string format_number(double x, int precision = 6) {
  std::ostringstream os;
  os.precision(precision);
  os << x;
  return os.str();
}

std::string utc_now_iso8601() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buffer[32];
  std::strftime(buffer, sizeof buffer, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buffer;
}

// x = x0 + D·S·δ: a linear manifold that holds the `constant` indices fixed and scales the
// others by `scale` (one entry per ambient index). The scale makes the tangent-space Jacobian
// columns O(1), so that ceres::Covariance's rank test (λ_min/λ_max against
// min_reciprocal_condition_number) sees correlations, not units (fx in px next to k3 and
// angles in rad spans ~10 orders of magnitude in JᵀJ). Covariance is lifted back to the
// ambient parameters by Ceres through PlusJacobian, so results are in the original units.
class ScaledSubsetManifold final : public ceres::Manifold {
 public:
  ScaledSubsetManifold(const std::vector<double>& scale, const std::vector<bool>& constant)
      : ambient_(static_cast<int>(scale.size())) {
    for (int i = 0; i < ambient_; ++i) {
      if (!constant[i]) {
        free_.push_back(i);
        scale_.push_back(scale[i]);
      }
    }
  }
  int AmbientSize() const override { return ambient_; }
  int TangentSize() const override { return static_cast<int>(free_.size()); }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override {
    std::copy(x, x + ambient_, x_plus_delta);
    for (std::size_t k = 0; k < free_.size(); ++k) x_plus_delta[free_[k]] += scale_[k] * delta[k];
    return true;
  }
  bool PlusJacobian(const double*, double* jacobian) const override {
    const int t = TangentSize();
    std::fill(jacobian, jacobian + ambient_ * t, 0.0);
    for (int k = 0; k < t; ++k) jacobian[free_[k] * t + k] = scale_[k];
    return true;
  }
  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    for (std::size_t k = 0; k < free_.size(); ++k)
      y_minus_x[k] = (y[free_[k]] - x[free_[k]]) / scale_[k];
    return true;
  }
  bool MinusJacobian(const double*, double* jacobian) const override {
    const int t = TangentSize();
    std::fill(jacobian, jacobian + ambient_ * t, 0.0);
    for (int k = 0; k < t; ++k) jacobian[k * ambient_ + free_[k]] = 1.0 / scale_[k];
    return true;
  }

 private:
  int ambient_;
  std::vector<int> free_;
  std::vector<double> scale_;
};

struct UsedView {
  const TargetDetection* detection;
  Vector6d pose;
};

// Which camera parameters stay constant during the refinement.
std::vector<bool> constant_params(const CentralCalibrationOptions& o) {
  std::vector<bool> c(static_cast<std::size_t>(num_params(o.model)), false);
  c[kCx] = c[kCy] = o.fix_principal_point;
  c[kK1] = !o.estimate_k1;
  c[kK2] = !o.estimate_k2;
  c[kK3] = !o.estimate_k3;
  c[kP1] = c[kP2] = !o.estimate_tangential;
  if (o.model == CameraModel::kScheimpflug) c[kTauX] = c[kTauY] = o.fix_tilt;
  return c;
}

// Largest angle between the target normals of any two views, rad.
double normal_spread_rad(const std::vector<UsedView>& views) {
  double spread = 0;
  for (std::size_t a = 0; a < views.size(); ++a) {
    const Eigen::Vector3d na = angle_axis_to_rotation(views[a].pose.head<3>()).col(2);
    for (std::size_t b = a + 1; b < views.size(); ++b) {
      const Eigen::Vector3d nb = angle_axis_to_rotation(views[b].pose.head<3>()).col(2);
      spread = std::max(spread, std::atan2(na.cross(nb).norm(), na.dot(nb)));
    }
  }
  return spread;
}

Json matrix_json(const Eigen::MatrixXd& m) {
  Json rows = Json::array();
  for (int i = 0; i < m.rows(); ++i) {
    Json row = Json::array();
    for (int j = 0; j < m.cols(); ++j) row.push_back(m(i, j));
    rows.push_back(row);
  }
  return rows;
}

}  // namespace

void CentralCalibrationOptions::validate(const std::string& where) const {
  require(
      model == CameraModel::kPinhole || model == CameraModel::kScheimpflug, where,
      "model must be pinhole or scheimpflug for the central calibration, got " + to_string(model));
  require(std::isfinite(initial_tau_x) && std::abs(initial_tau_x) < kPi / 4, where,
          "initial_tau_x must satisfy |tau| < pi/4 rad, got " + format_number(initial_tau_x));
  require(std::isfinite(initial_tau_y) && std::abs(initial_tau_y) < kPi / 4, where,
          "initial_tau_y must satisfy |tau| < pi/4 rad, got " + format_number(initial_tau_y));
  require(min_views >= 3, where, "min_views must be >= 3, got " + std::to_string(min_views));
  require(
      std::isfinite(min_normal_spread_rad) && min_normal_spread_rad > 0 &&
          min_normal_spread_rad < kPi / 2,
      where,
      "min_normal_spread_rad must be in (0, pi/2), got " + format_number(min_normal_spread_rad));
  require(max_iterations >= 1, where,
          "max_iterations must be >= 1, got " + std::to_string(max_iterations));
  for (const auto& [name, value] :
       {std::pair<const char*, double>{"function_tolerance", function_tolerance},
        {"gradient_tolerance", gradient_tolerance},
        {"parameter_tolerance", parameter_tolerance}})
    require(std::isfinite(value) && value > 0 && value < 1, where,
            std::string(name) + " must be in (0, 1), got " + format_number(value));
}

Eigen::VectorXd CentralCalibrationResult::camera_sigma() const {
  return camera_covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
}

CentralCalibrationResult calibrate_central(const Target& target,
                                           const std::vector<TargetDetection>& detections,
                                           const CentralCalibrationOptions& options) {
  options.validate("central calibration options");
  target.validate("target '" + target.id + "'");
  const auto t_start = std::chrono::steady_clock::now();

  CentralCalibrationResult result;
  result.target = target;
  result.options = options;
  result.date_utc = utc_now_iso8601();

  // ---- Views: skip those without the target, check sizes and point counts.
  std::vector<UsedView> views;
  std::vector<std::string> missing;
  for (const TargetDetection& d : detections) {
    if (!d.found) {
      missing.push_back(d.image_name);
      result.summary.warnings.push_back("skipped " + d.image_name + ": " +
                                        (d.message.empty() ? "target not found" : d.message));
      continue;
    }
    if (static_cast<int>(d.image_points_px.size()) != target.num_points())
      throw InputError(d.image_name + ": detection has " +
                       std::to_string(d.image_points_px.size()) + " points, target '" + target.id +
                       "' has " + std::to_string(target.num_points()));
    if (!(std::isfinite(d.sigma_px) && d.sigma_px > 0))
      throw InputError(d.image_name + ": detection sigma_px must be finite and > 0, got " +
                       format_number(d.sigma_px));
    for (const auto& uv : d.image_points_px)
      if (!uv.allFinite()) throw InputError(d.image_name + ": non-finite image point");
    if (!views.empty()) {
      const TargetDetection& first = *views.front().detection;
      if (d.image_width != first.image_width || d.image_height != first.image_height)
        throw InputError("images of different sizes: " + first.image_name + " is " +
                         std::to_string(first.image_width) + "x" +
                         std::to_string(first.image_height) + " px, " + d.image_name + " is " +
                         std::to_string(d.image_width) + "x" + std::to_string(d.image_height) +
                         " px (one calibration needs one sensor format)");
    }
    views.push_back({&d, Vector6d::Zero()});
  }
  if (static_cast<int>(views.size()) < options.min_views) {
    std::string message = "too few calibration views: the target was found in " +
                          std::to_string(views.size()) + " of " +
                          std::to_string(detections.size()) + " images, need at least " +
                          std::to_string(options.min_views) + " (min_views)";
    if (!missing.empty()) {
      message += "; not found in:";
      for (const auto& m : missing) message += " " + m;
    }
    throw InputError(message);
  }
  const int width = views.front().detection->image_width;
  const int height = views.front().detection->image_height;
  if (width <= 0 || height <= 0)
    throw InputError(views.front().detection->image_name + ": image size must be positive");

  // ---- 1. OpenCV initial estimate (pinhole).
  const std::vector<Eigen::Vector3d> object = object_points(target);
  std::vector<std::vector<cv::Point3f>> cv_object(views.size());
  std::vector<std::vector<cv::Point2f>> cv_image(views.size());
  for (std::size_t v = 0; v < views.size(); ++v) {
    for (std::size_t k = 0; k < object.size(); ++k) {
      cv_object[v].emplace_back(static_cast<float>(object[k].x()),
                                static_cast<float>(object[k].y()), 0.0f);
      const Eigen::Vector2d& uv = views[v].detection->image_points_px[k];
      cv_image[v].emplace_back(static_cast<float>(uv.x()), static_cast<float>(uv.y()));
    }
  }
  int flags = 0;
  if (!options.estimate_k1) flags |= cv::CALIB_FIX_K1;
  if (!options.estimate_k2) flags |= cv::CALIB_FIX_K2;
  if (!options.estimate_k3) flags |= cv::CALIB_FIX_K3;
  if (!options.estimate_tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  if (options.fix_principal_point) flags |= cv::CALIB_FIX_PRINCIPAL_POINT;
  cv::Mat k_cv, dist_cv;
  std::vector<cv::Mat> rvecs, tvecs;
  try {
    result.summary.opencv_rms_px = cv::calibrateCamera(
        cv_object, cv_image, cv::Size(width, height), k_cv, dist_cv, rvecs, tvecs, flags,
        cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, DBL_EPSILON));
  } catch (const cv::Exception& e) {
    throw NumericalError("initial calibration (cv::calibrateCamera) failed on " +
                         std::to_string(views.size()) + " views: " + e.what());
  }
  for (std::size_t v = 0; v < views.size(); ++v) {
    for (int i = 0; i < 3; ++i) {
      views[v].pose[i] = rvecs[v].at<double>(i);
      views[v].pose[3 + i] = tvecs[v].at<double>(i);
    }
  }

  // ---- 2. Degeneracy: parallel target planes.
  const double spread = normal_spread_rad(views);
  if (!(spread >= options.min_normal_spread_rad))
    throw NumericalError(
        "degenerate calibration views: all " + std::to_string(views.size()) +
        " target poses are nearly parallel (largest angle between target normals " +
        format_number(spread * 180 / kPi, 3) +
        " deg, need >= " + format_number(options.min_normal_spread_rad * 180 / kPi, 3) +
        " deg, min_normal_spread_rad): the focal length is not observable; tilt the target "
        "between views");

  // ---- Initial camera vector.
  const int n = num_params(options.model);
  Eigen::VectorXd cam = Eigen::VectorXd::Zero(n);
  cam[kFx] = k_cv.at<double>(0, 0);
  cam[kFy] = k_cv.at<double>(1, 1);
  cam[kCx] = k_cv.at<double>(0, 2);
  cam[kCy] = k_cv.at<double>(1, 2);
  for (int i = 0; i < 5 && i < dist_cv.cols * dist_cv.rows; ++i)
    cam[kK1 + i] = dist_cv.at<double>(i);
  if (options.fix_principal_point) {
    cam[kCx] = (width - 1) * 0.5;
    cam[kCy] = (height - 1) * 0.5;
  }
  if (options.model == CameraModel::kScheimpflug) {
    cam[kTauX] = options.initial_tau_x;
    cam[kTauY] = options.initial_tau_y;
  }
  if (!cam.allFinite() || !(cam[kFx] > 0) || !(cam[kFy] > 0))
    throw NumericalError(
        "initial calibration (cv::calibrateCamera) gave an invalid camera "
        "(non-finite or non-positive focal length)");

  // ---- 3. Ceres refinement.
  ceres::Problem::Options problem_options;
  ceres::Problem problem(problem_options);
  const std::vector<bool> constant = constant_params(options);

  // Natural scales of the parameters: 1 / RMS Jacobian column at the initial solution.
  Eigen::VectorXd cam_col2 = Eigen::VectorXd::Zero(n);
  std::vector<Vector6d> pose_col2(views.size(), Vector6d::Zero());
  for (std::size_t v = 0; v < views.size(); ++v) {
    const TargetDetection& d = *views[v].detection;
    for (std::size_t k = 0; k < object.size(); ++k) {
      ReprojectionCost cost(options.model, width, height, object[k], d.image_points_px[k],
                            d.sigma_px);
      double residual[2];
      Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor> j_cam(2, n);
      Eigen::Matrix<double, 2, 6, Eigen::RowMajor> j_pose;
      const double* params[2] = {cam.data(), views[v].pose.data()};
      double* jac[2] = {j_cam.data(), j_pose.data()};
      if (!cost.Evaluate(params, residual, jac))
        throw NumericalError(d.image_name + ": target point " + std::to_string(k) +
                             " does not project with the initial calibration (behind the "
                             "camera or outside the distortion model's valid region)");
      cam_col2 += j_cam.colwise().squaredNorm().transpose();
      pose_col2[v] += j_pose.colwise().squaredNorm().transpose();
    }
  }
  const auto scale_of = [](double col2) { return col2 > 0 ? 1.0 / std::sqrt(col2) : 1.0; };
  std::vector<double> cam_scale(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) cam_scale[i] = scale_of(cam_col2[i]);

  // All parameter blocks in one array, camera first, then the views in order: Ceres'
  // covariance orders blocks by address, so this keeps its arithmetic (and the output bits)
  // independent of where the heap happened to put separately allocated blocks.
  std::vector<double> storage(static_cast<std::size_t>(n) + 6 * views.size());
  double* const cam_block = storage.data();
  const auto pose_block = [&](std::size_t v) { return storage.data() + n + 6 * v; };
  Eigen::Map<Eigen::VectorXd>(cam_block, n) = cam;
  for (std::size_t v = 0; v < views.size(); ++v)
    Eigen::Map<Vector6d>(pose_block(v)) = views[v].pose;

  for (std::size_t v = 0; v < views.size(); ++v) {
    const TargetDetection& d = *views[v].detection;
    for (std::size_t k = 0; k < object.size(); ++k)
      problem.AddResidualBlock(new ReprojectionCost(options.model, width, height, object[k],
                                                    d.image_points_px[k], d.sigma_px),
                               nullptr, cam_block, pose_block(v));
    std::vector<double> pose_scale(6);
    for (int i = 0; i < 6; ++i) pose_scale[i] = scale_of(pose_col2[v][i]);
    problem.SetManifold(pose_block(v),
                        new ScaledSubsetManifold(pose_scale, std::vector<bool>(6, false)));
  }
  problem.SetManifold(cam_block, new ScaledSubsetManifold(cam_scale, constant));

  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_SCHUR;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.gradient_tolerance = options.gradient_tolerance;
  solver_options.parameter_tolerance = options.parameter_tolerance;
  solver_options.num_threads = 1;  // deterministic
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary solver_summary;
  ceres::Solve(solver_options, &problem, &solver_summary);
  result.summary.termination =
      std::string(ceres::TerminationTypeToString(solver_summary.termination_type)) + ": " +
      solver_summary.message;
  result.summary.iterations = static_cast<int>(solver_summary.iterations.size());
  result.summary.initial_cost = solver_summary.initial_cost;
  result.summary.final_cost = solver_summary.final_cost;
  if (solver_summary.termination_type == ceres::NO_CONVERGENCE)
    throw NumericalError("camera calibration did not converge in " +
                         std::to_string(options.max_iterations) +
                         " iterations (raise max_iterations): " + solver_summary.message);
  if (solver_summary.termination_type != ceres::CONVERGENCE)
    throw NumericalError("camera calibration failed (" + result.summary.termination + ")");

  cam = Eigen::Map<const Eigen::VectorXd>(cam_block, n);
  for (std::size_t v = 0; v < views.size(); ++v)
    views[v].pose = Eigen::Map<const Vector6d>(pose_block(v));

  // ---- Residual statistics.
  const int num_free_cam = static_cast<int>(std::count(constant.begin(), constant.end(), false));
  result.num_points = static_cast<int>(views.size() * object.size());
  result.num_residuals = 2 * result.num_points;
  result.num_free_params = num_free_cam + 6 * static_cast<int>(views.size());
  const int dof = result.num_residuals - result.num_free_params;
  if (dof <= 0)
    throw NumericalError(
        "camera calibration has no redundancy: " + std::to_string(result.num_residuals) +
        " residuals for " + std::to_string(result.num_free_params) + " parameters; add views");
  result.camera.model = options.model;
  result.camera.width = width;
  result.camera.height = height;
  result.camera.params = cam;
  try {
    result.camera.validate("calibrated camera");
  } catch (const InputError& e) {
    throw NumericalError(std::string("camera calibration converged to an invalid camera: ") +
                         e.what());
  }
  double sum_sq_px = 0;
  for (std::size_t v = 0; v < views.size(); ++v) {
    const TargetDetection& d = *views[v].detection;
    double view_sq = 0;
    for (std::size_t k = 0; k < object.size(); ++k) {
      const auto uv = project(result.camera, transform_point(views[v].pose, object[k]));
      if (!uv)
        throw NumericalError(d.image_name +
                             ": a target point does not project with "
                             "the calibrated camera");
      view_sq += (*uv - d.image_points_px[k]).squaredNorm();
    }
    sum_sq_px += view_sq;
    CalibratedView cv_view;
    cv_view.image_name = d.image_name;
    cv_view.image_sha256 = d.image_sha256;
    cv_view.cam_from_target = AngleAxisPose::from_vector(views[v].pose);
    cv_view.num_points = static_cast<int>(object.size());
    cv_view.rms_px = std::sqrt(view_sq / static_cast<double>(object.size()));
    result.views.push_back(std::move(cv_view));
  }
  result.rms_px = std::sqrt(sum_sq_px / result.num_points);
  result.sigma_px = std::sqrt(sum_sq_px / dof);
  result.variance_factor = 2 * solver_summary.final_cost / dof;
  // LM decreases the cost monotonically from the OpenCV solution, so only the float
  // conversion of OpenCV's inputs can make it "worse"; anything more is worth a warning.
  if (options.model == CameraModel::kPinhole &&
      result.rms_px > result.summary.opencv_rms_px * (1 + 1e-6) + 1e-9)
    result.summary.warnings.push_back("refined RMS " + format_number(result.rms_px) +
                                      " px is worse than OpenCV's " +
                                      format_number(result.summary.opencv_rms_px) + " px");

  // ---- 4. Covariance.
  ceres::Covariance::Options cov_options;
  cov_options.algorithm_type = ceres::DENSE_SVD;
  cov_options.null_space_rank = 0;  // a rank-deficient problem is an error, not truncated
  cov_options.num_threads = 1;
  ceres::Covariance covariance(cov_options);
  std::vector<std::pair<const double*, const double*>> blocks = {{cam_block, cam_block}};
  for (std::size_t v = 0; v < views.size(); ++v) {
    blocks.emplace_back(pose_block(v), pose_block(v));
    blocks.emplace_back(cam_block, pose_block(v));
  }
  if (!covariance.Compute(blocks, &problem))
    throw NumericalError(
        "camera calibration: the covariance cannot be computed because the normal matrix is "
        "rank-deficient, i.e. some parameter is not observable from these views (e.g. the "
        "Scheimpflug tilt without lens distortion: set fix_tilt, or add views at other "
        "distances and angles)");
  const double s0_sq = result.variance_factor;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> cc(n, n);
  covariance.GetCovarianceBlock(cam_block, cam_block, cc.data());
  result.camera_covariance = s0_sq * cc;
  const double rel_u_pitch = target.u_pitch_mm / target.pitch_mm;
  for (std::size_t v = 0; v < views.size(); ++v) {
    Eigen::Matrix<double, 6, 6, Eigen::RowMajor> pp;
    covariance.GetCovarianceBlock(pose_block(v), pose_block(v), pp.data());
    Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor> cp(n, 6);
    covariance.GetCovarianceBlock(cam_block, pose_block(v), cp.data());
    CalibratedView& out = result.views[v];
    out.pose_covariance = s0_sq * pp;
    const Eigen::Vector3d t = views[v].pose.tail<3>();
    out.pose_covariance.bottomRightCorner<3, 3>() += rel_u_pitch * rel_u_pitch * t * t.transpose();
    out.camera_pose_covariance = s0_sq * cp;
  }
  result.summary.solve_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return result;
}

Json to_json(const CentralCalibrationOptions& o) {
  return Json{{"model", to_string(o.model)},
              {"estimate_k1", o.estimate_k1},
              {"estimate_k2", o.estimate_k2},
              {"estimate_k3", o.estimate_k3},
              {"estimate_tangential", o.estimate_tangential},
              {"fix_principal_point", o.fix_principal_point},
              {"fix_tilt", o.fix_tilt},
              {"initial_tau_x", o.initial_tau_x},
              {"initial_tau_y", o.initial_tau_y},
              {"min_views", o.min_views},
              {"min_normal_spread_rad", o.min_normal_spread_rad},
              {"max_iterations", o.max_iterations},
              {"function_tolerance", o.function_tolerance},
              {"gradient_tolerance", o.gradient_tolerance},
              {"parameter_tolerance", o.parameter_tolerance}};
}

Json to_json(const CentralCalibrationResult& r) {
  const auto& names = param_names(r.camera.model);
  const Eigen::VectorXd sigma = r.camera_sigma();
  Json sigma_json = Json::object();
  for (std::size_t i = 0; i < names.size(); ++i) sigma_json[names[i]] = sigma[i];
  Json views = Json::array();
  for (const CalibratedView& v : r.views) {
    views.push_back({{"image", v.image_name},
                     {"sha256", v.image_sha256},
                     {"rms_px", v.rms_px},
                     {"num_points", v.num_points},
                     {"cam_from_target",
                      {{"angle_axis", to_json(v.cam_from_target.angle_axis)},
                       {"translation_mm", to_json(v.cam_from_target.translation_mm)}}},
                     {"pose_covariance", matrix_json(v.pose_covariance)}});
  }
  Json target{{"id", r.target.id},
              {"type", to_string(r.target.type)},
              {"rows", r.target.rows},
              {"cols", r.target.cols},
              {"pitch_mm", r.target.pitch_mm},
              {"u_pitch_mm", r.target.u_pitch_mm},
              {"certificate_number", r.target.certificate_number}};
  Json summary{{"termination", r.summary.termination},     {"iterations", r.summary.iterations},
               {"initial_cost", r.summary.initial_cost},   {"final_cost", r.summary.final_cost},
               {"opencv_rms_px", r.summary.opencv_rms_px}, {"warnings", r.summary.warnings}};
  Json j{{"schema", "tracemet.camera_calibration/1"},
         {"camera", to_json(r.camera)},
         {"param_names", names},
         {"camera_covariance", matrix_json(r.camera_covariance)},
         {"camera_sigma", sigma_json},
         {"rms_px", r.rms_px},
         {"sigma_px", r.sigma_px},
         {"variance_factor", r.variance_factor},
         {"num_views", r.num_views()},
         {"num_points", r.num_points},
         {"num_free_params", r.num_free_params},
         {"views", views},
         {"target", target},
         {"software", std::string("tracemet ") + TRACEMET_VERSION},
         {"options", to_json(r.options)},
         {"summary", summary}};
  // The id identifies the calibration by its content: the same inputs and software give the
  // same id whenever they ran (date and solve time are left out).
  j["id"] = sha256_hex(dump_json(j)).substr(0, 16);
  j["date_utc"] = r.date_utc;
  return j;
}

}  // namespace tracemet
