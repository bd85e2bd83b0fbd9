#include "calib/laser_plane.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/camera_refinement.h"
#include "calib/pose.h"
#include "calib/telecentric.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/sha256.h"

namespace tracemet {
namespace {

using calib_detail::format_number;

constexpr double kPi = 3.14159265358979323846;
// Residuals below this are never outliers (rounding of exact data), mm.
constexpr double kOutlierFloorMm = 1e-6;
// |n_t · ray direction| below this: the ray grazes the target plane (> 89.9°).
constexpr double kMinRayCos = 1e-3;
// A telecentric view's candidate lines closer than this to each other are "along the tilt axis".
constexpr double kBranchAmbiguityFloorRad = 2e-3;
constexpr double kBranchAmbiguityFactor = 5.0;

const Eigen::Matrix3d kMirror = Eigen::Vector3d(1, 1, -1).asDiagonal();

// One laser view while it is processed.
struct ViewWork {
  const LaserStripeView* in = nullptr;
  std::string note;  // appended to the "skipped" warning (stripe summary of the images path)
  int cal = -1;      // index into calibration.views
  int group = -1;    // index of its distinct pose
  std::vector<Eigen::Vector2d> uv;  // sensor px
  std::vector<double> sigma_px;
  std::vector<Eigen::Vector3d> p;  // camera frame, on the calibration's pose (telecentric tz = 0)
  std::vector<char> used;
  LaserPlaneViewResult out;
};

// A point on the target plane of a pose that images to uv, with the Jacobians of its
// camera-frame position (file comment of laser_plane.h).
struct TargetPlanePoint {
  Eigen::Vector3d p_in_cam;
  Eigen::Vector2d xy_in_target;
};

std::optional<TargetPlanePoint> intersect_target(const Camera& camera, const Vector6d& pose,
                                                 const Eigen::Matrix3d& r,
                                                 const Eigen::Vector2d& uv) {
  const auto ray = back_project(camera, uv);
  if (!ray) return std::nullopt;
  const Eigen::Vector3d n_t = r.col(2);
  const Eigen::Vector3d t = pose.tail<3>();
  const double cos = n_t.dot(ray->direction);
  if (std::abs(cos) < kMinRayCos) return std::nullopt;
  const double s = n_t.dot(t - ray->origin) / cos;
  if (!camera.is_telecentric() && !(s > 0)) return std::nullopt;
  TargetPlanePoint out;
  out.p_in_cam = ray->at(s);
  out.xy_in_target = (r.transpose() * (out.p_in_cam - t)).head<2>();
  if (!out.p_in_cam.allFinite()) return std::nullopt;
  return out;
}

// Row vectors nᵀ ∂P/∂(camera, pose, uv) of the target-plane point X = (x, y, 0) imaging to uv:
// project(c, R X + t) = uv defines X(c, pose, uv); dX = J_X⁻¹ (duv − J_c dc − J_uv_pose dpose),
// P = R X + t. false where the map is singular or a point does not project.
bool normal_jacobians(const Camera& camera, const Vector6d& pose, const Eigen::Matrix3d& r,
                      const Eigen::Vector2d& xy, const Eigen::Vector3d& n,
                      Eigen::RowVectorXd* a_cam, Eigen::Matrix<double, 1, 6>* a_pose,
                      Eigen::Matrix<double, 1, 2>* a_uv,
                      Eigen::Matrix<double, 2, Eigen::Dynamic>* scratch) {
  Eigen::Matrix<double, 3, 6> dp_dpose;
  const Eigen::Vector3d x3(xy.x(), xy.y(), 0.0);
  const Eigen::Vector3d p = transform_point(pose, x3, &dp_dpose);
  Eigen::Matrix<double, 2, 3> duv_dp;
  if (!project(camera, p, &duv_dp, scratch)) return false;
  const Eigen::Matrix<double, 3, 2> rxy = r.leftCols<2>();
  const Eigen::Matrix2d j_x = duv_dp * rxy;
  const double det = j_x.determinant();
  if (!(std::abs(det) > 1e-12 * j_x.squaredNorm())) return false;
  const Eigen::Matrix<double, 3, 2> k = rxy * j_x.inverse();
  const Eigen::Matrix<double, 1, 2> nk = n.transpose() * k;
  *a_uv = nk;
  *a_cam = -nk * (*scratch);
  *a_pose = (n.transpose() - nk * duv_dp) * dp_dpose;
  return true;
}

// Symmetric eigen-decomposition of a scatter matrix (ascending eigenvalues).
Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen_of(const Eigen::Matrix3d& m) {
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(m);
}

double angle_between_lines(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), std::abs(a.dot(b)));
}

// Angle between a direction and a plane of unit normal n, rad.
double angle_to_plane(const Eigen::Vector3d& dir, const Eigen::Vector3d& n) {
  return std::asin(std::min(1.0, std::abs(n.dot(dir.normalized()))));
}

// ---- The fits on the current set of used points. -------------------------------------------

// Points of a group on a branch (+1: the calibration's pose, −1: mirrored), with tz = 0.
struct Group {
  int cal = -1;
  std::vector<int> views;  // indices into the work list
  int branch = 1;
  double tz_mm = 0;
};

Eigen::Vector3d branch_point(const Eigen::Vector3d& p, int branch) {
  return branch > 0 ? p : Eigen::Vector3d(kMirror * p);
}

// Mean and scatter of a group's used points on a branch.
void group_moments(const std::vector<ViewWork>& work, const Group& g, int branch,
                   Eigen::Vector3d* mean, Eigen::Matrix3d* scatter, int* count) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int n = 0;
  for (int v : g.views)
    for (std::size_t k = 0; k < work[v].p.size(); ++k)
      if (work[v].used[k]) {
        sum += branch_point(work[v].p[k], branch);
        ++n;
      }
  *count = n;
  *mean = n > 0 ? Eigen::Vector3d(sum / n) : Eigen::Vector3d::Zero();
  Eigen::Matrix3d s = Eigen::Matrix3d::Zero();
  for (int v : g.views)
    for (std::size_t k = 0; k < work[v].p.size(); ++k)
      if (work[v].used[k]) {
        const Eigen::Vector3d q = branch_point(work[v].p[k], branch) - *mean;
        s += q * q.transpose();
      }
  *scatter = s;
}

struct CentralFit {
  Plane plane;
};

CentralFit fit_central(const std::vector<ViewWork>& work, const LaserPlaneOptions& options) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int n = 0;
  for (const ViewWork& w : work)
    for (std::size_t k = 0; k < w.p.size(); ++k)
      if (w.used[k]) {
        sum += w.p[k];
        ++n;
      }
  const Eigen::Vector3d centroid = sum / n;
  Eigen::Matrix3d s = Eigen::Matrix3d::Zero();
  for (const ViewWork& w : work)
    for (std::size_t k = 0; k < w.p.size(); ++k)
      if (w.used[k]) s += (w.p[k] - centroid) * (w.p[k] - centroid).transpose();
  const auto eig = eigen_of(s);
  const Eigen::Vector3d lambda = eig.eigenvalues().cwiseMax(0.0);
  const double ratio = lambda[2] > 0 ? std::sqrt(lambda[1] / lambda[2]) : 0.0;
  if (!(ratio >= options.min_spread_ratio))
    throw NumericalError(
        "laser plane not determined: the " + std::to_string(n) +
        " stripe points of all views lie nearly on one line (spread across it / along it " +
        format_number(ratio, 3) + " < min_spread_ratio " +
        format_number(options.min_spread_ratio, 3) +
        "), so the rotation of the plane about that line is not fixed: take laser images at "
        "target poses of different depth and tilt");
  CentralFit f;
  f.plane.normal = eig.eigenvectors().col(0);
  f.plane.d = -f.plane.normal.dot(centroid);
  return f;
}

struct TelecentricFit {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d closed_form_normal = Eigen::Vector3d::UnitZ();
};

// Principal direction of a group's points on a branch (unit; zero if fewer than 2 points).
Eigen::Vector3d group_direction(const std::vector<ViewWork>& work, const Group& g, int branch) {
  Eigen::Vector3d mean;
  Eigen::Matrix3d s;
  int count = 0;
  group_moments(work, g, branch, &mean, &s, &count);
  if (count < 2) return Eigen::Vector3d::Zero();
  return eigen_of(s).eigenvectors().col(2);
}

// Steps 1-4 of the file comment on the current points; sets every group's branch and tz.
TelecentricFit fit_telecentric(const std::vector<ViewWork>& work, std::vector<Group>* groups,
                               const LaserPlaneOptions& options, bool search_branches) {
  const int m = static_cast<int>(groups->size());
  if (m < 3)
    throw NumericalError(
        "laser plane not determined: a telecentric camera needs laser lines on at least 3 "
        "distinct target poses, got " +
        std::to_string(m) +
        ": it sees no depth, so only the directions of the lines fix the normal, and two lines "
        "span a plane on either mirror branch of the second (calib/telecentric.h)");
  std::vector<std::array<Eigen::Vector3d, 2>> dirs(static_cast<std::size_t>(m));  // [+1, −1]
  for (int i = 0; i < m; ++i) {
    dirs[i][0] = group_direction(work, (*groups)[i], 1);
    dirs[i][1] = kMirror * dirs[i][0];
  }
  const auto best_branch = [&](int i, const Eigen::Vector3d& n, double* cost) {
    const double c0 = std::pow(n.dot(dirs[i][0]), 2), c1 = std::pow(n.dot(dirs[i][1]), 2);
    *cost = std::min(c0, c1);
    return c0 <= c1 ? 1 : -1;
  };
  if (search_branches) {
    // Step 2: every pair of non-parallel lines and relative branch proposes a normal.
    double best_cost = std::numeric_limits<double>::infinity();
    Eigen::Vector3d best_n = Eigen::Vector3d::Zero();
    for (int i = 0; i < m; ++i)
      for (int j = i + 1; j < m; ++j)
        for (int bj = 0; bj < 2; ++bj) {
          const Eigen::Vector3d c = dirs[i][0].cross(dirs[j][bj]);
          if (c.norm() < std::sin(options.min_line_angle_rad)) continue;
          const Eigen::Vector3d n = c.normalized();
          // A sheet containing the viewing direction is refused anyway (min_sheet_tilt_rad); as
          // a candidate it would "explain" parallel lines on opposite branches (l × D·l).
          if (std::abs(n.z()) < std::sin(options.min_sheet_tilt_rad)) continue;
          double cost = 0;
          for (int k = 0; k < m; ++k) {
            double ck = 0;
            (void)best_branch(k, n, &ck);
            cost += ck;
          }
          if (cost < best_cost) {
            best_cost = cost;
            best_n = n;
          }
        }
    if (!std::isfinite(best_cost))
      throw NumericalError(
          "laser plane not determined: all laser lines are nearly parallel (no two lines, on "
          "either mirror branch, span a plane tilted against the viewing direction and make more "
          "than min_line_angle_rad " +
          format_number(options.min_line_angle_rad, 3) +
          " rad): only the line directions fix the normal for a telecentric camera; tilt the "
          "target about other axes between the laser images");
    for (int i = 0; i < m; ++i) {
      double c = 0;
      (*groups)[i].branch = best_branch(i, best_n, &c);
    }
  }
  TelecentricFit fit;
  // Step 3: seed 000 eq 9 on the unit directions of the chosen branches.
  {
    Eigen::Matrix3d s = Eigen::Matrix3d::Zero();
    for (int i = 0; i < m; ++i) {
      const Eigen::Vector3d& l = dirs[i][(*groups)[i].branch > 0 ? 0 : 1];
      s += l * l.transpose();
    }
    fit.closed_form_normal = eigen_of(s).eigenvectors().col(0);
  }
  // Step 4: pooled within-view scatter, branches re-checked until stable.
  for (int iteration = 0; iteration < 10; ++iteration) {
    Eigen::Matrix3d s = Eigen::Matrix3d::Zero();
    for (const Group& g : *groups) {
      Eigen::Vector3d mean;
      Eigen::Matrix3d sg;
      int count = 0;
      group_moments(work, g, g.branch, &mean, &sg, &count);
      s += sg;
    }
    fit.normal = eigen_of(s).eigenvectors().col(0);
    bool changed = false;
    for (int i = 0; i < m; ++i) {
      Eigen::Vector3d mean;
      Eigen::Matrix3d s_plus, s_minus;
      int count = 0;
      group_moments(work, (*groups)[i], 1, &mean, &s_plus, &count);
      s_minus = kMirror * s_plus * kMirror;
      const int b =
          fit.normal.dot(s_plus * fit.normal) <= fit.normal.dot(s_minus * fit.normal) ? 1 : -1;
      if (b != (*groups)[i].branch) {
        (*groups)[i].branch = b;
        changed = true;
      }
    }
    if (!changed) break;
  }
  // Lines (nearly) parallel: the normal is not determined.
  double spread = 0;
  for (int i = 0; i < m; ++i)
    for (int j = i + 1; j < m; ++j)
      spread = std::max(spread, angle_between_lines(dirs[i][(*groups)[i].branch > 0 ? 0 : 1],
                                                    dirs[j][(*groups)[j].branch > 0 ? 0 : 1]));
  if (!(spread >= options.min_line_angle_rad))
    throw NumericalError(
        "laser plane not determined: the laser lines of all " + std::to_string(m) +
        " poses are nearly parallel (largest angle " + format_number(spread, 3) +
        " rad < min_line_angle_rad " + format_number(options.min_line_angle_rad, 3) +
        "): only the line directions fix the normal for a telecentric camera; tilt the target "
        "about other axes between the laser images");
  return fit;
}

// tz of every group from the plane n·p = 0 (d = 0): tz = −n·mean / n_z.
void set_depths(const std::vector<ViewWork>& work, const Eigen::Vector3d& n,
                std::vector<Group>* groups) {
  for (Group& g : *groups) {
    Eigen::Vector3d mean;
    Eigen::Matrix3d s;
    int count = 0;
    group_moments(work, g, g.branch, &mean, &s, &count);
    g.tz_mm = -n.dot(mean) / n.z();
  }
}

Eigen::MatrixXd pseudo_inverse_spd(const Eigen::MatrixXd& a) {
  const int n = static_cast<int>(a.rows());
  Eigen::VectorXd scale = Eigen::VectorXd::Zero(n);
  for (int i = 0; i < n; ++i) scale[i] = a(i, i) > 0 ? 1.0 / std::sqrt(a(i, i)) : 0.0;
  const Eigen::MatrixXd c = scale.asDiagonal() * a * scale.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(c);
  const Eigen::VectorXd lambda = eig.eigenvalues();
  const double max = lambda.size() > 0 ? lambda.maxCoeff() : 0.0;
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(n);
  for (int i = 0; i < n; ++i) inv[i] = lambda[i] > 1e-13 * max ? 1.0 / lambda[i] : 0.0;
  const Eigen::MatrixXd c_inv =
      eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
  return scale.asDiagonal() * c_inv * scale.asDiagonal();
}

void check_calibration(const CameraCalibrationResult& c) {
  const std::string where = "laser plane calibration: camera calibration";
  c.camera.validate(where + ": camera");
  const int n = num_params(c.camera.model);
  if (c.camera_covariance.rows() != n || c.camera_covariance.cols() != n ||
      !c.camera_covariance.allFinite())
    throw InputError(where + ": camera_covariance must be a finite " + std::to_string(n) + "x" +
                     std::to_string(n) + " matrix (" + to_string(c.camera.model) + " model), got " +
                     std::to_string(c.camera_covariance.rows()) + "x" +
                     std::to_string(c.camera_covariance.cols()));
  if (c.views.empty()) throw InputError(where + ": has no views (no target poses)");
  c.target.validate(where + ": target '" + c.target.id + "'");
  for (const CalibratedView& v : c.views) {
    if (!v.cam_from_target.to_vector().allFinite() || !v.pose_covariance.allFinite())
      throw InputError(where + ": view " + v.image_name + ": non-finite pose or pose covariance");
    if (v.camera_pose_covariance.size() > 0 &&
        (v.camera_pose_covariance.rows() != n || v.camera_pose_covariance.cols() != 6 ||
         !v.camera_pose_covariance.allFinite()))
      throw InputError(where + ": view " + v.image_name +
                       ": camera_pose_covariance must be empty or a finite " + std::to_string(n) +
                       "x6 matrix");
  }
}

std::string size_text(int w, int h) { return std::to_string(w) + "x" + std::to_string(h) + " px"; }

void check_view_geometry(const LaserStripeView& v, const Camera& camera) {
  if (v.image_width <= 0 || v.image_height <= 0)
    throw InputError(v.name + ": laser image size must be positive, got " +
                     size_text(v.image_width, v.image_height));
  const Roi& roi = v.roi;
  const bool full = roi.width == 0 && roi.height == 0;
  if (full) {
    if (roi.x != 0 || roi.y != 0)
      throw InputError(v.name + ": ROI offset (" + std::to_string(roi.x) + ", " +
                       std::to_string(roi.y) + ") without a width and height");
    if (v.image_width != camera.width || v.image_height != camera.height)
      throw InputError(v.name + ": laser image is " + size_text(v.image_width, v.image_height) +
                       ", the calibrated camera is " + size_text(camera.width, camera.height) +
                       ": another camera, a scaled image, or a region of the sensor (give its "
                       "Roi)");
    return;
  }
  if (roi.width <= 0 || roi.height <= 0 || roi.x < 0 || roi.y < 0 ||
      roi.x + roi.width > camera.width || roi.y + roi.height > camera.height)
    throw InputError(v.name + ": ROI (" + std::to_string(roi.x) + ", " + std::to_string(roi.y) +
                     ", " + size_text(roi.width, roi.height) + ") is not inside the " +
                     size_text(camera.width, camera.height) + " sensor");
  if (v.image_width != roi.width || v.image_height != roi.height)
    throw InputError(v.name + ": laser image is " + size_text(v.image_width, v.image_height) +
                     ", its ROI is " + size_text(roi.width, roi.height));
}

int find_view(const CameraCalibrationResult& c, const LaserStripeView& v) {
  for (std::size_t i = 0; i < c.views.size(); ++i)
    if (c.views[i].image_name == v.target_image) return static_cast<int>(i);
  std::string names;
  for (std::size_t i = 0; i < c.views.size() && i < 8; ++i) names += " " + c.views[i].image_name;
  if (c.views.size() > 8) names += " ... (" + std::to_string(c.views.size()) + " views)";
  throw InputError(v.name + ": its target view '" + v.target_image +
                   "' has no camera pose in the calibration (was the target found in it? "
                   "skipped views have none); views with a pose:" +
                   names);
}

// The calibration core on stripe views; `notes[i]` (may be empty) is appended to the warning of
// a skipped view.
LaserPlaneResult solve(const CameraCalibrationResult& calibration,
                       const std::vector<LaserStripeView>& views,
                       const std::vector<std::string>& notes, const LaserPlaneOptions& options,
                       std::chrono::steady_clock::time_point t_start) {
  options.validate("laser plane options");
  check_calibration(calibration);
  const Camera& camera = calibration.camera;
  const bool telecentric = camera.is_telecentric();
  const int nc = num_params(camera.model);
  LaserPlaneResult result;
  result.model = camera.model;
  result.options = options;
  LaserPlaneSummary& summary = result.summary;

  // Region of the target: bounding box of the object points grown by the margin.
  const auto object = object_points(calibration.target);
  Eigen::Vector2d lo = object.front().head<2>(), hi = lo;
  for (const auto& o : object) {
    lo = lo.cwiseMin(o.head<2>());
    hi = hi.cwiseMax(o.head<2>());
  }
  const double margin = options.target_margin_pitch * calibration.target.pitch_mm;
  lo.array() -= margin;
  hi.array() += margin;

  // ---- 1. Per view: pose, geometry checks, target-plane points.
  std::vector<ViewWork> all(views.size());
  for (std::size_t i = 0; i < views.size(); ++i) {
    const LaserStripeView& v = views[i];
    ViewWork& w = all[i];
    w.in = &v;
    w.note = i < notes.size() ? notes[i] : std::string();
    check_view_geometry(v, camera);
    w.cal = find_view(calibration, v);
    const CalibratedView& cv = calibration.views[static_cast<std::size_t>(w.cal)];
    const Vector6d pose = cv.cam_from_target.to_vector();
    const Eigen::Matrix3d r = cv.cam_from_target.rotation();
    w.out.name = v.name;
    w.out.target_image = v.target_image;
    w.out.calibration_view = w.cal;
    w.out.stripe_points = static_cast<int>(v.points.size());
    const Eigen::Vector2d offset(v.roi.x, v.roi.y);
    for (std::size_t k = 0; k < v.points.size(); ++k) {
      const StripePoint& s = v.points[k];
      if (!std::isfinite(s.u) || !std::isfinite(s.v) || !std::isfinite(s.sigma_px) ||
          s.sigma_px < 0)
        throw InputError(v.name + ": stripe point " + std::to_string(k) +
                         " has a non-finite position or a negative/non-finite sigma_px");
      if (s.u < -0.5 || s.v < -0.5 || s.u > v.image_width - 0.5 || s.v > v.image_height - 0.5)
        throw InputError(v.name + ": stripe point " + std::to_string(k) + " (" +
                         format_number(s.u) + ", " + format_number(s.v) + ") px is outside the " +
                         size_text(v.image_width, v.image_height) + " image");
      if (s.saturated && !options.use_saturated_points) {
        ++w.out.rejected_saturated;
        continue;
      }
      const Eigen::Vector2d uv = Eigen::Vector2d(s.u, s.v) + offset;
      const auto hit = intersect_target(camera, pose, r, uv);
      if (!hit) {
        ++w.out.rejected_no_intersection;
        continue;
      }
      if ((hit->xy_in_target.array() < lo.array()).any() ||
          (hit->xy_in_target.array() > hi.array()).any()) {
        ++w.out.rejected_outside_target;
        continue;
      }
      w.uv.push_back(uv);
      w.sigma_px.push_back(s.sigma_px);
      w.p.push_back(hit->p_in_cam);
      w.used.push_back(1);
    }
  }

  // ---- 2. Views with too few points are skipped.
  std::vector<ViewWork> work;
  std::vector<std::string> skipped;
  for (ViewWork& w : all) {
    if (static_cast<int>(w.p.size()) >= options.min_points_per_view) {
      work.push_back(std::move(w));
      continue;
    }
    std::string why;
    if (w.out.stripe_points == 0) {
      why = "no stripe found";
    } else {
      why = "only " + std::to_string(w.p.size()) + " usable stripe points of " +
            std::to_string(w.out.stripe_points) + " (" +
            std::to_string(w.out.rejected_outside_target) + " off the target, " +
            std::to_string(w.out.rejected_no_intersection) + " not meeting the target plane, " +
            std::to_string(w.out.rejected_saturated) + " saturated), need " +
            std::to_string(options.min_points_per_view) + " (min_points_per_view)";
    }
    if (!w.note.empty()) why += "; " + w.note;
    summary.warnings.push_back("skipped " + w.in->name + ": " + why);
    skipped.push_back(w.in->name + " (" + why + ")");
  }
  if (static_cast<int>(work.size()) < options.min_views) {
    std::string message = "too few laser views: " + std::to_string(work.size()) + " of " +
                          std::to_string(views.size()) +
                          " have a usable stripe on the target, need at least " +
                          std::to_string(options.min_views) + " (min_views)";
    if (!skipped.empty()) {
      message += "; skipped:";
      for (const auto& s : skipped) message += " " + s + ";";
    }
    throw InputError(message);
  }

  // ---- 3. Distinct poses.
  std::vector<Group> groups;
  for (std::size_t i = 0; i < work.size(); ++i) {
    auto it = std::find_if(groups.begin(), groups.end(),
                           [&](const Group& g) { return g.cal == work[i].cal; });
    if (it == groups.end()) {
      groups.push_back(Group{work[i].cal, {}, 1, 0.0});
      it = groups.end() - 1;
    }
    it->views.push_back(static_cast<int>(i));
    work[i].group = static_cast<int>(it - groups.begin());
  }
  const int m = static_cast<int>(groups.size());

  // ---- 4. Fit with outlier rejection.
  Plane plane;
  const auto residual = [&](const ViewWork& w, std::size_t k) {
    if (!telecentric) return plane.signed_distance(w.p[k]);
    const Group& g = groups[static_cast<std::size_t>(w.group)];
    const Eigen::Vector3d q = branch_point(w.p[k], g.branch) + g.tz_mm * Eigen::Vector3d::UnitZ();
    return plane.signed_distance(q);
  };
  for (int iteration = 0;; ++iteration) {
    if (telecentric) {
      const TelecentricFit f = fit_telecentric(work, &groups, options, iteration == 0);
      if (iteration == 0) summary.closed_form_normal = f.closed_form_normal;
      plane.normal = f.normal;
      plane.d = 0;
      if (!(std::abs(plane.normal.z()) >= std::sin(options.min_sheet_tilt_rad)))
        throw NumericalError(
            "laser plane nearly contains the viewing direction of the telecentric camera "
            "(angle " +
            format_number(std::asin(std::min(1.0, std::abs(plane.normal.z()))), 3) +
            " rad < min_sheet_tilt_rad " + format_number(options.min_sheet_tilt_rad, 3) +
            "): the camera sees no depth along the sheet, so no triangulation is possible; tilt "
            "the laser against the optical axis");
      set_depths(work, plane.normal, &groups);
    } else {
      plane = fit_central(work, options).plane;
      if (iteration == 0) summary.closed_form_normal = plane.normal;
    }
    if (options.outlier_threshold <= 0 || iteration >= options.max_outlier_iterations) break;
    std::vector<double> abs_r;
    for (const ViewWork& w : work)
      for (std::size_t k = 0; k < w.p.size(); ++k)
        if (w.used[k]) abs_r.push_back(std::abs(residual(w, k)));
    std::nth_element(abs_r.begin(), abs_r.begin() + abs_r.size() / 2, abs_r.end());
    const double robust_sigma = 1.4826 * abs_r[abs_r.size() / 2];
    const double threshold = std::max(options.outlier_threshold * robust_sigma, kOutlierFloorMm);
    // The inliers are chosen again from all points: a point that the first, contaminated fit
    // put beyond the threshold comes back once the outliers are gone.
    bool changed = false;
    for (ViewWork& w : work)
      for (std::size_t k = 0; k < w.p.size(); ++k) {
        const char inlier = std::abs(residual(w, k)) <= threshold ? 1 : 0;
        changed = changed || inlier != w.used[k];
        w.used[k] = inlier;
      }
    if (!changed) break;
    summary.outlier_iterations = iteration + 1;
  }
  for (ViewWork& w : work) {
    w.out.rejected_outliers = static_cast<int>(std::count(w.used.begin(), w.used.end(), char{0}));
    summary.rejected_outliers += w.out.rejected_outliers;
  }

  // ---- 5. Telecentric global mirror (hint), then the sign convention of the normal.
  if (telecentric) {
    const Eigen::Vector3d h = options.telecentric_sheet_direction_hint.normalized();
    const Eigen::Vector3d mirrored = kMirror * plane.normal;
    summary.hint_angle_rad = angle_to_plane(h, plane.normal);
    summary.hint_angle_mirrored_rad = angle_to_plane(h, mirrored);
    if (summary.hint_angle_mirrored_rad < summary.hint_angle_rad) {
      std::swap(summary.hint_angle_rad, summary.hint_angle_mirrored_rad);
      plane.normal = mirrored;
      summary.closed_form_normal = kMirror * summary.closed_form_normal;
      for (Group& g : groups) g.branch = -g.branch;
      set_depths(work, plane.normal, &groups);
    }
    if (std::abs(summary.hint_angle_rad - summary.hint_angle_mirrored_rad) < 0.01)
      summary.warnings.push_back(
          "the sheet direction hint is nearly equally close to the plane and to its mirror "
          "image (" +
          format_number(summary.hint_angle_rad, 3) + " vs " +
          format_number(summary.hint_angle_mirrored_rad, 3) +
          " rad): the mirror choice rests on it; check telecentric_sheet_direction_hint");
    summary.depth_convention =
        "d = 0: the camera frame's z origin is where its z axis (x = y = 0) meets the laser "
        "plane (seed 000 eq 15); every view's tz follows from its laser line";
  }
  if (plane.normal.dot(options.preferred_normal) < 0) {
    plane.normal = -plane.normal;
    plane.d = -plane.d;
  }
  if (summary.closed_form_normal.dot(plane.normal) < 0)
    summary.closed_form_normal = -summary.closed_form_normal;
  summary.closed_form_angle_rad = angle_between_lines(summary.closed_form_normal, plane.normal);
  result.plane_in_cam = plane;
  const Eigen::Vector3d& n = plane.normal;
  const Eigen::Matrix<double, 3, 2> basis = tangent_basis(n);
  result.tangent_basis = basis;

  // ---- 6. Covariance (file comment): x = (α, β, d) or (α, β, tz_1..tz_m).
  const int q = telecentric ? 2 + m : 3;
  std::vector<CalibratedView> pose_views(static_cast<std::size_t>(m));
  for (int g = 0; g < m; ++g) {
    const CalibratedView& cv = calibration.views[static_cast<std::size_t>(groups[g].cal)];
    pose_views[g] = groups[g].branch > 0 ? cv : mirror_telecentric_view(cv);
  }
  Eigen::MatrixXd h = Eigen::MatrixXd::Zero(q, q);
  Eigen::MatrixXd s_stripe = Eigen::MatrixXd::Zero(q, q);
  const int n_theta = nc + 6 * m;
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero(q, n_theta);  // Σ J_xᵀ ∂r/∂θ_cal
  Eigen::RowVectorXd a_cam(nc);
  Eigen::Matrix<double, 1, 6> a_pose;
  Eigen::Matrix<double, 1, 2> a_uv;
  Eigen::Matrix<double, 2, Eigen::Dynamic> scratch(2, nc);
  Eigen::VectorXd jx(q);
  double sum_sq = 0, sum_expected = 0;
  for (ViewWork& w : work) {
    const int g = w.group;
    const Vector6d pose = pose_views[g].cam_from_target.to_vector();
    const Eigen::Matrix3d r = pose_views[g].cam_from_target.rotation();
    double view_sq = 0;
    int used = 0;
    std::vector<Eigen::Vector3d> pts;
    for (std::size_t k = 0; k < w.p.size(); ++k) {
      if (!w.used[k]) continue;
      const Eigen::Vector3d p_branch =
          telecentric ? branch_point(w.p[k], groups[g].branch) : w.p[k];
      const Eigen::Vector2d xy = (r.transpose() * (p_branch - pose.tail<3>())).head<2>();
      if (!normal_jacobians(camera, pose, r, xy, n, &a_cam, &a_pose, &a_uv, &scratch)) {
        // Cannot happen for a point that back-projected and met the plane, except at the
        // singular edge of the model: such a point is left out of the fit's statistics too.
        w.used[k] = 0;
        ++w.out.rejected_no_intersection;
        continue;
      }
      const Eigen::Vector3d p =
          telecentric ? Eigen::Vector3d(p_branch + groups[g].tz_mm * Eigen::Vector3d::UnitZ())
                      : p_branch;
      jx.setZero();
      jx[0] = basis.col(0).dot(p);
      jx[1] = basis.col(1).dot(p);
      if (telecentric) {
        jx[2 + g] = n.z();
      } else {
        jx[2] = 1.0;
      }
      h.noalias() += jx * jx.transpose();
      const double sr = a_uv[1] * w.sigma_px[k];
      s_stripe.noalias() += (sr * sr) * jx * jx.transpose();
      b.leftCols(nc).noalias() += jx * a_cam;
      b.middleCols(nc + 6 * g, 6).noalias() += jx * a_pose;
      const double res = plane.signed_distance(p);
      view_sq += res * res;
      sum_sq += res * res;
      sum_expected += sr * sr;
      summary.max_abs_mm = std::max(summary.max_abs_mm, std::abs(res));
      pts.push_back(p);
      ++used;
    }
    w.out.num_points = used;
    w.out.rms_mm = used > 0 ? std::sqrt(view_sq / used) : 0.0;
    if (used > 0) {
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (const auto& p : pts) mean += p;
      mean /= used;
      Eigen::Matrix3d s = Eigen::Matrix3d::Zero();
      for (const auto& p : pts) s += (p - mean) * (p - mean).transpose();
      w.out.line_point_in_cam = mean;
      w.out.line_direction_in_cam = eigen_of(s).eigenvectors().col(2);
    }
    summary.num_points += used;
    if (used < options.min_points_per_view)
      summary.warnings.push_back(w.in->name + ": only " + std::to_string(used) +
                                 " stripe points left after outlier rejection");
  }
  summary.num_views = static_cast<int>(work.size());
  summary.rms_mm = std::sqrt(sum_sq / summary.num_points);
  summary.expected_rms_stripe_mm = std::sqrt(sum_expected / summary.num_points);

  const Eigen::LDLT<Eigen::MatrixXd> h_ldlt(h);
  const Eigen::VectorXd h_diag = h_ldlt.vectorD();
  if (h_ldlt.info() != Eigen::Success || !(h_diag.minCoeff() > 1e-14 * h_diag.maxCoeff()))
    throw NumericalError(
        "laser plane not determined: the normal matrix of the plane fit is singular (the "
        "stripe points do not fix the plane)");
  const Eigen::MatrixXd gmat = h_ldlt.solve(Eigen::MatrixXd::Identity(q, q));

  // Joint covariance of (camera, pose_1..pose_m): noise part (block-arrow structure of the
  // calibration, cross-pose blocks rebuilt through the camera) + the common pitch term.
  const double rel_u_pitch = calibration.target.u_pitch_mm / calibration.target.pitch_mm;
  const Eigen::VectorXd g_cam = calib_detail::pitch_gradient_camera(camera);
  Eigen::VectorXd g_all = Eigen::VectorXd::Zero(n_theta);
  g_all.head(nc) = g_cam;
  for (int g = 0; g < m; ++g)
    g_all.segment(nc + 6 * g, 6) =
        calib_detail::pitch_gradient_pose(camera.model, pose_views[g].cam_from_target);
  const double rel2 = rel_u_pitch * rel_u_pitch;
  Eigen::MatrixXd joint = Eigen::MatrixXd::Zero(n_theta, n_theta);
  joint.topLeftCorner(nc, nc) = calibration.camera_covariance - rel2 * g_cam * g_cam.transpose();
  bool missing_cross = false;
  for (int g = 0; g < m; ++g) {
    const CalibratedView& v = pose_views[g];
    const Vector6d gp = g_all.segment<6>(nc + 6 * g);
    joint.block(nc + 6 * g, nc + 6 * g, 6, 6) = v.pose_covariance - rel2 * gp * gp.transpose();
    if (v.camera_pose_covariance.size() == 0) {
      missing_cross = true;
      continue;
    }
    joint.block(0, nc + 6 * g, nc, 6) = v.camera_pose_covariance - rel2 * g_cam * gp.transpose();
    joint.block(nc + 6 * g, 0, 6, nc) = joint.block(0, nc + 6 * g, nc, 6).transpose();
  }
  if (missing_cross)
    summary.warnings.push_back(
        "the camera calibration has no camera-pose cross-covariance for some views: camera and "
        "those poses are treated as uncorrelated (the plane covariance may be too large or too "
        "small)");
  {
    const Eigen::MatrixXd cc_inv = pseudo_inverse_spd(joint.topLeftCorner(nc, nc));
    for (int g = 0; g < m; ++g)
      for (int k = g + 1; k < m; ++k) {
        const Eigen::MatrixXd cross =
            joint.block(nc + 6 * g, 0, 6, nc) * cc_inv * joint.block(0, nc + 6 * k, nc, 6);
        joint.block(nc + 6 * g, nc + 6 * k, 6, 6) = cross;
        joint.block(nc + 6 * k, nc + 6 * g, 6, 6) = cross.transpose();
      }
  }
  const Eigen::MatrixXd a = -gmat * b;  // dx/dθ_cal
  const Eigen::MatrixXd cov_x_stripe = gmat * s_stripe * gmat;
  const Eigen::MatrixXd cov_x_cal = a * joint * a.transpose();
  const Eigen::VectorXd a_g = a * g_all;
  const Eigen::MatrixXd cov_x_pitch = rel2 * a_g * a_g.transpose();
  const Eigen::MatrixXd cov_x = cov_x_stripe + cov_x_cal + cov_x_pitch;
  const auto plane_block = [&](const Eigen::MatrixXd& c) {
    Eigen::Matrix3d out = Eigen::Matrix3d::Zero();
    if (telecentric) {
      out.topLeftCorner<2, 2>() = c.topLeftCorner(2, 2);
    } else {
      out = c.topLeftCorner(3, 3);
    }
    return out;
  };
  result.covariance_stripe = plane_block(cov_x_stripe);
  result.covariance_camera_poses = plane_block(cov_x_cal);
  result.covariance_pitch = plane_block(cov_x_pitch);
  result.covariance = plane_block(cov_x);
  Eigen::Matrix<double, 4, 3> b4 = Eigen::Matrix<double, 4, 3>::Zero();
  b4.topLeftCorner<3, 2>() = basis;
  b4(3, 2) = 1.0;
  result.covariance_normal_d = b4 * result.covariance * b4.transpose();

  // ---- 7. Per view: the pose used (telecentric: branch, tz and its covariance).
  Eigen::MatrixXd joint_full = joint + rel2 * g_all * g_all.transpose();
  const Eigen::MatrixXd cov_x_theta = a * joint_full;  // q x n_theta
  {
    // Cross terms with the camera and the pitch (x = a·θ_cal + stripe noise, θ_cal = noise +
    // g·s): cov(x, c) = a·cov(θ_cal, c), cov(x, s) = a·g·u_s².
    const int plane_rows = telecentric ? 2 : 3;
    Eigen::MatrixXd x_cam = Eigen::MatrixXd::Zero(3, nc);
    Eigen::Vector3d x_pitch = Eigen::Vector3d::Zero();
    x_cam.topRows(plane_rows) = cov_x_theta.topLeftCorner(plane_rows, nc);
    x_pitch.head(plane_rows) = rel2 * a_g.head(plane_rows);
    result.covariance_normal_d_camera = b4 * x_cam;
    result.covariance_normal_d_pitch = b4 * x_pitch;
  }
  for (ViewWork& w : work) {
    const int g = w.group;
    CalibratedView cv = pose_views[g];
    if (telecentric) {
      w.out.mirrored = groups[g].branch < 0;
      cv.cam_from_target.translation_mm.z() = groups[g].tz_mm;
      const int row = 2 + g;
      Vector6d cross = cov_x_theta.block(row, nc + 6 * g, 1, 6).transpose();
      cross[5] = cov_x(row, row);
      cv.pose_covariance.row(5) = cross.transpose();
      cv.pose_covariance.col(5) = cross;
      if (cv.camera_pose_covariance.size() > 0)
        cv.camera_pose_covariance.col(5) = cov_x_theta.block(row, 0, 1, nc).transpose();
      // Branch margin: the angle of the rejected branch's line to the plane.
      const Eigen::Vector3d l_plus = group_direction(work, groups[g], 1);
      const Eigen::Vector3d l_chosen =
          groups[g].branch > 0 ? l_plus : Eigen::Vector3d(kMirror * l_plus);
      const Eigen::Vector3d l_other =
          groups[g].branch > 0 ? Eigen::Vector3d(kMirror * l_plus) : l_plus;
      const double chosen = angle_to_plane(l_chosen, n);
      w.out.branch_margin_rad = angle_to_plane(l_other, n);
      w.out.branch_ambiguous = w.out.branch_margin_rad <
                               std::max(kBranchAmbiguityFactor * chosen, kBranchAmbiguityFloorRad);
      if (w.out.branch_ambiguous)
        summary.warnings.push_back(
            w.in->name + ": mirror branch ambiguous (the other branch's line is only " +
            format_number(w.out.branch_margin_rad, 3) +
            " rad off the plane: the line runs nearly along the target's tilt axis); the plane "
            "does not depend on it, the view's pose may be mirrored");
    }
    w.out.calibrated_view = std::move(cv);
  }

  // Central: lines nearly parallel (warning only).
  if (!telecentric) {
    double spread = 0;
    for (std::size_t i = 0; i < work.size(); ++i)
      for (std::size_t j = i + 1; j < work.size(); ++j)
        spread = std::max(spread, angle_between_lines(work[i].out.line_direction_in_cam,
                                                      work[j].out.line_direction_in_cam));
    if (spread < options.min_line_angle_rad)
      summary.warnings.push_back(
          "all laser lines are nearly parallel (largest angle " + format_number(spread, 3) +
          " rad): the rotation of the plane about their direction rests on their separation "
          "alone");
    // A plane through (nearly) the projection centre cannot be triangulated.
    double depth = 0;
    for (const ViewWork& w : work) depth = std::max(depth, w.out.line_point_in_cam.norm());
    if (std::abs(plane.d) < 0.01 * depth)
      summary.warnings.push_back("the laser plane passes within " +
                                 format_number(std::abs(plane.d)) +
                                 " mm of the projection centre: triangulation with it is "
                                 "ill-conditioned");
  }
  for (ViewWork& w : work) result.views.push_back(std::move(w.out));
  summary.termination = "solved";
  summary.solve_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return result;
}

}  // namespace

void LaserPlaneOptions::validate(const std::string& where) const {
  try {
    stripe.validate();
  } catch (const InputError& e) {
    throw InputError(where + ": " + e.what());
  }
  require(min_views >= 2, where, "min_views must be >= 2, got " + std::to_string(min_views));
  require(min_points_per_view >= 3, where,
          "min_points_per_view must be >= 3, got " + std::to_string(min_points_per_view));
  require(std::isfinite(target_margin_pitch) && target_margin_pitch >= -0.45 &&
              target_margin_pitch <= 20,
          where,
          "target_margin_pitch must be in [-0.45, 20], got " + format_number(target_margin_pitch));
  require(std::isfinite(outlier_threshold) && (outlier_threshold == 0 || outlier_threshold >= 2.5),
          where,
          "outlier_threshold must be 0 (off) or >= 2.5, got " + format_number(outlier_threshold));
  require(max_outlier_iterations >= 0, where,
          "max_outlier_iterations must be >= 0, got " + std::to_string(max_outlier_iterations));
  require(std::isfinite(min_spread_ratio) && min_spread_ratio > 0 && min_spread_ratio < 1, where,
          "min_spread_ratio must be in (0, 1), got " + format_number(min_spread_ratio));
  require(
      std::isfinite(min_line_angle_rad) && min_line_angle_rad > 0 && min_line_angle_rad < kPi / 2,
      where, "min_line_angle_rad must be in (0, pi/2), got " + format_number(min_line_angle_rad));
  require(
      std::isfinite(min_sheet_tilt_rad) && min_sheet_tilt_rad > 0 && min_sheet_tilt_rad < kPi / 2,
      where, "min_sheet_tilt_rad must be in (0, pi/2), got " + format_number(min_sheet_tilt_rad));
  require(preferred_normal.allFinite() && preferred_normal.norm() > 0, where,
          "preferred_normal must be finite and non-zero");
  require(
      telecentric_sheet_direction_hint.allFinite() && telecentric_sheet_direction_hint.norm() > 0,
      where, "telecentric_sheet_direction_hint must be finite and non-zero");
}

double LaserPlaneResult::u_normal_rad() const {
  return std::sqrt(std::max(0.0, covariance(0, 0) + covariance(1, 1)));
}

double LaserPlaneResult::u_d_mm() const { return std::sqrt(std::max(0.0, covariance(2, 2))); }

Eigen::Matrix<double, 3, 2> tangent_basis(const Eigen::Vector3d& n) {
  int axis = 0;
  for (int i = 1; i < 3; ++i)
    if (std::abs(n[i]) < std::abs(n[axis])) axis = i;
  const Eigen::Vector3d a = Eigen::Vector3d::Unit(axis);
  Eigen::Matrix<double, 3, 2> basis;
  basis.col(0) = (a - a.dot(n) * n).normalized();
  basis.col(1) = n.cross(basis.col(0));
  return basis;
}

LaserImageView read_laser_image(const std::string& path, const std::string& target_image,
                                const Roi& roi) {
  const std::string bytes = read_file(path);  // IoError if unreadable
  const std::vector<uchar> buffer(bytes.begin(), bytes.end());
  cv::Mat image;
  try {
    image = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw IoError(path + ": cannot decode image: " + e.what());
  }
  if (image.empty()) throw IoError(path + ": cannot decode image (unknown or corrupt format)");
  if (image.channels() == 3) {
    cv::cvtColor(image, image, cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, image, cv::COLOR_BGRA2GRAY);
  }
  LaserImageView v;
  v.name = path;
  v.target_image = target_image;
  v.image = image;
  v.roi = roi;
  v.image_sha256 = sha256_hex(bytes);
  return v;
}

LaserPlaneResult calibrate_laser_plane(const CameraCalibrationResult& calibration,
                                       const std::vector<LaserStripeView>& views,
                                       const LaserPlaneOptions& options) {
  return solve(calibration, views, {}, options, std::chrono::steady_clock::now());
}

LaserPlaneResult calibrate_laser_plane(const CameraCalibrationResult& calibration,
                                       const std::vector<LaserImageView>& images,
                                       const LaserPlaneOptions& options) {
  const auto t_start = std::chrono::steady_clock::now();
  options.validate("laser plane options");
  std::vector<LaserStripeView> views;
  std::vector<std::string> notes;
  for (const LaserImageView& img : images) {
    if (img.image.empty()) throw InputError(img.name + ": empty laser image");
    if (img.image.type() != CV_8UC1 && img.image.type() != CV_16UC1)
      throw InputError(img.name +
                       ": laser image must be 8- or 16-bit grey (CV_8UC1 or "
                       "CV_16UC1), got " +
                       std::to_string(img.image.channels()) + " channel(s) of depth " +
                       std::to_string(img.image.depth()));
    LaserStripeView v;
    v.name = img.name;
    v.target_image = img.target_image;
    v.image_width = img.image.cols;
    v.image_height = img.image.rows;
    v.roi = img.roi;
    check_view_geometry(v, calibration.camera);  // before the extraction: fail fast
    StripeSummary s;
    try {
      v.points = extract_stripe(img.image, options.stripe, &s);
    } catch (const InputError& e) {
      throw InputError(img.name + ": " + e.what());
    }
    notes.push_back("stripe extraction: " + std::to_string(s.found) + " of " +
                    std::to_string(s.columns) + " columns (" + std::to_string(s.rejected_low_snr) +
                    " low SNR, " + std::to_string(s.rejected_width) + " width, " +
                    std::to_string(s.rejected_border) + " border, " +
                    std::to_string(s.rejected_fit) + " fit)");
    views.push_back(std::move(v));
  }
  LaserPlaneResult r = solve(calibration, views, notes, options, t_start);
  return r;
}

Json to_json(const LaserPlaneOptions& o) {
  return Json{{"stripe", to_json(o.stripe)},
              {"min_views", o.min_views},
              {"min_points_per_view", o.min_points_per_view},
              {"target_margin_pitch", o.target_margin_pitch},
              {"use_saturated_points", o.use_saturated_points},
              {"outlier_threshold", o.outlier_threshold},
              {"max_outlier_iterations", o.max_outlier_iterations},
              {"min_spread_ratio", o.min_spread_ratio},
              {"min_line_angle_rad", o.min_line_angle_rad},
              {"min_sheet_tilt_rad", o.min_sheet_tilt_rad},
              {"preferred_normal", to_json(o.preferred_normal)},
              {"telecentric_sheet_direction_hint", to_json(o.telecentric_sheet_direction_hint)}};
}

Json to_json(const LaserPlaneResult& r) {
  Json views = Json::array();
  for (const LaserPlaneViewResult& v : r.views) {
    Json j{{"name", v.name},
           {"target_image", v.target_image},
           {"stripe_points", v.stripe_points},
           {"num_points", v.num_points},
           {"rejected",
            {{"saturated", v.rejected_saturated},
             {"outside_target", v.rejected_outside_target},
             {"no_intersection", v.rejected_no_intersection},
             {"outliers", v.rejected_outliers}}},
           {"rms_mm", v.rms_mm},
           {"line_point_in_cam", to_json(v.line_point_in_cam)},
           {"line_direction_in_cam", to_json(v.line_direction_in_cam)}};
    if (r.model == CameraModel::kTelecentric) {
      j["mirrored"] = v.mirrored;
      j["branch_ambiguous"] = v.branch_ambiguous;
      j["branch_margin_rad"] = v.branch_margin_rad;
      j["cam_from_target"] = {
          {"angle_axis", to_json(v.calibrated_view.cam_from_target.angle_axis)},
          {"translation_mm", to_json(v.calibrated_view.cam_from_target.translation_mm)}};
      j["pose_covariance"] = matrix_to_json(v.calibrated_view.pose_covariance);
    }
    views.push_back(std::move(j));
  }
  const LaserPlaneSummary& s = r.summary;
  Json summary{{"termination", s.termination},
               {"num_views", s.num_views},
               {"num_points", s.num_points},
               {"rms_mm", s.rms_mm},
               {"max_abs_mm", s.max_abs_mm},
               {"expected_rms_stripe_mm", s.expected_rms_stripe_mm},
               {"outlier_iterations", s.outlier_iterations},
               {"rejected_outliers", s.rejected_outliers},
               {"closed_form_normal", to_json(s.closed_form_normal)},
               {"closed_form_angle_rad", s.closed_form_angle_rad},
               {"warnings", s.warnings}};
  if (r.model == CameraModel::kTelecentric) {
    summary["hint_angle_rad"] = s.hint_angle_rad;
    summary["hint_angle_mirrored_rad"] = s.hint_angle_mirrored_rad;
  }
  Json j{{"schema", "tracemet.laser_plane_calibration/1"},
         {"camera_model", to_string(r.model)},
         {"laser_plane", {{"normal", to_json(r.plane_in_cam.normal)}, {"d_mm", r.plane_in_cam.d}}},
         {"tangent_basis", matrix_to_json(r.tangent_basis.transpose())},
         {"covariance_angles_d", matrix_to_json(r.covariance)},
         {"covariance_normal_d", matrix_to_json(r.covariance_normal_d)},
         {"budget",
          {{"stripe", matrix_to_json(r.covariance_stripe)},
           {"camera_poses", matrix_to_json(r.covariance_camera_poses)},
           {"pitch", matrix_to_json(r.covariance_pitch)}}},
         {"u_normal_rad", r.u_normal_rad()},
         {"u_d_mm", r.u_d_mm()},
         {"views", views},
         {"summary", summary},
         {"options", to_json(r.options)},
         {"software", std::string("tracemet ") + TRACEMET_VERSION}};
  if (!s.depth_convention.empty()) j["depth_convention"] = s.depth_convention;
  return j;
}

}  // namespace tracemet
