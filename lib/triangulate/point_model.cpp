#include "triangulate/point_model.h"

#include <ceres/jet.h>

#include <Eigen/Dense>
#include <cmath>

#include "core/error.h"

namespace tracemet {
namespace {

// Newton undistortion: the values stop at this reprojection residual (back_project's default),
// then kExtraSteps more steps make the Jets' derivative parts those of the converged solution
// (one step for first derivatives, one more for the second derivatives of the nested Jets).
constexpr double kNewtonTolerancePx = 1e-10;
constexpr int kExtraSteps = 2;
constexpr int kMaxNewtonSteps = 30;

inline double value_of(double x) { return x; }
template <typename S, int N>
double value_of(const ceres::Jet<S, N>& j) {
  return value_of(j.a);
}

// Forward camera models on the undistorted point (x, y): telecentric (x, y) in mm in the camera
// frame, central (x, y) = (X/Z, Y/Z). Same formulas as camera.cpp (OpenCV's order for the
// central ones). Returns false at a non-positive radial factor or behind a tilted sensor.
template <typename T>
bool telecentric_forward(const T* c, const T& x, const T& y, T* uv) {
  const T xu = x - c[5];
  const T yu = y - c[6];
  const T r2 = xu * xu + yu * yu;
  const T s = T(1.0) + c[3] * r2 + c[4] * r2 * r2;
  uv[0] = c[0] * (c[5] + xu * s) + c[1];
  uv[1] = c[0] * (c[6] + yu * s) + c[2];
  return value_of(s) > 0;
}

// OpenCV computeTiltProjectionMatrix, row-major 3x3.
template <typename T>
void tilt_matrix(const T& tau_x, const T& tau_y, T* m) {
  using std::cos;
  using std::sin;
  const T cx = cos(tau_x), sx = sin(tau_x), cy = cos(tau_y), sy = sin(tau_y);
  // rot_xy = rot_y * rot_x with rot_x = [1 0 0; 0 cx sx; 0 -sx cx], rot_y = [cy 0 -sy; 0 1 0;
  // sy 0 cy].
  const T r[9] = {cy, sy * sx, -sy * cx, T(0.0), cx, sx, sy, -cy * sx, cy * cx};
  // proj_z = [r22 0 -r02; 0 r22 -r12; 0 0 1]; tilt = proj_z * rot_xy.
  const T p[9] = {r[8], T(0.0), -r[2], T(0.0), r[8], -r[5], T(0.0), T(0.0), T(1.0)};
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k)
      m[3 * i + k] = p[3 * i] * r[k] + p[3 * i + 1] * r[3 + k] + p[3 * i + 2] * r[6 + k];
}

template <typename T>
bool central_forward(const T* c, bool tilted, const T& x, const T& y, T* uv) {
  const T r2 = x * x + y * y;
  const T r4 = r2 * r2;
  const T r6 = r4 * r2;
  const T a1 = T(2.0) * x * y;
  const T a2 = r2 + T(2.0) * x * x;
  const T a3 = r2 + T(2.0) * y * y;
  const T cdist = T(1.0) + c[4] * r2 + c[5] * r4 + c[8] * r6;
  T xt = x * cdist + c[6] * a1 + c[7] * a2;
  T yt = y * cdist + c[6] * a3 + c[7] * a1;
  bool in_front = true;
  if (tilted) {
    T m[9];
    tilt_matrix(c[9], c[10], m);
    const T w0 = m[0] * xt + m[1] * yt + m[2];
    const T w1 = m[3] * xt + m[4] * yt + m[5];
    const T w2 = m[6] * xt + m[7] * yt + m[8];
    in_front = value_of(w2) > 0;
    xt = w0 / w2;
    yt = w1 / w2;
  }
  uv[0] = xt * c[0] + c[2];
  uv[1] = yt * c[1] + c[3];
  return value_of(cdist) > 0 && in_front;
}

template <typename T>
bool forward(CameraModel model, const T* c, const T& x, const T& y, T* uv) {
  if (model == CameraModel::kTelecentric) return telecentric_forward(c, x, y, uv);
  return central_forward(c, model == CameraModel::kScheimpflug, x, y, uv);
}

// d(uv)/d(x, y) at the values of the inputs, by a local 2-component Jet.
template <typename T>
bool forward_jacobian(CameraModel model, const T* c, int n_cam, double x, double y,
                      Eigen::Matrix2d* j) {
  using J2 = ceres::Jet<double, 2>;
  J2 cj[11];
  for (int i = 0; i < n_cam; ++i) cj[i] = J2(value_of(c[i]));
  J2 uv[2];
  const bool ok = forward(model, cj, J2(x, 0), J2(y, 1), uv);
  *j << uv[0].v[0], uv[0].v[1], uv[1].v[0], uv[1].v[1];
  return ok;
}

// The undistorted point of pixel uv (see the header comment), false if Newton fails.
template <typename T>
bool undistort(CameraModel model, const T* c, const T* uv, T* x, T* y) {
  const int n_cam = num_params(model);
  // Distortion-free initial guess, as a constant (the Newton steps carry the derivatives).
  double x0, y0;
  if (model == CameraModel::kTelecentric) {
    x0 = (value_of(uv[0]) - value_of(c[1])) / value_of(c[0]);
    y0 = (value_of(uv[1]) - value_of(c[2])) / value_of(c[0]);
  } else {
    x0 = (value_of(uv[0]) - value_of(c[2])) / value_of(c[0]);
    y0 = (value_of(uv[1]) - value_of(c[3])) / value_of(c[1]);
    if (model == CameraModel::kScheimpflug) {
      double m[9];
      tilt_matrix(value_of(c[9]), value_of(c[10]), m);
      const Eigen::Matrix3d tilt = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(m);
      const Eigen::Vector3d q = tilt.inverse() * Eigen::Vector3d(x0, y0, 1.0);
      if (!(q.z() > 0)) return false;
      x0 = q.x() / q.z();
      y0 = q.y() / q.z();
    }
  }
  *x = T(x0);
  *y = T(y0);
  int extra = 0;
  for (int step = 0; step < kMaxNewtonSteps; ++step) {
    T f[2];
    const bool valid = forward(model, c, *x, *y, f);
    const T r0 = uv[0] - f[0];
    const T r1 = uv[1] - f[1];
    const bool converged = std::hypot(value_of(r0), value_of(r1)) < kNewtonTolerancePx;
    Eigen::Matrix2d j;
    forward_jacobian(model, c, n_cam, value_of(*x), value_of(*y), &j);
    const double det = j.determinant();
    if (converged) {
      // Outside the one-to-one region the pixel has another preimage: refuse (camera.h).
      if (!valid || !(det > 0)) return false;
      if (extra++ == kExtraSteps) return true;
    }
    if (!std::isfinite(det) || det == 0) return false;
    const Eigen::Matrix2d ji = j.inverse();
    *x = *x + T(ji(0, 0)) * r0 + T(ji(0, 1)) * r1;
    *y = *y + T(ji(1, 0)) * r0 + T(ji(1, 1)) * r1;
  }
  return false;
}

// P in the scan frame from (u, v), reading d and the sensor parameters θ (storage order).
template <typename T>
bool scan_point(CameraModel model, const T* uv, const T& d, const T* theta, T* p) {
  using std::sqrt;
  const int n_cam = num_params(model);
  const T* plane = theta + n_cam;
  const T* stage = plane + 4;
  T x, y;
  if (!undistort(model, theta, uv, &x, &y)) return false;
  const T n_norm = sqrt(plane[0] * plane[0] + plane[1] * plane[1] + plane[2] * plane[2]);
  const T nx = plane[0] / n_norm, ny = plane[1] / n_norm, nz = plane[2] / n_norm;
  T pc[3];
  if (model == CameraModel::kTelecentric) {
    // Seed 000 eq 16 with a general plane: the ray (x, y, ·) parallel to z.
    pc[0] = x;
    pc[1] = y;
    pc[2] = -(nx * x + ny * y + plane[3]) / nz;
  } else {
    // Ray t·(x, y, 1) from the projection centre; n·(t r) + d_p = 0.
    const T t = -plane[3] / (nx * x + ny * y + nz);
    if (!(value_of(t) > 0)) return false;
    pc[0] = t * x;
    pc[1] = t * y;
    pc[2] = t;
  }
  const T d_norm = sqrt(stage[0] * stage[0] + stage[1] * stage[1] + stage[2] * stage[2]);
  for (int k = 0; k < 3; ++k) p[k] = pc[k] - d * stage[k] / d_norm;  // seed 000 eq 17
  return true;
}

struct PointFunctor {
  CameraModel model;
  template <typename T>
  bool operator()(const T* x, T* y) const {
    return scan_point(model, x, x[2], x + 3, y);
  }
};

struct PointPairFunctor {
  CameraModel model;
  template <typename T>
  bool operator()(const T* x, T* y) const {
    using std::sqrt;
    T p1[3], p2[3];
    if (!scan_point(model, x, x[2], x + 6, p1)) return false;
    if (!scan_point(model, x + 3, x[5], x + 6, p2)) return false;
    for (int k = 0; k < 3; ++k) y[k] = p1[k] - p2[k];
    y[3] = sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2]);
    return true;
  }
};

uncertainty::JointInput stripe_block(const std::string& name, const std::string& u_name,
                                     const std::string& v_name, const PointObservation& o) {
  uncertainty::JointInput b;
  b.name = name;
  b.component_names = {u_name, v_name};
  b.estimates = o.uv_px;
  b.covariance = o.uv_covariance_px2;
  return b;
}

uncertainty::JointInput calibration_block(const SheetOfLightSensor& sensor,
                                          const PointUncertaintyOptions& options) {
  uncertainty::JointInput b;
  b.name = "calibration";
  b.component_names = sensor_parameter_names(sensor.camera.model);
  b.estimates = sensor_parameter_vector(sensor);
  const auto n = static_cast<Eigen::Index>(b.component_names.size());
  if (options.calibration && sensor.covariance.size() > 0)
    b.covariance = sensor.covariance;
  else
    b.covariance = Eigen::MatrixXd::Zero(n, n);
  return b;
}

}  // namespace

Eigen::VectorXd sensor_parameter_vector(const SheetOfLightSensor& sensor) {
  const int n_cam = num_params(sensor.camera.model);
  Eigen::VectorXd theta(n_cam + 7);
  theta.head(n_cam) = sensor.camera.params;
  theta.segment<3>(n_cam) = sensor.laser_plane_in_cam.normal;
  theta[n_cam + 3] = sensor.laser_plane_in_cam.d;
  theta.tail<3>() = sensor.stage_direction_in_cam;
  return theta;
}

std::vector<std::string> point_model_input_names(CameraModel model) {
  std::vector<std::string> names = {"u_px", "v_px", "stage_position_mm"};
  for (const auto& n : sensor_parameter_names(model)) names.push_back(n);
  return names;
}

uncertainty::Model point_model(CameraModel model) {
  return uncertainty::Model(point_model_input_names(model), {"x_mm", "y_mm", "z_mm"},
                            PointFunctor{model});
}

uncertainty::InputSet point_inputs(const SheetOfLightSensor& sensor,
                                   const PointObservation& observation,
                                   const PointUncertaintyOptions& options) {
  options.validate();
  uncertainty::InputSet inputs;
  inputs.add(stripe_block("stripe_position", "u_px", "v_px", observation));
  inputs.add(uncertainty::normal_input("stage_position_mm", observation.stage_position_mm,
                                       options.stage_position_u_mm));
  inputs.add(calibration_block(sensor, options));
  return inputs;
}

std::vector<std::string> point_pair_model_input_names(CameraModel model) {
  std::vector<std::string> names = {"u1_px", "v1_px", "stage_position1_mm",
                                    "u2_px", "v2_px", "stage_position2_mm"};
  for (const auto& n : sensor_parameter_names(model)) names.push_back(n);
  return names;
}

uncertainty::Model point_pair_model(CameraModel model) {
  return uncertainty::Model(point_pair_model_input_names(model),
                            {"dx_mm", "dy_mm", "dz_mm", "distance_mm"}, PointPairFunctor{model});
}

uncertainty::InputSet point_pair_inputs(const SheetOfLightSensor& sensor,
                                        const PointObservation& first,
                                        const PointObservation& second,
                                        const PointUncertaintyOptions& options) {
  options.validate();
  uncertainty::InputSet inputs;
  inputs.add(stripe_block("stripe_position1", "u1_px", "v1_px", first));
  inputs.add(uncertainty::normal_input("stage_position1_mm", first.stage_position_mm,
                                       options.stage_position_u_mm));
  inputs.add(stripe_block("stripe_position2", "u2_px", "v2_px", second));
  inputs.add(uncertainty::normal_input("stage_position2_mm", second.stage_position_mm,
                                       options.stage_position_u_mm));
  // One frame, one reading: the same error in both.
  if (first.frame >= 0 && first.frame == second.frame && options.stage_position_u_mm > 0)
    inputs.set_correlation("stage_position1_mm", "stage_position2_mm", 1.0);
  inputs.add(calibration_block(sensor, options));
  return inputs;
}

}  // namespace tracemet
