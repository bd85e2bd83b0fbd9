#include "camera/camera.h"

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <sstream>

#include "core/error.h"

namespace tracemet {
namespace {

constexpr int kTelecentricCount = 7;
constexpr int kPinholeCount = 9;
constexpr int kScheimpflugCount = 11;
constexpr double kPi = 3.14159265358979323846;
constexpr double kMaxTilt = kPi / 4;

using Matrix23 = Eigen::Matrix<double, 2, 3>;
using Matrix2X = Eigen::Matrix<double, 2, Eigen::Dynamic>;

std::string format_number(double x) {
  std::ostringstream os;
  os.precision(17);
  os << x;
  return os.str();
}

// Cheap check done on every call, so that a hand-built camera with a wrong parameter count is
// an error with a message rather than an out-of-bounds read.
void check_param_count(const Camera& camera) {
  const int expected = num_params(camera.model);
  if (camera.params.size() != expected)
    throw InputError("camera (" + to_string(camera.model) + "): expected " +
                     std::to_string(expected) + " parameters, got " +
                     std::to_string(camera.params.size()));
}

// ---------------------------------------------------------------------------------------
// Telecentric model.

struct Telecentric {
  double m, u0, v0, k1, k2, cx_mm, cy_mm;
  explicit Telecentric(const Eigen::VectorXd& p)
      : m(p[0]), u0(p[1]), v0(p[2]), k1(p[3]), k2(p[4]), cx_mm(p[5]), cy_mm(p[6]) {}
};

// Forward model at the metric point (x, y) in mm, with everything the Jacobians need.
struct TelecentricEval {
  Eigen::Vector2d uv;
  Eigen::Vector2d xu;      // (x, y) - centre
  Eigen::Vector2d x_dist;  // distorted metric point, mm
  double r2 = 0;
  Eigen::Matrix2d d_xdist_d_xy;  // 2x2, dimensionless
  bool one_to_one = false;       // inside the region where the distortion is invertible
};

TelecentricEval eval_telecentric(const Telecentric& c, double x, double y) {
  TelecentricEval e;
  e.xu = {x - c.cx_mm, y - c.cy_mm};
  e.r2 = e.xu.squaredNorm();
  const double s = 1 + c.k1 * e.r2 + c.k2 * e.r2 * e.r2;
  e.x_dist = Eigen::Vector2d(c.cx_mm, c.cy_mm) + e.xu * s;
  e.uv = {c.m * e.x_dist.x() + c.u0, c.m * e.x_dist.y() + c.v0};
  // d(xu s)/d xu = s I + (ds/dr2) 2 xu xu^T
  const double g = 2 * c.k1 + 4 * c.k2 * e.r2;
  e.d_xdist_d_xy = s * Eigen::Matrix2d::Identity() + g * e.xu * e.xu.transpose();
  // s <= 0 mirrors the point through the centre; det <= 0 is past the fold of the radial
  // polynomial. In both cases the pixel has another preimage: refuse it (NaN fails too).
  e.one_to_one = s > 0 && e.d_xdist_d_xy.determinant() > 0;
  return e;
}

std::optional<Eigen::Vector2d> project_telecentric(const Camera& camera, const Eigen::Vector3d& p,
                                                   Matrix23* d_uv_d_point,
                                                   Matrix2X* d_uv_d_params) {
  const Telecentric c(camera.params);
  const TelecentricEval e = eval_telecentric(c, p.x(), p.y());
  if (!e.one_to_one) return std::nullopt;
  if (d_uv_d_point) {
    d_uv_d_point->leftCols<2>() = c.m * e.d_xdist_d_xy;
    d_uv_d_point->col(2).setZero();
  }
  if (d_uv_d_params) {
    Matrix2X& j = *d_uv_d_params;
    j.resize(2, kTelecentricCount);
    j.col(0) = e.x_dist;
    j.col(1) = Eigen::Vector2d(1, 0);
    j.col(2) = Eigen::Vector2d(0, 1);
    j.col(3) = c.m * e.r2 * e.xu;
    j.col(4) = c.m * e.r2 * e.r2 * e.xu;
    // The centre enters twice: as the offset and through xu = (x, y) - centre.
    j.middleCols<2>(5) = c.m * (Eigen::Matrix2d::Identity() - e.d_xdist_d_xy);
  }
  return e.uv;
}

std::optional<Ray> back_project_telecentric(const Camera& camera, const Eigen::Vector2d& uv,
                                            const BackProjectOptions& options) {
  const Telecentric c(camera.params);
  // Start from the undistorted inverse; exact when k1 = k2 = 0.
  Eigen::Vector2d xy((uv.x() - c.u0) / c.m, (uv.y() - c.v0) / c.m);
  for (int it = 0;; ++it) {
    const TelecentricEval e = eval_telecentric(c, xy.x(), xy.y());
    const Eigen::Vector2d residual = uv - e.uv;
    if (!(residual.norm() < options.tolerance_px)) {
      if (it >= options.max_iterations) return std::nullopt;
      const Eigen::Matrix2d j = c.m * e.d_xdist_d_xy;
      const double det = j.determinant();
      if (!(std::abs(det) > 0) || !std::isfinite(det)) return std::nullopt;
      xy += j.inverse() * residual;
      continue;
    }
    if (!e.one_to_one) return std::nullopt;
    Ray ray;
    ray.origin = {xy.x(), xy.y(), 0.0};
    ray.direction = Eigen::Vector3d::UnitZ();
    return ray;
  }
}

// ---------------------------------------------------------------------------------------
// Central models: pinhole with Brown distortion, optionally with OpenCV's tilted sensor.

// OpenCV computeTiltProjectionMatrix (calib3d/src/distortion_model.hpp), step by step so
// that the numbers are OpenCV's, plus the derivatives by the product rule.
struct TiltMatrices {
  Eigen::Matrix3d tilt;
  Eigen::Matrix3d d_tilt_d_tau_x;
  Eigen::Matrix3d d_tilt_d_tau_y;
};

Eigen::Matrix3d proj_z(const Eigen::Matrix3d& r) {
  Eigen::Matrix3d p;
  p << r(2, 2), 0, -r(0, 2), 0, r(2, 2), -r(1, 2), 0, 0, 1;
  return p;
}

Eigen::Matrix3d d_proj_z(const Eigen::Matrix3d& dr) {
  Eigen::Matrix3d p;
  p << dr(2, 2), 0, -dr(0, 2), 0, dr(2, 2), -dr(1, 2), 0, 0, 0;
  return p;
}

// The derivatives are only formed when asked for (they cost as much as the matrix itself).
TiltMatrices tilt_matrices(double tau_x, double tau_y, bool with_derivatives) {
  const double cx = std::cos(tau_x), sx = std::sin(tau_x);
  const double cy = std::cos(tau_y), sy = std::sin(tau_y);
  Eigen::Matrix3d rot_x, rot_y, d_rot_x, d_rot_y;
  rot_x << 1, 0, 0, 0, cx, sx, 0, -sx, cx;
  rot_y << cy, 0, -sy, 0, 1, 0, sy, 0, cy;
  const Eigen::Matrix3d rot_xy = rot_y * rot_x;
  const Eigen::Matrix3d pz = proj_z(rot_xy);
  TiltMatrices t;
  t.tilt = pz * rot_xy;
  if (!with_derivatives) return t;
  d_rot_x << 0, 0, 0, 0, -sx, cx, 0, -cx, -sx;
  d_rot_y << -sy, 0, -cy, 0, 0, 0, cy, 0, -sy;
  const Eigen::Matrix3d d_rot_xy_x = rot_y * d_rot_x;
  const Eigen::Matrix3d d_rot_xy_y = d_rot_y * rot_x;
  t.d_tilt_d_tau_x = d_proj_z(d_rot_xy_x) * rot_xy + pz * d_rot_xy_x;
  t.d_tilt_d_tau_y = d_proj_z(d_rot_xy_y) * rot_xy + pz * d_rot_xy_y;
  return t;
}

struct Central {
  double fx, fy, cx, cy, k1, k2, p1, p2, k3;
  bool tilted;
  TiltMatrices t;  // only meaningful when tilted
  Central(const Camera& camera, bool with_tilt_derivatives)
      : fx(camera.params[0]),
        fy(camera.params[1]),
        cx(camera.params[2]),
        cy(camera.params[3]),
        k1(camera.params[4]),
        k2(camera.params[5]),
        p1(camera.params[6]),
        p2(camera.params[7]),
        k3(camera.params[8]),
        tilted(camera.model == CameraModel::kScheimpflug) {
    if (tilted) t = tilt_matrices(camera.params[9], camera.params[10], with_tilt_derivatives);
  }
};

// Forward model from the undistorted normalised point (x, y) = (X/Z, Y/Z).
struct CentralEval {
  Eigen::Vector2d uv;
  double x = 0, y = 0, r2 = 0, r4 = 0, r6 = 0, a1 = 0, a2 = 0, a3 = 0;
  Eigen::Vector3d q;                     // (xd0, yd0, 1): Brown-distorted point, before the tilt
  Eigen::Vector2d xt;                    // after the tilt (= xd0, yd0 untilted)
  Eigen::Matrix<double, 2, 3> d_xt_d_w;  // d(w0/w2, w1/w2)/dw (tilted only)
  Eigen::Matrix2d d_uv_d_xd;             // K * d(xt)/d(xd0, yd0)
  Eigen::Matrix2d d_uv_d_xy;             // K * d(xt)/d(xd0) * d(xd0)/d(x, y)
  bool one_to_one = false;
};

CentralEval eval_central(const Central& c, double x, double y) {
  CentralEval e;
  e.x = x;
  e.y = y;
  // Same expressions and order as OpenCV cvProjectPoints2Internal (the rational and thin-prism
  // terms, zero here, contribute exactly 1 and 0 there).
  e.r2 = x * x + y * y;
  e.r4 = e.r2 * e.r2;
  e.r6 = e.r4 * e.r2;
  e.a1 = 2 * x * y;
  e.a2 = e.r2 + 2 * x * x;
  e.a3 = e.r2 + 2 * y * y;
  const double cdist = 1 + c.k1 * e.r2 + c.k2 * e.r4 + c.k3 * e.r6;
  const double xd0 = x * cdist + c.p1 * e.a1 + c.p2 * e.a2;
  const double yd0 = y * cdist + c.p1 * e.a3 + c.p2 * e.a1;
  e.q = {xd0, yd0, 1.0};

  // d(xd0, yd0)/d(x, y); g = d cdist / d r2 * 2.
  const double g = 2 * (c.k1 + 2 * c.k2 * e.r2 + 3 * c.k3 * e.r4);
  Eigen::Matrix2d d_xd_d_xy;
  d_xd_d_xy << cdist + g * x * x + 2 * c.p1 * y + 6 * c.p2 * x,
      g * x * y + 2 * c.p1 * x + 2 * c.p2 * y,  //
      g * x * y + 2 * c.p1 * x + 2 * c.p2 * y, cdist + g * y * y + 6 * c.p1 * y + 2 * c.p2 * x;

  const Eigen::DiagonalMatrix<double, 2> k(c.fx, c.fy);
  bool in_front = true;
  if (c.tilted) {
    const Eigen::Vector3d w = c.t.tilt * e.q;
    const double inv = 1.0 / w.z();
    e.xt = {inv * w.x(), inv * w.y()};
    e.d_xt_d_w << inv, 0, -w.x() * inv * inv, 0, inv, -w.y() * inv * inv;
    e.d_uv_d_xd = k * (e.d_xt_d_w * c.t.tilt.leftCols<2>());
    in_front = w.z() > 0;
  } else {
    e.xt = {xd0, yd0};
    e.d_uv_d_xd = k;
  }
  e.uv = {e.xt.x() * c.fx + c.cx, e.xt.y() * c.fy + c.cy};
  e.d_uv_d_xy = e.d_uv_d_xd * d_xd_d_xy;
  // cdist <= 0 mirrors the ray through the axis, det <= 0 is past the fold of the distortion
  // polynomial, w2 <= 0 is behind the tilted sensor: each pixel there has another, physical
  // preimage, so the value is refused rather than returned wrong (NaN fails the tests too).
  e.one_to_one = cdist > 0 && in_front && d_xd_d_xy.determinant() > 0;
  return e;
}

std::optional<Eigen::Vector2d> project_central(const Camera& camera, const Eigen::Vector3d& p,
                                               Matrix23* d_uv_d_point, Matrix2X* d_uv_d_params) {
  if (!(p.z() > 0)) return std::nullopt;
  const Central c(camera, d_uv_d_params != nullptr);
  const double inv_z = 1.0 / p.z();
  const CentralEval e = eval_central(c, p.x() * inv_z, p.y() * inv_z);
  if (!e.one_to_one) return std::nullopt;
  if (d_uv_d_point) {
    Matrix23 d_xy_d_p;
    d_xy_d_p << inv_z, 0, -e.x * inv_z, 0, inv_z, -e.y * inv_z;
    *d_uv_d_point = e.d_uv_d_xy * d_xy_d_p;
  }
  if (d_uv_d_params) {
    Matrix2X& j = *d_uv_d_params;
    j.resize(2, num_params(camera.model));
    j.col(0) = Eigen::Vector2d(e.xt.x(), 0);
    j.col(1) = Eigen::Vector2d(0, e.xt.y());
    j.col(2) = Eigen::Vector2d(1, 0);
    j.col(3) = Eigen::Vector2d(0, 1);
    j.col(4) = e.d_uv_d_xd * (e.r2 * Eigen::Vector2d(e.x, e.y));
    j.col(5) = e.d_uv_d_xd * (e.r4 * Eigen::Vector2d(e.x, e.y));
    j.col(6) = e.d_uv_d_xd * Eigen::Vector2d(e.a1, e.a3);
    j.col(7) = e.d_uv_d_xd * Eigen::Vector2d(e.a2, e.a1);
    j.col(8) = e.d_uv_d_xd * (e.r6 * Eigen::Vector2d(e.x, e.y));
    if (c.tilted) {
      const Eigen::DiagonalMatrix<double, 2> k(c.fx, c.fy);
      j.col(9) = k * (e.d_xt_d_w * (c.t.d_tilt_d_tau_x * e.q));
      j.col(10) = k * (e.d_xt_d_w * (c.t.d_tilt_d_tau_y * e.q));
    }
  }
  return e.uv;
}

std::optional<Ray> back_project_central(const Camera& camera, const Eigen::Vector2d& uv,
                                        const BackProjectOptions& options) {
  const Central c(camera, false);
  // Initial guess: undo K and the tilt homography exactly, ignore the Brown distortion.
  Eigen::Vector2d xy((uv.x() - c.cx) / c.fx, (uv.y() - c.cy) / c.fy);
  if (c.tilted) {
    const Eigen::Vector3d q = c.t.tilt.inverse() * Eigen::Vector3d(xy.x(), xy.y(), 1.0);
    if (!(q.z() > 0)) return std::nullopt;
    xy = {q.x() / q.z(), q.y() / q.z()};
  }
  for (int it = 0;; ++it) {
    const CentralEval e = eval_central(c, xy.x(), xy.y());
    const Eigen::Vector2d residual = uv - e.uv;
    if (!(residual.norm() < options.tolerance_px)) {
      if (it >= options.max_iterations) return std::nullopt;
      const double det = e.d_uv_d_xy.determinant();
      if (!(std::abs(det) > 0) || !std::isfinite(det)) return std::nullopt;
      xy += e.d_uv_d_xy.inverse() * residual;
      continue;
    }
    if (!e.one_to_one) return std::nullopt;
    Ray ray;
    ray.origin = Eigen::Vector3d::Zero();
    ray.direction = Eigen::Vector3d(xy.x(), xy.y(), 1.0).normalized();
    return ray;
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------

std::string to_string(CameraModel model) {
  switch (model) {
    case CameraModel::kTelecentric:
      return "telecentric";
    case CameraModel::kPinhole:
      return "pinhole";
    case CameraModel::kScheimpflug:
      return "scheimpflug";
  }
  throw Error("internal: unknown CameraModel value " + std::to_string(static_cast<int>(model)));
}

CameraModel camera_model_from_string(const std::string& name, const std::string& where) {
  for (CameraModel m :
       {CameraModel::kTelecentric, CameraModel::kPinhole, CameraModel::kScheimpflug}) {
    if (name == to_string(m)) return m;
  }
  throw InputError(where + ": unknown camera model '" + name +
                   "' (known: telecentric, pinhole, scheimpflug)");
}

int num_params(CameraModel model) {
  switch (model) {
    case CameraModel::kTelecentric:
      return kTelecentricCount;
    case CameraModel::kPinhole:
      return kPinholeCount;
    case CameraModel::kScheimpflug:
      return kScheimpflugCount;
  }
  throw Error("internal: unknown CameraModel value " + std::to_string(static_cast<int>(model)));
}

const std::vector<std::string>& param_names(CameraModel model) {
  static const std::vector<std::string> telecentric = {"m_px_per_mm", "u0",    "v0",   "k1",
                                                       "k2",          "xd_mm", "yd_mm"};
  static const std::vector<std::string> pinhole = {"fx", "fy", "cx", "cy", "k1",
                                                   "k2", "p1", "p2", "k3"};
  static const std::vector<std::string> scheimpflug = {"fx", "fy", "cx", "cy",    "k1",   "k2",
                                                       "p1", "p2", "k3", "tau_x", "tau_y"};
  switch (model) {
    case CameraModel::kTelecentric:
      return telecentric;
    case CameraModel::kPinhole:
      return pinhole;
    case CameraModel::kScheimpflug:
      return scheimpflug;
  }
  throw Error("internal: unknown CameraModel value " + std::to_string(static_cast<int>(model)));
}

void Camera::validate(const std::string& where) const {
  const int n = num_params(model);
  require(params.size() == n, where,
          to_string(model) + " camera needs " + std::to_string(n) + " parameters, got " +
              std::to_string(params.size()));
  const auto& names = param_names(model);
  for (int i = 0; i < n; ++i)
    require(std::isfinite(params[i]), where,
            "params." + names[i] + " must be finite, got " + format_number(params[i]));
  require(width > 0, where, "width must be > 0 px, got " + std::to_string(width));
  require(height > 0, where, "height must be > 0 px, got " + std::to_string(height));
  if (model == CameraModel::kTelecentric) {
    require(params[0] > 0, where,
            "params.m_px_per_mm (magnification) must be > 0, got " + format_number(params[0]));
    return;
  }
  require(params[0] > 0, where,
          "params.fx (focal length) must be > 0 px, got " + format_number(params[0]));
  require(params[1] > 0, where,
          "params.fy (focal length) must be > 0 px, got " + format_number(params[1]));
  if (model == CameraModel::kScheimpflug) {
    for (int i : {9, 10})
      require(
          std::abs(params[i]) < kMaxTilt, where,
          "params." + names[i] + " must satisfy |tau| < pi/4 rad, got " + format_number(params[i]));
  }
}

void BackProjectOptions::validate(const std::string& where) const {
  require(max_iterations >= 0, where,
          "max_iterations must be >= 0, got " + std::to_string(max_iterations));
  require(std::isfinite(tolerance_px) && tolerance_px > 0, where,
          "tolerance_px must be finite and > 0, got " + format_number(tolerance_px));
}

Camera make_telecentric_camera(int width, int height, double m_px_per_mm, double u0, double v0,
                               double k1, double k2, double xd_mm, double yd_mm) {
  Camera c;
  c.model = CameraModel::kTelecentric;
  c.width = width;
  c.height = height;
  c.params.resize(kTelecentricCount);
  c.params << m_px_per_mm, u0, v0, k1, k2, xd_mm, yd_mm;
  return c;
}

Camera make_pinhole_camera(int width, int height, double fx, double fy, double cx, double cy,
                           double k1, double k2, double p1, double p2, double k3) {
  Camera c;
  c.model = CameraModel::kPinhole;
  c.width = width;
  c.height = height;
  c.params.resize(kPinholeCount);
  c.params << fx, fy, cx, cy, k1, k2, p1, p2, k3;
  return c;
}

Camera make_scheimpflug_camera(int width, int height, double fx, double fy, double cx, double cy,
                               double tau_x, double tau_y, double k1, double k2, double p1,
                               double p2, double k3) {
  Camera c;
  c.model = CameraModel::kScheimpflug;
  c.width = width;
  c.height = height;
  c.params.resize(kScheimpflugCount);
  c.params << fx, fy, cx, cy, k1, k2, p1, p2, k3, tau_x, tau_y;
  return c;
}

std::optional<Eigen::Vector2d> project(const Camera& camera, const Eigen::Vector3d& p_in_cam,
                                       Eigen::Matrix<double, 2, 3>* d_uv_d_point,
                                       Eigen::Matrix<double, 2, Eigen::Dynamic>* d_uv_d_params) {
  check_param_count(camera);
  if (!p_in_cam.allFinite()) return std::nullopt;  // z too: the telecentric model ignores it
  if (camera.model == CameraModel::kTelecentric)
    return project_telecentric(camera, p_in_cam, d_uv_d_point, d_uv_d_params);
  return project_central(camera, p_in_cam, d_uv_d_point, d_uv_d_params);
}

std::optional<Ray> back_project(const Camera& camera, const Eigen::Vector2d& uv,
                                const BackProjectOptions& options) {
  check_param_count(camera);
  if (!uv.allFinite()) return std::nullopt;
  if (camera.model == CameraModel::kTelecentric)
    return back_project_telecentric(camera, uv, options);
  return back_project_central(camera, uv, options);
}

Json to_json(const Camera& camera) {
  check_param_count(camera);
  Json params = Json::object();
  const auto& names = param_names(camera.model);
  for (std::size_t i = 0; i < names.size(); ++i)
    params[names[i]] = camera.params[static_cast<Eigen::Index>(i)];
  Json j = Json::object();
  j["model"] = to_string(camera.model);
  j["width"] = camera.width;
  j["height"] = camera.height;
  j["params"] = std::move(params);
  return j;
}

Camera camera_from_json(const Json& json, const std::string& where) {
  JsonObjectReader r(json, where);
  Camera camera;
  camera.model = camera_model_from_string(r.string("model"), r.where("model"));
  for (const char* key : {"width", "height"}) {
    const long long v = r.integer(key);
    if (v <= 0 || v > std::numeric_limits<int>::max())
      throw InputError(r.where(key) + ": must be a positive image size in px, got " +
                       std::to_string(v));
    (std::string(key) == "width" ? camera.width : camera.height) = static_cast<int>(v);
  }
  JsonObjectReader pr = r.object("params");
  const auto& names = param_names(camera.model);
  // Report every missing parameter at once, and the unknown ones next to them: a missing
  // "fx" beside an unknown "fxx" is a typo the user should see in one message.
  std::string missing;
  for (const auto& name : names)
    if (!pr.has(name)) missing += (missing.empty() ? "'" : ", '") + name + "'";
  if (!missing.empty()) {
    std::string unknown;
    const Json& params_json = json.at("params");
    for (auto it = params_json.begin(); it != params_json.end(); ++it) {
      bool known = false;
      for (const auto& name : names) known = known || it.key() == name;
      if (!known) unknown += (unknown.empty() ? "'" : ", '") + it.key() + "'";
    }
    std::string all;
    for (const auto& name : names) all += (all.empty() ? "" : ", ") + name;
    throw InputError(r.where("params") + ": missing parameter(s) " + missing + " of the " +
                     to_string(camera.model) + " model (needs " + all + ")" +
                     (unknown.empty() ? "" : "; unknown field(s) " + unknown));
  }
  camera.params.resize(static_cast<Eigen::Index>(names.size()));
  for (std::size_t i = 0; i < names.size(); ++i)
    camera.params[static_cast<Eigen::Index>(i)] = pr.number(names[i]);
  pr.finish();
  r.finish();
  camera.validate(where);
  return camera;
}

}  // namespace tracemet
