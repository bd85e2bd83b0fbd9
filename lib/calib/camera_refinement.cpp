#include "calib/camera_refinement.h"

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "calib/ceres_setup.h"
#include "calib/reprojection_cost.h"
#include "core/error.h"

namespace tracemet::calib_detail {
namespace {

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

// Linearisation check (camera_refinement.h): the largest factor by which the cost change at
// one standard deviation along an axis of the covariance may differ from the quadratic
// model's s0²/2. Between the worst well-posed set measured (4.5) and the best ill-posed one
// (230, the Scheimpflug tilt with tangential terms; 50 synthetic sets each of 8 and 15
// views). Exact data (σ below kMinCheckedSigmaPx) leave nothing to check: the 1σ steps would
// be below the rounding of the residuals.
constexpr double kMaxCostRatio = 10.0;
constexpr double kMinCheckedSigmaPx = 1e-6;

struct AxisCheck {
  double ratio = 1.0;    // cost change / (s0²/2) at the worse of ±1σ; inf: no value
  Eigen::VectorXd step;  // the 1σ step along that axis, tangent coordinates
};

// The axis of the covariance s0²·(JᵀJ)⁻¹ (tangent coordinates of `blocks`, in order) whose
// cost change at ±1σ departs most from the quadratic model, and that change.
AxisCheck worst_axis(ceres::Problem* problem, const std::vector<double*>& blocks, double s0_sq) {
  ceres::Problem::EvaluateOptions eval;
  eval.parameter_blocks = blocks;
  eval.num_threads = 1;
  double cost0 = 0;
  ceres::CRSMatrix crs;
  if (!problem->Evaluate(eval, &cost0, nullptr, nullptr, &crs))
    throw NumericalError("camera calibration: the Jacobian cannot be evaluated at the solution");
  Eigen::MatrixXd jac = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
  for (int r = 0; r < crs.num_rows; ++r)
    for (int k = crs.rows[r]; k < crs.rows[r + 1]; ++k) jac(r, crs.cols[k]) = crs.values[k];
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(jac.transpose() * jac);

  std::vector<std::vector<double>> saved;
  for (double* b : blocks) saved.emplace_back(b, b + problem->ParameterBlockSize(b));
  // Cost at the solution ⊞ step (tangent coordinates); false where a point does not project.
  auto cost_at = [&](const Eigen::VectorXd& step, double* cost) {
    int offset = 0;
    for (std::size_t i = 0; i < blocks.size(); ++i) {
      const ceres::Manifold* m = problem->GetManifold(blocks[i]);
      m->Plus(saved[i].data(), step.data() + offset, blocks[i]);
      offset += m->TangentSize();
    }
    const bool ok = problem->Evaluate(eval, cost, nullptr, nullptr, nullptr);
    for (std::size_t i = 0; i < blocks.size(); ++i)
      std::copy(saved[i].begin(), saved[i].end(), blocks[i]);
    return ok && std::isfinite(*cost);
  };
  AxisCheck worst;
  double worst_log = -1;
  for (int k = 0; k < eig.eigenvalues().size(); ++k) {
    const double lambda = eig.eigenvalues()[k];
    const Eigen::VectorXd axis = eig.eigenvectors().col(k);
    double ratio = std::numeric_limits<double>::infinity();
    if (lambda > 0) {
      const Eigen::VectorXd step = std::sqrt(s0_sq / lambda) * axis;
      double plus = 0, minus = 0;
      if (cost_at(step, &plus) && cost_at(-step, &minus)) {
        const double expected = 0.5 * s0_sq;
        const double r_plus = (plus - cost0) / expected, r_minus = (minus - cost0) / expected;
        // The worse side, as a factor (a drop or no rise at all counts as infinitely worse).
        const auto factor = [](double r) {
          return r > 0 ? std::max(r, 1 / r) : std::numeric_limits<double>::infinity();
        };
        ratio = factor(r_plus) >= factor(r_minus) ? r_plus : r_minus;
      }
    }
    const double log_dev = ratio > 0 && std::isfinite(ratio)
                               ? std::abs(std::log(ratio))
                               : std::numeric_limits<double>::infinity();
    if (log_dev > worst_log) {
      worst_log = log_dev;
      worst.ratio = ratio;
      worst.step = lambda > 0 ? Eigen::VectorXd(std::sqrt(s0_sq / lambda) * axis) : axis;
    }
  }
  return worst;
}

}  // namespace

std::string format_number(double x, int precision) {
  std::ostringstream os;
  os.precision(precision);
  os << x;
  return os.str();
}

std::vector<const TargetDetection*> usable_views(const Target& target,
                                                 const std::vector<TargetDetection>& detections,
                                                 int min_views,
                                                 std::vector<std::string>* warnings) {
  std::vector<const TargetDetection*> views;
  std::vector<std::string> missing;
  for (const TargetDetection& d : detections) {
    if (!d.found) {
      missing.push_back(d.image_name);
      warnings->push_back("skipped " + d.image_name + ": " +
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
      const TargetDetection& first = *views.front();
      if (d.image_width != first.image_width || d.image_height != first.image_height)
        throw InputError("images of different sizes: " + first.image_name + " is " +
                         std::to_string(first.image_width) + "x" +
                         std::to_string(first.image_height) + " px, " + d.image_name + " is " +
                         std::to_string(d.image_width) + "x" + std::to_string(d.image_height) +
                         " px (one calibration needs one sensor format)");
    }
    views.push_back(&d);
  }
  if (static_cast<int>(views.size()) < min_views) {
    std::string message = "too few calibration views: the target was found in " +
                          std::to_string(views.size()) + " of " +
                          std::to_string(detections.size()) + " images, need at least " +
                          std::to_string(min_views) + " (min_views)";
    if (!missing.empty()) {
      message += "; not found in:";
      for (const auto& m : missing) message += " " + m;
    }
    throw InputError(message);
  }
  if (views.front()->image_width <= 0 || views.front()->image_height <= 0)
    throw InputError(views.front()->image_name + ": image size must be positive");
  return views;
}

double rms_reprojection_px(const Camera& camera, const std::vector<Eigen::Vector3d>& object,
                           const std::vector<const TargetDetection*>& views,
                           const std::vector<Vector6d>& poses) {
  double sum_sq = 0;
  for (std::size_t v = 0; v < views.size(); ++v) {
    for (std::size_t k = 0; k < object.size(); ++k) {
      const auto uv = project(camera, transform_point(poses[v], object[k]));
      if (!uv)
        throw NumericalError(views[v]->image_name + ": target point " + std::to_string(k) +
                             " does not project with the camera");
      sum_sq += (*uv - views[v]->image_points_px[k]).squaredNorm();
    }
  }
  return std::sqrt(sum_sq / static_cast<double>(views.size() * object.size()));
}

Eigen::VectorXd pitch_gradient_camera(const Camera& camera) {
  const Eigen::VectorXd& p = camera.params;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(p.size());
  if (camera.model != CameraModel::kTelecentric) return g;
  // camera.h storage order: m, u0, v0, k1, k2, xd, yd.
  g[0] = -p[0];
  g[3] = -2 * p[3];
  g[4] = -4 * p[4];
  g[5] = p[5];
  g[6] = p[6];
  return g;
}

Vector6d pitch_gradient_pose(CameraModel model, const AngleAxisPose& cam_from_target) {
  Vector6d g = Vector6d::Zero();
  g.tail<3>() = cam_from_target.translation_mm;
  if (model == CameraModel::kTelecentric) g[5] = 0;  // tz is held at 0, not a parameter
  return g;
}

void add_pitch_covariance(double rel_u_pitch, CameraCalibrationResult* result) {
  if (!(rel_u_pitch > 0)) return;
  const Eigen::VectorXd g_cam = rel_u_pitch * pitch_gradient_camera(result->camera);
  result->camera_covariance += g_cam * g_cam.transpose();
  for (CalibratedView& v : result->views) {
    const Vector6d g_pose =
        rel_u_pitch * pitch_gradient_pose(result->camera.model, v.cam_from_target);
    v.pose_covariance += g_pose * g_pose.transpose();
    if (v.camera_pose_covariance.size() > 0) v.camera_pose_covariance += g_cam * g_pose.transpose();
  }
}

void refine_camera_and_poses(const RefinementSetup& setup,
                             const std::vector<Eigen::Vector3d>& object,
                             const std::vector<const TargetDetection*>& views,
                             const std::vector<Vector6d>& initial_poses,
                             CameraCalibrationResult* result) {
  const int n = num_params(setup.model);
  const int width = setup.width, height = setup.height;
  ceres::Problem::Options problem_options;
  ceres::Problem problem(problem_options);

  // Natural scales of the parameters: 1 / RMS Jacobian column at the initial solution.
  Eigen::VectorXd cam_col2 = Eigen::VectorXd::Zero(n);
  std::vector<Vector6d> pose_col2(views.size(), Vector6d::Zero());
  for (std::size_t v = 0; v < views.size(); ++v) {
    const TargetDetection& d = *views[v];
    for (std::size_t k = 0; k < object.size(); ++k) {
      ReprojectionCost cost(setup.model, width, height, object[k], d.image_points_px[k],
                            d.sigma_px);
      double residual[2];
      Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor> j_cam(2, n);
      Eigen::Matrix<double, 2, 6, Eigen::RowMajor> j_pose;
      const double* params[2] = {setup.initial_camera.data(), initial_poses[v].data()};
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
  const std::vector<bool> pose_constant(setup.pose_constant.begin(), setup.pose_constant.end());

  // All parameter blocks in one array, camera first, then the views in order: Ceres'
  // covariance orders blocks by address, so this keeps its arithmetic (and the output bits)
  // independent of where the heap happened to put separately allocated blocks.
  std::vector<double> storage(static_cast<std::size_t>(n) + 6 * views.size());
  double* const cam_block = storage.data();
  const auto pose_block = [&](std::size_t v) { return storage.data() + n + 6 * v; };
  Eigen::Map<Eigen::VectorXd>(cam_block, n) = setup.initial_camera;
  for (std::size_t v = 0; v < views.size(); ++v)
    Eigen::Map<Vector6d>(pose_block(v)) = initial_poses[v];

  for (std::size_t v = 0; v < views.size(); ++v) {
    const TargetDetection& d = *views[v];
    for (std::size_t k = 0; k < object.size(); ++k)
      problem.AddResidualBlock(new ReprojectionCost(setup.model, width, height, object[k],
                                                    d.image_points_px[k], d.sigma_px),
                               nullptr, cam_block, pose_block(v));
    std::vector<double> pose_scale(6);
    for (int i = 0; i < 6; ++i) pose_scale[i] = scale_of(pose_col2[v][i]);
    problem.SetManifold(pose_block(v), new ScaledSubsetManifold(pose_scale, pose_constant));
  }
  problem.SetManifold(cam_block, new ScaledSubsetManifold(cam_scale, setup.camera_constant));

  const ceres::Solver::Options solver_options =
      lm_options(ceres::DENSE_SCHUR, setup.max_iterations, setup.function_tolerance,
                 setup.gradient_tolerance, setup.parameter_tolerance);
  ceres::Solver::Summary solver_summary;
  ceres::Solve(solver_options, &problem, &solver_summary);
  CameraCalibrationSummary& summary = result->summary;
  summary.termination =
      std::string(ceres::TerminationTypeToString(solver_summary.termination_type)) + ": " +
      solver_summary.message;
  summary.iterations = static_cast<int>(solver_summary.iterations.size());
  summary.initial_cost = solver_summary.initial_cost;
  summary.final_cost = solver_summary.final_cost;
  if (solver_summary.termination_type == ceres::NO_CONVERGENCE && setup.require_convergence)
    throw NumericalError(
        "camera calibration did not converge in " + std::to_string(setup.max_iterations) +
        " iterations. A crawl to the iteration limit usually means that a parameter is nearly "
        "unobservable from these views (e.g. the Scheimpflug tilt estimated together with the "
        "tangential terms p1, p2, which have the same first-order effect: set "
        "estimate_tangential = false or fix_tilt): fix that parameter or add views at other "
        "distances and tilts; raising max_iterations alone ends in a rank-deficient or "
        "non-linear covariance, which is refused (Ceres: " +
        solver_summary.message + ")");
  if (solver_summary.termination_type != ceres::CONVERGENCE &&
      solver_summary.termination_type != ceres::NO_CONVERGENCE)
    throw NumericalError("camera calibration failed (" + summary.termination + ")");

  const Eigen::VectorXd cam = Eigen::Map<const Eigen::VectorXd>(cam_block, n);
  std::vector<Vector6d> poses(views.size());
  for (std::size_t v = 0; v < views.size(); ++v)
    poses[v] = Eigen::Map<const Vector6d>(pose_block(v));

  // ---- Residual statistics.
  const int num_free_cam = static_cast<int>(
      std::count(setup.camera_constant.begin(), setup.camera_constant.end(), false));
  const int num_free_pose =
      static_cast<int>(std::count(pose_constant.begin(), pose_constant.end(), false));
  result->num_points = static_cast<int>(views.size() * object.size());
  result->num_residuals = 2 * result->num_points;
  result->num_free_params = num_free_cam + num_free_pose * static_cast<int>(views.size());
  const int dof = result->num_residuals - result->num_free_params;
  if (dof <= 0)
    throw NumericalError(
        "camera calibration has no redundancy: " + std::to_string(result->num_residuals) +
        " residuals for " + std::to_string(result->num_free_params) + " parameters; add views");
  result->camera.model = setup.model;
  result->camera.width = width;
  result->camera.height = height;
  result->camera.params = cam;
  try {
    result->camera.validate("calibrated camera");
  } catch (const InputError& e) {
    throw NumericalError(std::string("camera calibration converged to an invalid camera: ") +
                         e.what());
  }
  double sum_sq_px = 0;
  result->views.clear();
  for (std::size_t v = 0; v < views.size(); ++v) {
    const TargetDetection& d = *views[v];
    double view_sq = 0;
    for (std::size_t k = 0; k < object.size(); ++k) {
      const auto uv = project(result->camera, transform_point(poses[v], object[k]));
      if (!uv)
        throw NumericalError(d.image_name +
                             ": a target point does not project with "
                             "the calibrated camera");
      view_sq += (*uv - d.image_points_px[k]).squaredNorm();
    }
    sum_sq_px += view_sq;
    CalibratedView out;
    out.image_name = d.image_name;
    out.image_sha256 = d.image_sha256;
    out.cam_from_target = AngleAxisPose::from_vector(poses[v]);
    out.num_points = static_cast<int>(object.size());
    out.rms_px = std::sqrt(view_sq / static_cast<double>(object.size()));
    result->views.push_back(std::move(out));
  }
  result->rms_px = std::sqrt(sum_sq_px / result->num_points);
  result->sigma_px = std::sqrt(sum_sq_px / dof);
  result->variance_factor = 2 * solver_summary.final_cost / dof;

  // ---- Covariance.
  if (!setup.compute_covariance) return;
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
        "rank-deficient, i.e. some parameter is not observable from these views (" +
        setup.rank_deficiency_hint + ")");
  const double s0_sq = result->variance_factor;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> cc(n, n);
  covariance.GetCovarianceBlock(cam_block, cam_block, cc.data());
  result->camera_covariance = s0_sq * cc;
  for (std::size_t v = 0; v < views.size(); ++v) {
    Eigen::Matrix<double, 6, 6, Eigen::RowMajor> pp;
    covariance.GetCovarianceBlock(pose_block(v), pose_block(v), pp.data());
    Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor> cp(n, 6);
    covariance.GetCovarianceBlock(cam_block, pose_block(v), cp.data());
    result->views[v].pose_covariance = s0_sq * pp;
    result->views[v].camera_pose_covariance = s0_sq * cp;
  }

  // ---- Linearisation check: the covariance describes the estimate only where the model is
  // linear over about ±1σ. Along every axis of the covariance, the cost at ±1σ must rise by
  // s0²/2 within a factor kMaxCostRatio; a parameter combination that the data determine only
  // through second-order effects fails this long before the normal matrix is singular.
  if (!(result->sigma_px >= kMinCheckedSigmaPx)) return;
  std::vector<double*> all_blocks = {cam_block};
  for (std::size_t v = 0; v < views.size(); ++v) all_blocks.push_back(pose_block(v));
  const AxisCheck worst = worst_axis(&problem, all_blocks, s0_sq);
  if (worst.ratio >= 1 / kMaxCostRatio && worst.ratio <= kMaxCostRatio) return;
  // Name the camera parameters that the 1σ step moves by at least half their own σ (a step
  // on the 1σ ellipsoid moves each parameter by at most its σ).
  const std::vector<std::string>& names = param_names(setup.model);
  std::string combination;
  for (int i = 0, k = 0; i < n; ++i) {
    if (setup.camera_constant[static_cast<std::size_t>(i)]) continue;
    const double moved =
        cam_scale[i] * worst.step[k++] / std::sqrt(result->camera_covariance(i, i));
    if (std::abs(moved) >= 0.5)
      combination += (combination.empty() ? "" : ", ") + names[static_cast<std::size_t>(i)] + " " +
                     format_number(moved, 2) + " σ";
  }
  throw NumericalError(
      "camera calibration: the covariance is not a valid linearisation: one standard "
      "deviation along an axis of the covariance ellipsoid changes the cost " +
      (std::isfinite(worst.ratio)
           ? format_number(worst.ratio, 3) +
                 " times as much as the quadratic model predicts (allowed 1/" +
                 format_number(kMaxCostRatio) + " to " + format_number(kMaxCostRatio) + ")"
           : std::string("by a non-finite amount (a target point no longer projects)")) +
      "; that step moves " + (combination.empty() ? std::string("mainly the poses") : combination) +
      ": these parameters are not separately observable from these views (" +
      setup.rank_deficiency_hint + ")");
}

}  // namespace tracemet::calib_detail
