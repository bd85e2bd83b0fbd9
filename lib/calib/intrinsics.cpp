#include "calib/intrinsics.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cfloat>
#include <chrono>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "calib/camera_refinement.h"
#include "calib/tilt_start.h"
#include "core/error.h"
#include "core/utc_time.h"
#include "core/sha256.h"

namespace tracemet {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Indices in the camera.h storage order of the central models.
constexpr int kFx = 0, kFy = 1, kCx = 2, kCy = 3, kK1 = 4, kK2 = 5, kP1 = 6, kP2 = 7, kK3 = 8,
              kTauX = 9, kTauY = 10;

using calib_detail::format_number;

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
  c[kP1] = c[kP2] = !o.tangential_estimated();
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

}  // namespace

void CentralCalibrationOptions::validate(const std::string& where) const {
  require(model == CameraModel::kPinhole || model == CameraModel::kScheimpflug, where,
          "model must be pinhole or scheimpflug for the central calibration, got " +
              to_string(model) + " (calibrate telecentric cameras with calibrate_telecentric)");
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

bool CentralCalibrationOptions::tangential_estimated() const {
  if (estimate_tangential) return *estimate_tangential;
  return !(model == CameraModel::kScheimpflug && !fix_tilt);
}

Eigen::VectorXd CameraCalibrationResult::camera_sigma() const {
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
  for (const TargetDetection* d :
       calib_detail::usable_views(target, detections, options.min_views, &result.summary.warnings))
    views.push_back({d, Vector6d::Zero()});
  const int width = views.front().detection->image_width;
  const int height = views.front().detection->image_height;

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
  // A free tilt is measured by the pinhole fit's tangential terms (calib/tilt_start.h), so
  // OpenCV estimates them then; and the tilted camera's principal point is not the pinhole's,
  // so a fixed one is imposed after the conversion.
  const bool tilted = options.model == CameraModel::kScheimpflug;
  const bool tilt_free = tilted && !options.fix_tilt;
  int flags = 0;
  if (!options.estimate_k1) flags |= cv::CALIB_FIX_K1;
  if (!options.estimate_k2) flags |= cv::CALIB_FIX_K2;
  if (!options.estimate_k3) flags |= cv::CALIB_FIX_K3;
  if (!options.tangential_estimated() && !tilt_free) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  if (options.fix_principal_point && !tilted) flags |= cv::CALIB_FIX_PRINCIPAL_POINT;
  cv::Mat k_cv, dist_cv;
  std::vector<cv::Mat> rvecs, tvecs;
  try {
    result.summary.initial_rms_px = cv::calibrateCamera(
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
  Eigen::VectorXd pinhole = Eigen::VectorXd::Zero(num_params(CameraModel::kPinhole));
  pinhole[kFx] = k_cv.at<double>(0, 0);
  pinhole[kFy] = k_cv.at<double>(1, 1);
  pinhole[kCx] = k_cv.at<double>(0, 2);
  pinhole[kCy] = k_cv.at<double>(1, 2);
  for (int i = 0; i < 5 && i < dist_cv.cols * dist_cv.rows; ++i)
    pinhole[kK1 + i] = dist_cv.at<double>(i);
  if (!pinhole.allFinite() || !(pinhole[kFx] > 0) || !(pinhole[kFy] > 0))
    throw NumericalError(
        "initial calibration (cv::calibrateCamera) gave an invalid camera "
        "(non-finite or non-positive focal length)");
  const auto fix_centre = [&](Eigen::VectorXd* c) {
    if (!options.fix_principal_point) return;
    (*c)[kCx] = (width - 1) * 0.5;
    (*c)[kCy] = (height - 1) * 0.5;
  };
  Eigen::VectorXd cam = pinhole;
  fix_centre(&cam);
  std::vector<const TargetDetection*> used;
  std::vector<Vector6d> initial_poses;
  for (const UsedView& v : views) {
    used.push_back(v.detection);
    initial_poses.push_back(v.pose);
  }
  if (tilted) {
    // The tilted camera equivalent to the pinhole fit, for each candidate tilt; the one that
    // reprojects better is the start (intrinsics.h step 3).
    std::vector<Eigen::Vector2d> taus = {{options.initial_tau_x, options.initial_tau_y}};
    if (tilt_free) {
      if (const auto t = calib_detail::tilt_from_decentering(pinhole)) taus.push_back(*t);
    }
    const std::vector<Vector6d> pinhole_poses = initial_poses;
    double best_rms = 0;
    bool have_start = false;
    for (const Eigen::Vector2d& tau : taus) {
      calib_detail::TiltedStart start = calib_detail::tilted_equivalent(
          pinhole, pinhole_poses, tau.x(), tau.y(), options.tangential_estimated());
      fix_centre(&start.camera);
      Camera candidate;
      candidate.model = options.model;
      candidate.width = width;
      candidate.height = height;
      candidate.params = start.camera;
      double rms = 0;
      try {
        rms = calib_detail::rms_reprojection_px(candidate, object, used, start.poses);
      } catch (const NumericalError&) {
        continue;  // a point does not project from this start: try the other
      }
      if (have_start && !(rms < best_rms)) continue;
      have_start = true;
      best_rms = rms;
      cam = start.camera;
      initial_poses = start.poses;
    }
    if (!have_start)
      throw NumericalError(
          "initial calibration: no starting tilt projects every target point (tried the "
          "pinhole fit converted with initial_tau_x/y" +
          std::string(taus.size() > 1 ? " and with the tilt of its decentred distortion" : "") +
          ")");
  }

  // ---- 3. Ceres refinement and 4. covariance (calib/camera_refinement.h).
  calib_detail::RefinementSetup setup;
  setup.model = options.model;
  setup.width = width;
  setup.height = height;
  setup.initial_camera = cam;
  setup.camera_constant = constant_params(options);
  setup.max_iterations = options.max_iterations;
  setup.function_tolerance = options.function_tolerance;
  setup.gradient_tolerance = options.gradient_tolerance;
  setup.parameter_tolerance = options.parameter_tolerance;
  setup.rank_deficiency_hint =
      "e.g. the Scheimpflug tilt without lens distortion, or together with the tangential "
      "terms: set fix_tilt (with the design tilt) or estimate_tangential = false, or add views "
      "at other distances and angles";
  calib_detail::refine_camera_and_poses(setup, object, used, initial_poses, &result);
  // LM decreases the cost monotonically from the OpenCV solution, so only the float
  // conversion of OpenCV's inputs can make it "worse"; anything more is worth a warning.
  if (options.model == CameraModel::kPinhole &&
      result.rms_px > result.summary.initial_rms_px * (1 + 1e-6) + 1e-9)
    result.summary.warnings.push_back("refined RMS " + format_number(result.rms_px) +
                                      " px is worse than OpenCV's " +
                                      format_number(result.summary.initial_rms_px) + " px");

  // Pitch uncertainty: a common scale of target and translations leaves the images unchanged,
  // so it enters only the translations (file comment).
  calib_detail::add_pitch_covariance(target.u_pitch_mm / target.pitch_mm, &result);
  result.summary.solve_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return result;
}

Json to_json(const CentralCalibrationOptions& o) {
  return Json{{"model", to_string(o.model)},
              {"estimate_k1", o.estimate_k1},
              {"estimate_k2", o.estimate_k2},
              {"estimate_k3", o.estimate_k3},
              {"estimate_tangential", o.tangential_estimated()},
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

Json to_json(const CameraCalibrationResult& r, const Json& options, const Json& extra_members) {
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
                     {"pose_covariance", matrix_to_json(v.pose_covariance)}});
  }
  Json target{{"id", r.target.id},
              {"type", to_string(r.target.type)},
              {"rows", r.target.rows},
              {"cols", r.target.cols},
              {"pitch_mm", r.target.pitch_mm},
              {"u_pitch_mm", r.target.u_pitch_mm},
              {"certificate_number", r.target.certificate_number}};
  Json summary{{"termination", r.summary.termination},       {"iterations", r.summary.iterations},
               {"initial_cost", r.summary.initial_cost},     {"final_cost", r.summary.final_cost},
               {"initial_rms_px", r.summary.initial_rms_px}, {"warnings", r.summary.warnings}};
  Json j{{"schema", "tracemet.camera_calibration/1"},
         {"camera", to_json(r.camera)},
         {"param_names", names},
         {"camera_covariance", matrix_to_json(r.camera_covariance)},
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
         {"options", options},
         {"summary", summary}};
  for (auto it = extra_members.begin(); it != extra_members.end(); ++it) {
    if (j.contains(it.key()))
      throw Error("internal: calibration JSON member '" + it.key() + "' given twice");
    j[it.key()] = it.value();
  }
  // The id identifies the calibration by its content: the same inputs and software give the
  // same id whenever they ran (date and solve time are left out).
  j["id"] = sha256_hex(dump_json(j)).substr(0, 16);
  j["date_utc"] = r.date_utc;
  return j;
}

Json to_json(const CentralCalibrationResult& r) { return to_json(r, to_json(r.options)); }

}  // namespace tracemet
