#include "calib/stage_direction.h"

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <memory>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <set>
#include <utility>

#include "calib/camera_refinement.h"
#include "calib/ceres_setup.h"
#include "calib/telecentric.h"
#include "core/error.h"

namespace tracemet {
namespace {

using calib_detail::format_number;
using Matrix32 = Eigen::Matrix<double, 3, 2>;

// n(θ) as the projection sees it, and its 3x2 Jacobian. Central: the unit vector
// normalize(n0 + E0 θ). Telecentric: (θ0, θ1, 0): the image sees only the in-plane part.
struct DirectionMap {
  bool telecentric = false;
  Eigen::Vector3d n0 = Eigen::Vector3d::UnitY();
  Matrix32 e0 = Matrix32::Zero();

  Eigen::Vector3d operator()(const Eigen::Vector2d& theta, Matrix32* jacobian) const {
    if (telecentric) {
      if (jacobian) {
        jacobian->setZero();
        (*jacobian)(0, 0) = 1;
        (*jacobian)(1, 1) = 1;
      }
      return {theta.x(), theta.y(), 0.0};
    }
    const Eigen::Vector3d v = n0 + e0 * theta;
    const double norm = v.norm();
    const Eigen::Vector3d n = v / norm;
    if (jacobian) *jacobian = (Eigen::Matrix3d::Identity() - n * n.transpose()) * e0 / norm;
    return n;
  }
};

// residual = (project(camera, R(ω) X + t + d·n(θ)) − uv) / σ; blocks [camera], [pose ω, t],
// [θ]. Analytic Jacobians from camera.h and calib/pose.h.
class StageReprojectionCost final : public ceres::CostFunction {
 public:
  StageReprojectionCost(CameraModel model, int width, int height, const Eigen::Vector3d& p_in_target,
                        const Eigen::Vector2d& uv_observed_px, double sigma_px, double reading_mm,
                        const DirectionMap& direction)
      : model_(model),
        width_(width),
        height_(height),
        p_in_target_(p_in_target),
        uv_observed_px_(uv_observed_px),
        inv_sigma_(1.0 / sigma_px),
        reading_mm_(reading_mm),
        direction_(direction) {
    set_num_residuals(2);
    mutable_parameter_block_sizes()->push_back(num_params(model));
    mutable_parameter_block_sizes()->push_back(6);
    mutable_parameter_block_sizes()->push_back(2);
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const int n = num_params(model_);
    const Camera camera =
        calib_detail::camera_from_block(model_, width_, height_, parameters[0]);
    const Vector6d pose = Eigen::Map<const Vector6d>(parameters[1]);
    const Eigen::Vector2d theta = Eigen::Map<const Eigen::Vector2d>(parameters[2]);
    const bool want = jacobians != nullptr;
    Eigen::Matrix<double, 3, 6> dp_dpose;
    Matrix32 dn_dtheta;
    const Eigen::Vector3d p = transform_point(pose, p_in_target_, want ? &dp_dpose : nullptr) +
                              reading_mm_ * direction_(theta, want ? &dn_dtheta : nullptr);
    Eigen::Matrix<double, 2, 3> duv_dp;
    Eigen::Matrix<double, 2, Eigen::Dynamic> duv_dcam;
    const auto uv = project(camera, p, want ? &duv_dp : nullptr,
                            (want && jacobians[0]) ? &duv_dcam : nullptr);
    if (!uv) return false;
    Eigen::Map<Eigen::Vector2d> r(residuals);
    r = (*uv - uv_observed_px_) * inv_sigma_;
    if (!want) return true;
    if (jacobians[0]) {
      Eigen::Map<Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor>> j(jacobians[0], 2, n);
      j = duv_dcam * inv_sigma_;
    }
    if (jacobians[1]) {
      Eigen::Map<Eigen::Matrix<double, 2, 6, Eigen::RowMajor>> j(jacobians[1]);
      j = duv_dp * dp_dpose * inv_sigma_;
    }
    if (jacobians[2]) {
      Eigen::Map<Eigen::Matrix<double, 2, 2, Eigen::RowMajor>> j(jacobians[2]);
      j = duv_dp * dn_dtheta * (reading_mm_ * inv_sigma_);
    }
    return true;
  }

 private:
  CameraModel model_;
  int width_, height_;
  Eigen::Vector3d p_in_target_;
  Eigen::Vector2d uv_observed_px_;
  double inv_sigma_;
  double reading_mm_;
  DirectionMap direction_;
};

// Permutations of the object points that are rotations of the grid about its centre (90°,
// 180°, 270°, where they map the grid onto itself): perm[k] = the point at the rotated place of k.
std::vector<std::vector<int>> grid_symmetries(const std::vector<Eigen::Vector3d>& object,
                                              double pitch_mm) {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& p : object) centre += p;
  centre /= static_cast<double>(object.size());
  std::vector<std::vector<int>> out;
  for (int quarter = 1; quarter <= 3; ++quarter) {
    const double a = quarter * M_PI / 2;
    const Eigen::Matrix2d r = Eigen::Rotation2Dd(a).toRotationMatrix();
    std::vector<int> perm(object.size(), -1);
    std::vector<bool> taken(object.size(), false);
    bool ok = true;
    for (std::size_t k = 0; k < object.size() && ok; ++k) {
      const Eigen::Vector2d q =
          centre.head<2>() + r * (object[k].head<2>() - centre.head<2>());
      ok = false;
      for (std::size_t j = 0; j < object.size(); ++j) {
        if (!taken[j] && (object[j].head<2>() - q).norm() < 1e-6 * pitch_mm) {
          perm[k] = static_cast<int>(j);
          taken[j] = true;
          ok = true;
          break;
        }
      }
    }
    if (ok) out.push_back(std::move(perm));
  }
  return out;
}

// Σ_k |(b_k − a_k) − mean(b − a)|²: how far the displacement field from a to b is from a
// uniform shift (small for the true correspondence, ~ target size² for a renumbering).
double displacement_spread(const std::vector<Eigen::Vector2d>& a,
                           const std::vector<Eigen::Vector2d>& b) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (std::size_t k = 0; k < a.size(); ++k) mean += b[k] - a[k];
  mean /= static_cast<double>(a.size());
  double s = 0;
  for (std::size_t k = 0; k < a.size(); ++k) s += (b[k] - a[k] - mean).squaredNorm();
  return s;
}

struct PreparedCapture {
  TargetDetection detection;  // points renumbered to the series' first capture
  double reading_mm = 0;
  std::string where;  // "series 'x' capture k (image)"
};

struct PreparedSeries {
  std::string name;
  std::string label;  // "series 'x'" for messages
  std::vector<PreparedCapture> captures;
  int num_renumbered = 0;
};

std::string series_label(const StageSeries& s, std::size_t index) {
  return s.name.empty() ? "series " + std::to_string(index) : "series '" + s.name + "'";
}

// Pose of one capture with the calibrated central camera: PnP (IPPE for the planar target,
// then LM) on the back-projected rays, i.e. in undistorted normalised coordinates.
Vector6d central_capture_pose(const Camera& camera, const std::vector<Eigen::Vector3d>& object,
                              const PreparedCapture& c) {
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (std::size_t k = 0; k < object.size(); ++k) {
    const auto ray = back_project(camera, c.detection.image_points_px[k]);
    if (!ray || !(ray->direction.z() > 0))
      throw NumericalError(c.where + ": target point " + std::to_string(k) +
                           " cannot be back-projected with the calibrated camera (outside the "
                           "calibrated field?)");
    obj.emplace_back(object[k].x(), object[k].y(), object[k].z());
    img.emplace_back(ray->direction.x() / ray->direction.z(),
                     ray->direction.y() / ray->direction.z());
  }
  const cv::Mat k_identity = cv::Mat::eye(3, 3, CV_64F);
  cv::Mat rvec, tvec;
  bool ok = false;
  try {
    ok = cv::solvePnP(obj, img, k_identity, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_IPPE);
    if (ok) cv::solvePnPRefineLM(obj, img, k_identity, cv::noArray(), rvec, tvec);
  } catch (const cv::Exception& e) {
    throw NumericalError(c.where + ": the pose of the target cannot be found (OpenCV: " +
                         e.what() + ")");
  }
  if (!ok) throw NumericalError(c.where + ": the pose of the target cannot be found (PnP failed)");
  Vector6d pose;
  for (int i = 0; i < 3; ++i) {
    pose[i] = rvec.at<double>(i);
    pose[3 + i] = tvec.at<double>(i);
  }
  if (!pose.allFinite() || !(pose[5] > 0))
    throw NumericalError(c.where + ": the pose of the target cannot be found (target behind the "
                         "camera)");
  return pose;
}

// Centroid of the target points in the camera frame: central from the PnP pose; telecentric
// (x, y, 0) by back-projection (seed 000 eq 5: the ray starts in the plane z = 0).
Eigen::Vector3d capture_centroid(const Camera& camera, const std::vector<Eigen::Vector3d>& object,
                                 const PreparedCapture& c, const Vector6d* central_pose) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < object.size(); ++k) {
    if (central_pose) {
      sum += transform_point(*central_pose, object[k]);
    } else {
      const auto ray = back_project(camera, c.detection.image_points_px[k]);
      if (!ray)
        throw NumericalError(c.where + ": target point " + std::to_string(k) +
                             " cannot be back-projected with the calibrated camera");
      sum += Eigen::Vector3d(ray->origin.x(), ray->origin.y(), 0.0);
    }
  }
  return sum / static_cast<double>(object.size());
}

void check_covariance_matrix(const Eigen::MatrixXd& c, int n, const std::string& what) {
  if (c.rows() != n || c.cols() != n)
    throw InputError(what + " is " + std::to_string(c.rows()) + "x" + std::to_string(c.cols()) +
                     ", the camera has " + std::to_string(n) +
                     " parameters (set include_camera_covariance = false to use the image "
                     "noise only)");
  if (!c.allFinite()) throw InputError(what + " has non-finite entries");
  if ((c - c.transpose()).cwiseAbs().maxCoeff() > 1e-9 * std::max(1e-300, c.cwiseAbs().maxCoeff()))
    throw InputError(what + " is not symmetric");
}

}  // namespace

std::string to_string(TelecentricDepth depth) {
  return depth == TelecentricDepth::kUnitNorm ? "unit_norm" : "external";
}

Eigen::Matrix<double, 3, 2> stage_tangent_basis(const Eigen::Vector3d& n) {
  int axis = 0;
  for (int i = 1; i < 3; ++i)
    if (std::abs(n[i]) < std::abs(n[axis])) axis = i;
  const Eigen::Vector3d c = Eigen::Vector3d::Unit(axis);
  const Eigen::Vector3d e1 = c.cross(n).normalized();
  const Eigen::Vector3d e2 = n.cross(e1).normalized();
  Matrix32 e;
  e.col(0) = e1;
  e.col(1) = e2;
  return e;
}

void StageDirectionOptions::validate(const std::string& where) const {
  require(depth_sign == -1 || depth_sign == 0 || depth_sign == 1, where + ": depth_sign",
          "must be -1, 0 (not set) or +1, got " + std::to_string(depth_sign));
  require(std::isfinite(external_nz) && std::abs(external_nz) < 1, where + ": external_nz",
          "must be finite with |external_nz| < 1, got " + format_number(external_nz));
  require(std::isfinite(external_nz_sigma) && external_nz_sigma >= 0,
          where + ": external_nz_sigma",
          "must be finite and >= 0, got " + format_number(external_nz_sigma));
  require(std::isfinite(min_image_motion_px) && min_image_motion_px >= 0,
          where + ": min_image_motion_px",
          "must be finite and >= 0, got " + format_number(min_image_motion_px));
  require(max_iterations >= 1, where + ": max_iterations",
          "must be >= 1, got " + std::to_string(max_iterations));
  for (const auto& [name, value] :
       {std::pair<const char*, double>{"function_tolerance", function_tolerance},
        {"gradient_tolerance", gradient_tolerance},
        {"parameter_tolerance", parameter_tolerance}})
    require(std::isfinite(value) && value > 0 && value < 1, where + ": " + name,
            "must be in (0, 1), got " + format_number(value));
}

Eigen::Vector3d StageDirectionResult::direction_sigma() const {
  return direction_covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
}

StageDirectionResult calibrate_stage_direction(const CameraCalibrationResult& calibration,
                                               const Target& target,
                                               const std::vector<StageSeries>& series,
                                               const StageDirectionOptions& options) {
  options.validate("stage direction options");
  target.validate("target '" + target.id + "'");
  const Camera& camera = calibration.camera;
  camera.validate("stage direction: camera calibration");
  const int nc = num_params(camera.model);
  const bool telecentric = camera.is_telecentric();
  if (telecentric && options.telecentric_depth == TelecentricDepth::kUnitNorm &&
      options.depth_sign == 0)
    throw InputError(
        "stage direction options: depth_sign: must be +1 or -1 for a telecentric camera with "
        "telecentric_depth = unit_norm: the image cannot show whether the part moves away from "
        "(+1) or towards (-1) the camera; set it from the set-up (seed 000: z_c1 < z_c2 is +1) "
        "or use telecentric_depth = external");
  if (options.include_camera_covariance)
    check_covariance_matrix(calibration.camera_covariance, nc,
                            "stage direction: camera calibration: camera_covariance");

  StageDirectionResult result;
  result.options = options;
  std::vector<std::string>& warnings = result.summary.warnings;
  const std::vector<Eigen::Vector3d> object = object_points(target);
  const std::size_t np = object.size();
  const auto symmetries = grid_symmetries(object, target.pitch_mm);

  // ---- Check the input, drop what cannot be used, fix the numbering.
  std::vector<PreparedSeries> used;
  std::vector<std::string> rejected;
  for (std::size_t si = 0; si < series.size(); ++si) {
    const StageSeries& s = series[si];
    PreparedSeries p;
    p.name = s.name.empty() ? std::to_string(si) : s.name;
    p.label = series_label(s, si);
    for (std::size_t ci = 0; ci < s.captures.size(); ++ci) {
      const StageCapture& c = s.captures[ci];
      const TargetDetection& d = c.detection;
      const std::string where =
          p.label + " capture " + std::to_string(ci) + " (" + d.image_name + ")";
      if (!std::isfinite(c.stage_reading_mm))
        throw InputError(where + ": stage reading is not finite");
      if (!d.found) {
        warnings.push_back("skipped " + where + ": " +
                           (d.message.empty() ? "target not found" : d.message));
        continue;
      }
      if (d.image_points_px.size() != np)
        throw InputError(where + ": detection has " + std::to_string(d.image_points_px.size()) +
                         " points, target '" + target.id + "' has " + std::to_string(np));
      if (!(std::isfinite(d.sigma_px) && d.sigma_px > 0))
        throw InputError(where + ": detection sigma_px must be finite and > 0, got " +
                         format_number(d.sigma_px));
      for (const auto& uv : d.image_points_px)
        if (!uv.allFinite()) throw InputError(where + ": non-finite image point");
      if (d.image_width != camera.width || d.image_height != camera.height)
        throw InputError(where + ": image is " + std::to_string(d.image_width) + "x" +
                         std::to_string(d.image_height) + " px, the calibrated camera " +
                         std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                         " px (detections must be in full-sensor pixels: add the ROI offset "
                         "and set the full sensor size)");
      p.captures.push_back({d, c.stage_reading_mm, where});
    }
    std::set<double> readings;
    for (const auto& c : p.captures) readings.insert(c.reading_mm);
    if (readings.size() < 2) {
      const std::string why = p.label + " has " + std::to_string(p.captures.size()) +
                              " usable captures at " + std::to_string(readings.size()) +
                              " distinct stage readings, needs 2";
      warnings.push_back("skipped " + why);
      rejected.push_back(why);
      continue;
    }
    // Renumber every capture to the first one's corner (calib/target.h).
    const auto& ref = p.captures.front().detection.image_points_px;
    for (std::size_t ci = 1; ci < p.captures.size(); ++ci) {
      auto& pts = p.captures[ci].detection.image_points_px;
      double best = displacement_spread(ref, pts);
      const std::vector<int>* best_perm = nullptr;
      for (const auto& perm : symmetries) {
        std::vector<Eigen::Vector2d> q(np);
        for (std::size_t k = 0; k < np; ++k) q[k] = pts[perm[k]];
        const double spread = displacement_spread(ref, q);
        if (spread < best) {
          best = spread;
          best_perm = &perm;
        }
      }
      if (best_perm) {
        std::vector<Eigen::Vector2d> q(np);
        for (std::size_t k = 0; k < np; ++k) q[k] = pts[(*best_perm)[k]];
        pts = std::move(q);
        ++p.num_renumbered;
        warnings.push_back("renumbered " + p.captures[ci].where +
                           ": the detector numbered the grid from another corner than in " +
                           p.captures.front().detection.image_name);
      }
    }
    used.push_back(std::move(p));
  }
  if (used.empty()) {
    std::string message =
        "stage direction calibration needs at least one series with the target found at 2 or "
        "more distinct stage readings; got " +
        std::to_string(series.size()) + " series";
    for (const auto& r : rejected) message += "; " + r;
    throw InputError(message);
  }

  // ---- Step 1: initial direction from the displacement of the target points (eq 10-11).
  const std::size_t ns = used.size();
  std::vector<std::vector<Eigen::Vector3d>> centroids(ns);
  std::vector<Vector6d> first_pose(ns);  // central: pose of the first capture
  double s_dd = 0;
  Eigen::Vector3d s_dc = Eigen::Vector3d::Zero();
  for (std::size_t s = 0; s < ns; ++s) {
    const PreparedSeries& p = used[s];
    // Zero motion: the mean image displacement between the two most distant readings.
    const auto [lo, hi] = std::minmax_element(
        p.captures.begin(), p.captures.end(),
        [](const PreparedCapture& a, const PreparedCapture& b) { return a.reading_mm < b.reading_mm; });
    double motion_px = 0;
    for (std::size_t k = 0; k < np; ++k)
      motion_px += (hi->detection.image_points_px[k] - lo->detection.image_points_px[k]).norm();
    motion_px /= static_cast<double>(np);
    if (motion_px < options.min_image_motion_px)
      throw NumericalError(
          p.label + ": zero motion observed: the target image moved by " +
          format_number(motion_px, 3) + " px on average between stage readings " +
          format_number(lo->reading_mm) + " mm (" + lo->detection.image_name + ") and " +
          format_number(hi->reading_mm) + " mm (" + hi->detection.image_name +
          "), less than min_image_motion_px = " + format_number(options.min_image_motion_px) +
          "; check that the stage moved and that the readings belong to the images");
    double d_mean = 0;
    Eigen::Vector3d c_mean = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < p.captures.size(); ++i) {
      const PreparedCapture& c = p.captures[i];
      Vector6d pose = Vector6d::Zero();
      if (!telecentric) pose = central_capture_pose(camera, object, c);
      if (i == 0) first_pose[s] = pose;
      centroids[s].push_back(capture_centroid(camera, object, c, telecentric ? nullptr : &pose));
      d_mean += c.reading_mm;
      c_mean += centroids[s].back();
    }
    d_mean /= static_cast<double>(p.captures.size());
    c_mean /= static_cast<double>(p.captures.size());
    for (std::size_t i = 0; i < p.captures.size(); ++i) {
      const double dd = p.captures[i].reading_mm - d_mean;
      s_dd += dd * dd;
      s_dc += dd * (centroids[s][i] - c_mean);
    }
  }
  const Eigen::Vector3d slope = s_dc / s_dd;
  result.summary.initial_displacement_per_mm = slope;
  DirectionMap map;
  map.telecentric = telecentric;
  Eigen::Vector2d theta0 = Eigen::Vector2d::Zero();
  if (telecentric) {
    theta0 = slope.head<2>();
  } else {
    if (!(slope.norm() > 0))
      throw NumericalError("stage direction: the target points did not move between readings");
    map.n0 = slope.normalized();
    map.e0 = stage_tangent_basis(map.n0);
  }
  const Eigen::Vector3d n_initial = map(theta0, nullptr);

  // Base poses (reading 0): the first capture's rotation, the translation that puts the mean
  // centroid (moved back by d·n) where the target's centroid maps.
  Eigen::Vector3d object_centroid = Eigen::Vector3d::Zero();
  for (const auto& x : object) object_centroid += x;
  object_centroid /= static_cast<double>(np);
  std::vector<double> storage(static_cast<std::size_t>(nc) + 6 * ns + 2);
  double* const cam_block = storage.data();
  const auto pose_block = [&](std::size_t s) { return storage.data() + nc + 6 * s; };
  double* const theta_block = storage.data() + nc + 6 * ns;
  Eigen::Map<Eigen::VectorXd>(cam_block, nc) = camera.params;
  theta_block[0] = theta0.x();
  theta_block[1] = theta0.y();
  TelecentricCalibrationOptions closed_form_options;
  closed_form_options.min_views = 1;
  for (std::size_t s = 0; s < ns; ++s) {
    const PreparedSeries& p = used[s];
    Eigen::Vector3d rotation_vector;
    if (telecentric) {
      const TelecentricClosedForm cf =
          telecentric_closed_form(target, {p.captures.front().detection}, closed_form_options);
      rotation_vector = cf.views.front().cam_from_target.angle_axis;
    } else {
      rotation_vector = first_pose[s].head<3>();
    }
    Eigen::Vector3d moved_back = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < p.captures.size(); ++i)
      moved_back += centroids[s][i] - p.captures[i].reading_mm * n_initial;
    moved_back /= static_cast<double>(p.captures.size());
    Eigen::Vector3d t = moved_back - angle_axis_to_rotation(rotation_vector) * object_centroid;
    if (telecentric) t.z() = 0;  // calib/telecentric.h convention: tz held at 0
    Vector6d pose;
    pose << rotation_vector, t;
    Eigen::Map<Vector6d>(pose_block(s)) = pose;
  }

  // ---- Step 2: all captures at once (eq 12), camera fixed.
  ceres::Problem problem;
  struct Block {
    StageReprojectionCost* cost;
    std::size_t series;
    std::size_t point;  // index into `object`
    double sigma_px;
  };
  std::vector<Block> blocks;
  for (std::size_t s = 0; s < ns; ++s) {
    for (const PreparedCapture& c : used[s].captures) {
      for (std::size_t k = 0; k < np; ++k) {
        auto* cost = new StageReprojectionCost(camera.model, camera.width, camera.height,
                                               object[k], c.detection.image_points_px[k],
                                               c.detection.sigma_px, c.reading_mm, map);
        problem.AddResidualBlock(cost, nullptr, cam_block, pose_block(s), theta_block);
        blocks.push_back({cost, s, k, c.detection.sigma_px});
      }
    }
    if (telecentric) problem.SetManifold(pose_block(s), new ceres::SubsetManifold(6, {5}));
  }
  problem.SetParameterBlockConstant(cam_block);

  // Squared pixel residuals per series at the current parameters.
  const auto series_sq_px = [&]() {
    std::vector<double> sq(ns, 0.0);
    for (const Block& b : blocks) {
      const double* params[3] = {cam_block, pose_block(b.series), theta_block};
      double r[2];
      if (!b.cost->Evaluate(params, r, nullptr))
        throw NumericalError(used[b.series].label +
                             ": a target point does not project with the camera at the "
                             "current estimate (behind the camera or outside the model's "
                             "valid region)");
      sq[b.series] += (r[0] * r[0] + r[1] * r[1]) * b.sigma_px * b.sigma_px;
    }
    return sq;
  };
  const int num_points = static_cast<int>(blocks.size());
  {
    const auto sq = series_sq_px();
    double total = 0;
    for (double x : sq) total += x;
    result.summary.initial_rms_px = std::sqrt(total / num_points);
  }

  const ceres::Solver::Options solver_options = calib_detail::lm_options(
      ceres::DENSE_QR, options.max_iterations, options.function_tolerance,
      options.gradient_tolerance, options.parameter_tolerance);
  ceres::Solver::Summary solver_summary;
  ceres::Solve(solver_options, &problem, &solver_summary);
  StageDirectionSummary& summary = result.summary;
  summary.termination =
      std::string(ceres::TerminationTypeToString(solver_summary.termination_type)) + ": " +
      solver_summary.message;
  summary.iterations = static_cast<int>(solver_summary.iterations.size());
  summary.initial_cost = solver_summary.initial_cost;
  summary.final_cost = solver_summary.final_cost;
  if (solver_summary.termination_type == ceres::NO_CONVERGENCE)
    throw NumericalError("stage direction calibration did not converge in " +
                         std::to_string(options.max_iterations) +
                         " iterations (raise max_iterations): " + solver_summary.message);
  if (solver_summary.termination_type != ceres::CONVERGENCE)
    throw NumericalError("stage direction calibration failed (" + summary.termination + ")");

  // ---- Residual statistics.
  const int pose_free = telecentric ? 5 : 6;
  result.num_points = num_points;
  result.num_residuals = 2 * num_points;
  result.num_free_params = pose_free * static_cast<int>(ns) + 2;
  const int dof = result.num_residuals - result.num_free_params;
  if (dof <= 0)
    throw NumericalError("stage direction calibration has no redundancy: " +
                         std::to_string(result.num_residuals) + " residuals for " +
                         std::to_string(result.num_free_params) + " parameters");
  const auto sq = series_sq_px();
  double total_sq = 0;
  for (std::size_t s = 0; s < ns; ++s) {
    total_sq += sq[s];
    StageSeriesResult out;
    out.name = used[s].name;
    out.cam_from_target_at_zero =
        AngleAxisPose::from_vector(Eigen::Map<const Vector6d>(pose_block(s)));
    for (const auto& c : used[s].captures) out.captures_used.push_back(c.detection.image_name);
    out.num_renumbered = used[s].num_renumbered;
    out.rms_px = std::sqrt(sq[s] / static_cast<double>(used[s].captures.size() * np));
    result.num_captures += static_cast<int>(used[s].captures.size());
    result.series.push_back(std::move(out));
  }
  result.rms_px = std::sqrt(total_sq / num_points);
  result.sigma_px = std::sqrt(total_sq / dof);
  result.variance_factor = 2 * solver_summary.final_cost / dof;

  // ---- Step 3: covariance of θ from the image noise (ceres) and from the camera.
  ceres::Covariance::Options cov_options;
  cov_options.algorithm_type = ceres::DENSE_SVD;
  cov_options.null_space_rank = 0;  // a rank-deficient problem is an error, not truncated
  cov_options.num_threads = 1;
  ceres::Covariance covariance(cov_options);
  const std::vector<std::pair<const double*, const double*>> cov_blocks = {
      {theta_block, theta_block}};
  if (!covariance.Compute(cov_blocks, &problem))
    throw NumericalError(
        "stage direction calibration: the covariance cannot be computed because the normal "
        "matrix is rank-deficient (a base pose or the direction is not observable; for a "
        "telecentric camera a nearly fronto-parallel target hides its tilt: tilt it by 10° or "
        "more)");
  Eigen::Matrix<double, 2, 2, Eigen::RowMajor> c_theta;
  covariance.GetCovarianceBlock(theta_block, theta_block, c_theta.data());
  const Eigen::Matrix2d cov_theta_images = result.variance_factor * Eigen::Matrix2d(c_theta);

  // Weighted Jacobians at the solution: Jₓ of the free parameters, J_c of the camera and J_s
  // of the relative pitch s (the target points scale as (1 + s)·X_k, so ∂r/∂s = ∂r/∂t · R·X_k
  // with p = R X + t). By the implicit-function theorem on Jₓᵀr = 0 the solution moves by
  // dx/dq = −(JₓᵀJₓ)⁻¹JₓᵀJ_q; θ is its last two rows.
  const int nx = result.num_free_params;
  const bool with_camera = options.include_camera_covariance;
  Eigen::MatrixXd jx = Eigen::MatrixXd::Zero(result.num_residuals, nx);
  Eigen::MatrixXd jc(result.num_residuals, with_camera ? nc : 0);
  Eigen::VectorXd js(result.num_residuals);
  {
    Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor> j_cam(2, nc);
    Eigen::Matrix<double, 2, 6, Eigen::RowMajor> j_pose;
    Eigen::Matrix<double, 2, 2, Eigen::RowMajor> j_theta;
    std::vector<Eigen::Matrix3d> rotation(ns);
    for (std::size_t s = 0; s < ns; ++s)
      rotation[s] = angle_axis_to_rotation(Eigen::Map<const Eigen::Vector3d>(pose_block(s)));
    for (std::size_t b = 0; b < blocks.size(); ++b) {
      const double* params[3] = {cam_block, pose_block(blocks[b].series), theta_block};
      double r[2];
      double* jac[3] = {j_cam.data(), j_pose.data(), j_theta.data()};
      if (!blocks[b].cost->Evaluate(params, r, jac))
        throw NumericalError("stage direction calibration: a target point does not project at "
                             "the solution");
      const int row = 2 * static_cast<int>(b);
      const int col = pose_free * static_cast<int>(blocks[b].series);
      jx.block(row, col, 2, pose_free) = j_pose.leftCols(pose_free);
      jx.block(row, nx - 2, 2, 2) = j_theta;
      if (with_camera) jc.block(row, 0, 2, nc) = j_cam;
      js.segment<2>(row) =
          j_pose.rightCols<3>() * (rotation[blocks[b].series] * object[blocks[b].point]);
    }
  }
  const auto jx_qr = jx.colPivHouseholderQr();
  // Direct effect of the pitch (camera held): the central base poses scale with the target.
  const Eigen::Vector2d dtheta_ds_direct = (-jx_qr.solve(js)).tail<2>();
  Eigen::Vector2d dtheta_ds = dtheta_ds_direct;
  Eigen::MatrixXd dtheta_dc = Eigen::MatrixXd::Zero(2, nc);
  // The camera calibration's covariance includes the rank-one pitch term (u_p/p)² g gᵀ of the
  // same target (camera_refinement.h; zero for central cameras): that part is moved into the
  // pitch term below, fully correlated with the direct effect, instead of being added twice
  // as if independent. A different target on the stage: the two pitches are independent.
  const double rel_u_pitch = target.pitch_mm > 0 ? target.u_pitch_mm / target.pitch_mm : 0.0;
  Eigen::Matrix2d cov_theta_camera = Eigen::Matrix2d::Zero();
  if (with_camera) {
    dtheta_dc = (-jx_qr.solve(jc)).bottomRows(2);
    Eigen::MatrixXd cov_cam = calibration.camera_covariance;
    const bool same_target = calibration.target.id == target.id &&
                             calibration.target.pitch_mm == target.pitch_mm;
    if (same_target && rel_u_pitch > 0) {
      const Eigen::VectorXd g_cam = calib_detail::pitch_gradient_camera(camera);
      cov_cam -= (rel_u_pitch * rel_u_pitch) * g_cam * g_cam.transpose();
      dtheta_ds += dtheta_dc * g_cam;
    }
    cov_theta_camera = dtheta_dc * cov_cam * dtheta_dc.transpose();
  }
  const Eigen::Matrix2d cov_theta_pitch =
      (rel_u_pitch * rel_u_pitch) * dtheta_ds * dtheta_ds.transpose();

  // ---- The direction and its covariance.
  const Eigen::Vector2d theta = Eigen::Map<const Eigen::Vector2d>(theta_block);
  Eigen::Vector3d n;
  Eigen::Matrix3d cov_images, cov_camera, cov_pitch, cov_other = Eigen::Matrix3d::Zero();
  if (!telecentric) {
    Matrix32 dn;
    n = map(theta, &dn);
    cov_images = dn * cov_theta_images * dn.transpose();
    cov_camera = dn * cov_theta_camera * dn.transpose();
    cov_pitch = dn * cov_theta_pitch * dn.transpose();
    result.direction_camera_jacobian = dn * dtheta_dc;
    result.direction_pitch_jacobian = dn * dtheta_ds_direct;
    result.depth_source = "images";
  } else {
    const double a = theta.x(), b = theta.y();
    if (options.telecentric_depth == TelecentricDepth::kUnitNorm) {
      const double q = 1 - a * a - b * b;
      if (!(q > 0))
        throw NumericalError(
            "stage direction calibration: the in-image motion per mm of reading, |(a, b)| = " +
            format_number(std::sqrt(a * a + b * b)) +
            ", is not below 1, so |n_d| = 1 cannot hold: the stage scale (readings) or the "
            "magnification of the camera calibration is wrong");
      const double nz = options.depth_sign * std::sqrt(q);
      n = Eigen::Vector3d(a, b, nz);
      Matrix32 dn;
      dn << 1, 0, 0, 1, -a / nz, -b / nz;
      cov_images = dn * cov_theta_images * dn.transpose();
      cov_camera = dn * cov_theta_camera * dn.transpose();
      cov_pitch = dn * cov_theta_pitch * dn.transpose();
      result.direction_camera_jacobian = dn * dtheta_dc;
      result.direction_pitch_jacobian = dn * dtheta_ds_direct;
      if (std::abs(nz) < 0.1)
        warnings.push_back("the stage moves nearly in the image plane (|n_z| = " +
                           format_number(std::abs(nz), 3) +
                           "): n_z from the unit norm is poorly determined (see its sigma)");
      result.depth_source = "unit_norm";
    } else {
      const Eigen::Vector3d v(a, b, options.external_nz);
      const double norm = v.norm();
      n = v / norm;
      const Eigen::Matrix3d dn = (Eigen::Matrix3d::Identity() - n * n.transpose()) / norm;
      Eigen::Matrix3d v_images = Eigen::Matrix3d::Zero(), v_camera = Eigen::Matrix3d::Zero(),
                      v_pitch = Eigen::Matrix3d::Zero(), v_external = Eigen::Matrix3d::Zero();
      v_images.topLeftCorner<2, 2>() = cov_theta_images;
      v_camera.topLeftCorner<2, 2>() = cov_theta_camera;
      v_pitch.topLeftCorner<2, 2>() = cov_theta_pitch;
      v_external(2, 2) = options.external_nz_sigma * options.external_nz_sigma;
      cov_images = dn * v_images * dn.transpose();
      cov_camera = dn * v_camera * dn.transpose();
      cov_pitch = dn * v_pitch * dn.transpose();
      cov_other = dn * v_external * dn.transpose();
      result.direction_camera_jacobian = dn.leftCols<2>() * dtheta_dc;
      result.direction_pitch_jacobian = dn.leftCols<2>() * dtheta_ds_direct;
      summary.implied_scale = norm;
      result.depth_source = "external";
    }
  }
  result.direction_in_cam = n;
  result.direction_covariance = cov_images + cov_camera + cov_pitch + cov_other;
  result.tangent_basis = stage_tangent_basis(n);
  const Matrix32& e = result.tangent_basis;
  result.tangent_covariance = e.transpose() * result.direction_covariance * e;
  result.tangent_covariance_images = e.transpose() * cov_images * e;
  result.tangent_covariance_camera = e.transpose() * cov_camera * e;
  result.tangent_covariance_pitch = e.transpose() * cov_pitch * e;
  return result;
}

// ---- B. Gauge edges.

void GaugeEdgeOptions::validate(const std::string& where) const {
  require(along_edge_sign == 1 || along_edge_sign == -1, where + ": along_edge_sign",
          "must be +1 or -1, got " + std::to_string(along_edge_sign));
  require(std::isfinite(parallel_tolerance_rad) && parallel_tolerance_rad >= 0,
          where + ": parallel_tolerance_rad",
          "must be finite and >= 0, got " + format_number(parallel_tolerance_rad));
  require(max_iterations >= 1, where + ": max_iterations",
          "must be >= 1, got " + std::to_string(max_iterations));
  require(std::isfinite(step_tolerance) && step_tolerance > 0, where + ": step_tolerance",
          "must be finite and > 0, got " + format_number(step_tolerance));
}

GaugeEdgeResult stage_direction_from_gauge_edges(const std::vector<GaugeEdge>& edges,
                                                 const GaugeEdgeOptions& options) {
  options.validate("gauge edge options");
  if (edges.empty()) throw InputError("gauge edges: no edges given");
  struct Prepared {
    Matrix32 basis;  // B_k ⊥ e_k
    std::vector<Eigen::Vector2d> y;
    std::vector<double> d;
    std::vector<Eigen::Matrix2d> whiten;  // L⁻¹ with B_kᵀ Σ_i B_k = L Lᵀ: whitened r = L⁻¹ r
  };
  std::vector<Prepared> prepared;
  int num_points = 0;
  for (std::size_t k = 0; k < edges.size(); ++k) {
    const GaugeEdge& edge = edges[k];
    const std::string label =
        edge.name.empty() ? "gauge edge " + std::to_string(k) : "gauge edge '" + edge.name + "'";
    const Eigen::Vector3d& e = edge.direction_in_scan;
    if (!e.allFinite() || std::abs(e.norm() - 1) > 1e-6)
      throw InputError(label + ": direction_in_scan must be a finite unit vector, |e| = " +
                       format_number(e.norm()));
    Prepared p;
    p.basis = stage_tangent_basis(e);
    std::set<double> readings;
    for (std::size_t i = 0; i < edge.points.size(); ++i) {
      const GaugeEdgePoint& pt = edge.points[i];
      const std::string where = label + " point " + std::to_string(i);
      if (!std::isfinite(pt.stage_reading_mm)) throw InputError(where + ": reading not finite");
      if (!pt.p_in_cam.allFinite()) throw InputError(where + ": p_in_cam not finite");
      if (!pt.covariance.allFinite() ||
          (pt.covariance - pt.covariance.transpose()).cwiseAbs().maxCoeff() >
              1e-9 * pt.covariance.cwiseAbs().maxCoeff())
        throw InputError(where + ": covariance must be finite and symmetric");
      const Eigen::Matrix2d c2 = p.basis.transpose() * pt.covariance * p.basis;
      Eigen::LLT<Eigen::Matrix2d> llt(c2);
      if (llt.info() != Eigen::Success || !(c2.determinant() > 0))
        throw InputError(where + ": covariance is not positive definite across the edge");
      // r̃ = L⁻¹ r with C = L Lᵀ has identity covariance.
      p.whiten.push_back(llt.matrixL().solve(Eigen::Matrix2d::Identity()));
      p.y.push_back(p.basis.transpose() * pt.p_in_cam);
      p.d.push_back(pt.stage_reading_mm);
      readings.insert(pt.stage_reading_mm);
    }
    if (readings.size() < 2)
      throw InputError(label + ": needs points at 2 or more distinct stage readings, has " +
                       std::to_string(readings.size()));
    num_points += static_cast<int>(p.y.size());
    prepared.push_back(std::move(p));
  }
  const std::size_t ne = edges.size();
  const Eigen::Vector3d e0 = edges.front().direction_in_scan.normalized();
  bool parallel = true;
  for (const GaugeEdge& edge : edges)
    if (std::abs(edge.direction_in_scan.normalized().dot(e0)) <
        std::cos(options.parallel_tolerance_rad))
      parallel = false;
  const int num_params = 2 + 2 * static_cast<int>(ne);
  const int num_residuals = 2 * num_points;
  if (num_residuals - num_params <= 0)
    throw NumericalError("gauge edges: no redundancy: " + std::to_string(num_residuals) +
                         " residuals for " + std::to_string(num_params) + " parameters");

  // Initial value, linear: y_i = c_k + d_i B_kᵀ n with n free (3) or, for parallel edges,
  // n ≈ B_0 u (u ∈ R², the along-edge part from the unit norm afterwards).
  const int nn = parallel ? 2 : 3;
  Eigen::Vector3d n;
  Eigen::VectorXd c;  // offsets c_k, 2 per edge
  {
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(num_residuals, nn + 2 * static_cast<int>(ne));
    Eigen::VectorXd rhs(num_residuals);
    const Matrix32 b0 = stage_tangent_basis(e0);
    int row = 0;
    for (std::size_t k = 0; k < ne; ++k) {
      const Prepared& p = prepared[k];
      const Eigen::MatrixXd n_map =
          parallel ? Eigen::MatrixXd(p.basis.transpose() * b0) : Eigen::MatrixXd(p.basis.transpose());
      for (std::size_t i = 0; i < p.y.size(); ++i, row += 2) {
        a.block(row, 0, 2, nn) = p.whiten[i] * p.d[i] * n_map;
        a.block(row, nn + 2 * static_cast<int>(k), 2, 2) = p.whiten[i];
        rhs.segment<2>(row) = p.whiten[i] * p.y[i];
      }
    }
    const Eigen::VectorXd x = a.colPivHouseholderQr().solve(rhs);
    if (parallel) {
      const Eigen::Vector2d u = x.head<2>();
      if (!(u.norm() < 1))
        throw NumericalError(
            "gauge edges: the motion across the (parallel) edges per mm of reading is " +
            format_number(u.norm()) +
            " >= 1, so the along-edge component cannot follow from |n_d| = 1: the readings or "
            "the reconstruction scale are wrong");
      n = b0 * u + options.along_edge_sign * std::sqrt(1 - u.squaredNorm()) * e0;
    } else {
      if (!(x.head<3>().norm() > 0)) throw NumericalError("gauge edges: no motion observed");
      n = x.head<3>().normalized();
    }
    c = x.tail(2 * static_cast<int>(ne));
  }

  // Gauss-Newton on the sphere: n ← normalize(n + E δ), E the tangent basis at n.
  double step = 0;
  int iteration = 0;
  Eigen::MatrixXd normal;
  for (; iteration < options.max_iterations; ++iteration) {
    const Matrix32 e = stage_tangent_basis(n);
    Eigen::MatrixXd j = Eigen::MatrixXd::Zero(num_residuals, num_params);
    Eigen::VectorXd r(num_residuals);
    int row = 0;
    for (std::size_t k = 0; k < ne; ++k) {
      const Prepared& p = prepared[k];
      for (std::size_t i = 0; i < p.y.size(); ++i, row += 2) {
        const Eigen::Vector2d res =
            p.y[i] - c.segment<2>(2 * k) - p.d[i] * (p.basis.transpose() * n);
        r.segment<2>(row) = p.whiten[i] * res;
        j.block(row, 0, 2, 2) = -p.whiten[i] * p.d[i] * (p.basis.transpose() * e);
        j.block(row, 2 + 2 * static_cast<int>(k), 2, 2) = -p.whiten[i];
      }
    }
    normal = j.transpose() * j;
    const Eigen::VectorXd delta = normal.ldlt().solve(-j.transpose() * r);
    if (!delta.allFinite())
      throw NumericalError("gauge edges: the normal matrix is singular (the motion is along "
                           "every edge, or the readings do not vary)");
    n = (n + e * delta.head<2>()).normalized();
    c += delta.tail(2 * static_cast<int>(ne));
    step = delta.head<2>().norm();
    if (step < options.step_tolerance) {
      ++iteration;
      break;
    }
  }
  if (!(step < options.step_tolerance))
    throw NumericalError("gauge edges: Gauss-Newton did not converge in " +
                         std::to_string(options.max_iterations) + " iterations (last step " +
                         format_number(step) + " rad; raise max_iterations)");

  // Residuals and covariance at the solution, in the tangent basis at the final n.
  GaugeEdgeResult result;
  const Matrix32 e = stage_tangent_basis(n);
  Eigen::MatrixXd j = Eigen::MatrixXd::Zero(num_residuals, num_params);
  double chi2 = 0, sum_sq_mm = 0;
  int row = 0;
  for (std::size_t k = 0; k < ne; ++k) {
    const Prepared& p = prepared[k];
    for (std::size_t i = 0; i < p.y.size(); ++i, row += 2) {
      const Eigen::Vector2d res =
          p.y[i] - c.segment<2>(2 * k) - p.d[i] * (p.basis.transpose() * n);
      chi2 += (p.whiten[i] * res).squaredNorm();
      sum_sq_mm += res.squaredNorm();
      j.block(row, 0, 2, 2) = -p.whiten[i] * p.d[i] * (p.basis.transpose() * e);
      j.block(row, 2 + 2 * static_cast<int>(k), 2, 2) = -p.whiten[i];
    }
  }
  const Eigen::MatrixXd cov_all =
      (j.transpose() * j).ldlt().solve(Eigen::MatrixXd::Identity(num_params, num_params));
  result.variance_factor = chi2 / (num_residuals - num_params);
  Eigen::Matrix2d cov_t = cov_all.topLeftCorner<2, 2>();
  if (options.scale_by_variance_factor) cov_t *= result.variance_factor;
  result.direction_in_cam = n;
  result.tangent_basis = e;
  result.tangent_covariance = cov_t;
  result.direction_covariance = e * cov_t * e.transpose();
  result.along_edge_from_unit_norm = parallel;
  result.rms_mm = std::sqrt(sum_sq_mm / num_points);
  result.num_points = num_points;
  result.num_edges = static_cast<int>(ne);
  result.iterations = iteration;
  return result;
}

// ---- JSON.

Json to_json(const StageDirectionOptions& o) {
  return Json{{"telecentric_depth", to_string(o.telecentric_depth)},
              {"depth_sign", o.depth_sign},
              {"external_nz", o.external_nz},
              {"external_nz_sigma", o.external_nz_sigma},
              {"include_camera_covariance", o.include_camera_covariance},
              {"min_image_motion_px", o.min_image_motion_px},
              {"max_iterations", o.max_iterations},
              {"function_tolerance", o.function_tolerance},
              {"gradient_tolerance", o.gradient_tolerance},
              {"parameter_tolerance", o.parameter_tolerance}};
}

Json to_json(const StageDirectionResult& r) {
  Json series = Json::array();
  for (const StageSeriesResult& s : r.series)
    series.push_back({{"name", s.name},
                      {"captures", s.captures_used},
                      {"num_renumbered", s.num_renumbered},
                      {"rms_px", s.rms_px},
                      {"cam_from_target_at_zero",
                       {{"angle_axis", to_json(s.cam_from_target_at_zero.angle_axis)},
                        {"translation_mm", to_json(s.cam_from_target_at_zero.translation_mm)}}}});
  return Json{{"schema", "tracemet.stage_direction/1"},
              {"direction", to_json(r.direction_in_cam)},
              {"direction_covariance", matrix_to_json(r.direction_covariance)},
              {"direction_sigma", to_json(r.direction_sigma())},
              {"tangent_basis", matrix_to_json(r.tangent_basis)},
              {"tangent_covariance", matrix_to_json(r.tangent_covariance)},
              {"tangent_covariance_images", matrix_to_json(r.tangent_covariance_images)},
              {"tangent_covariance_camera", matrix_to_json(r.tangent_covariance_camera)},
              {"tangent_covariance_pitch", matrix_to_json(r.tangent_covariance_pitch)},
              {"depth_source", r.depth_source},
              {"rms_px", r.rms_px},
              {"sigma_px", r.sigma_px},
              {"variance_factor", r.variance_factor},
              {"num_captures", r.num_captures},
              {"num_points", r.num_points},
              {"num_free_params", r.num_free_params},
              {"series", series},
              {"options", to_json(r.options)},
              {"summary",
               {{"termination", r.summary.termination},
                {"iterations", r.summary.iterations},
                {"initial_cost", r.summary.initial_cost},
                {"final_cost", r.summary.final_cost},
                {"initial_rms_px", r.summary.initial_rms_px},
                {"initial_displacement_per_mm", to_json(r.summary.initial_displacement_per_mm)},
                {"implied_scale", r.summary.implied_scale},
                {"warnings", r.summary.warnings}}}};
}

}  // namespace tracemet
