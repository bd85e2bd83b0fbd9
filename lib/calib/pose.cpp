#include "calib/pose.h"

#include <cmath>

namespace tracemet {
namespace {

// Below this angle the trigonometric ratios use their Taylor series: the first omitted term
// is O(θ⁴) ~ 1e-16 relative, while the closed forms lose digits to cancellation.
constexpr double kSmallAngle = 1e-4;

Eigen::Matrix3d skew(const Eigen::Vector3d& w) {
  Eigen::Matrix3d s;
  s << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return s;
}

// a = sin θ / θ, b = (1 - cos θ) / θ², c = (θ - sin θ) / θ³.
void ratios(double theta, double* a, double* b, double* c) {
  const double t2 = theta * theta;
  if (theta < kSmallAngle) {
    *a = 1 - t2 / 6;
    *b = 0.5 - t2 / 24;
    *c = 1.0 / 6 - t2 / 120;
    return;
  }
  *a = std::sin(theta) / theta;
  *b = (1 - std::cos(theta)) / t2;
  *c = (theta - std::sin(theta)) / (t2 * theta);
}

}  // namespace

Eigen::Matrix3d angle_axis_to_rotation(const Eigen::Vector3d& w) {
  double a, b, c;
  ratios(w.norm(), &a, &b, &c);
  const Eigen::Matrix3d k = skew(w);
  return Eigen::Matrix3d::Identity() + a * k + b * k * k;
}

Eigen::Vector3d rotation_to_angle_axis(const Eigen::Matrix3d& rotation) {
  const Eigen::AngleAxisd aa(rotation);
  return aa.angle() * aa.axis();
}

Eigen::Vector3d transform_point(const Vector6d& pose, const Eigen::Vector3d& p,
                                Eigen::Matrix<double, 3, 6>* d_p_d_pose) {
  const Eigen::Vector3d w = pose.head<3>();
  double a, b, c;
  ratios(w.norm(), &a, &b, &c);
  const Eigen::Matrix3d k = skew(w);
  const Eigen::Matrix3d k2 = k * k;
  const Eigen::Matrix3d r = Eigen::Matrix3d::Identity() + a * k + b * k2;
  if (d_p_d_pose) {
    const Eigen::Matrix3d jr = Eigen::Matrix3d::Identity() - b * k + c * k2;
    d_p_d_pose->leftCols<3>() = -r * skew(p) * jr;
    d_p_d_pose->rightCols<3>().setIdentity();
  }
  return r * p + pose.tail<3>();
}

Eigen::Matrix3d AngleAxisPose::rotation() const { return angle_axis_to_rotation(angle_axis); }

Eigen::Isometry3d AngleAxisPose::isometry() const {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = rotation();
  t.translation() = translation_mm;
  return t;
}

Vector6d AngleAxisPose::to_vector() const {
  Vector6d v;
  v << angle_axis, translation_mm;
  return v;
}

AngleAxisPose AngleAxisPose::from_vector(const Vector6d& v) { return {v.head<3>(), v.tail<3>()}; }

AngleAxisPose AngleAxisPose::from_isometry(const Eigen::Isometry3d& b_from_a) {
  return {rotation_to_angle_axis(b_from_a.linear()), b_from_a.translation()};
}

}  // namespace tracemet
