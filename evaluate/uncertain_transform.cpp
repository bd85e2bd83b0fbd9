#include "evaluate/uncertain_transform.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <cmath>
#include <sstream>

#include "core/error.h"

namespace tracemet {
namespace {

// Rotations read from files: entries printed with 7 significant digits are within ~1e-7.
constexpr double kFileRotationTolerance = 1e-6;

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle == 0.0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(3);
  s << v;
  return s.str();
}

}  // namespace

Eigen::Isometry3d perturbed(const Eigen::Isometry3d& b_from_a, const Vector6d& delta) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = exp_so3(delta.head<3>()) * b_from_a.linear();
  t.translation() = b_from_a.translation() + delta.tail<3>();
  return t;
}

Vector6d pose_difference(const Eigen::Isometry3d& b_from_a, const Eigen::Isometry3d& reference) {
  const Eigen::AngleAxisd aa(Eigen::Matrix3d(b_from_a.linear() * reference.linear().transpose()));
  Vector6d d;
  d << aa.angle() * aa.axis(), b_from_a.translation() - reference.translation();
  return d;
}

Vector6d pose_difference_about(const Eigen::Isometry3d& to, const Eigen::Isometry3d& from,
                               const Eigen::Vector3d& centre) {
  const Eigen::Isometry3d d = to * from.inverse();
  const Eigen::AngleAxisd aa(Eigen::Matrix3d(d.linear()));
  Vector6d x;
  x << aa.angle() * aa.axis(), d.translation() - centre + d.linear() * centre;
  return x;
}

Matrix6d covariance_about_origin(const Matrix6d& covariance_about_centre,
                                 const Eigen::Isometry3d& b_from_a, const Eigen::Vector3d& centre) {
  const Eigen::Vector3d r = b_from_a.translation() - centre;
  Matrix6d J = Matrix6d::Identity();
  // δt = δ + ω × r = δ − [r]× ω
  J.block<3, 3>(3, 0) << 0, r.z(), -r.y(), -r.z(), 0, r.x(), r.y(), -r.x(), 0;
  return J * covariance_about_centre * J.transpose();
}

Matrix6d product_jacobian_left(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  Matrix6d j = Matrix6d::Identity();
  j.bottomLeftCorner<3, 3>() = -skew(a.linear() * b.translation());
  return j;
}

Matrix6d product_jacobian_right(const Eigen::Isometry3d& a) {
  Matrix6d j = Matrix6d::Zero();
  j.topLeftCorner<3, 3>() = a.linear();
  j.bottomRightCorner<3, 3>() = a.linear();
  return j;
}

Matrix6d inverse_jacobian(const Eigen::Isometry3d& a) {
  const Eigen::Matrix3d rt = a.linear().transpose();
  Matrix6d j = Matrix6d::Zero();
  j.topLeftCorner<3, 3>() = -rt;
  j.bottomLeftCorner<3, 3>() = -rt * skew(a.translation());
  j.bottomRightCorner<3, 3>() = -rt;
  return j;
}

UncertainTransform compose(const UncertainTransform& c_from_b, const UncertainTransform& b_from_a) {
  const Matrix6d jl = product_jacobian_left(c_from_b.value, b_from_a.value);
  const Matrix6d jr = product_jacobian_right(c_from_b.value);
  UncertainTransform out;
  out.value = c_from_b.value * b_from_a.value;
  out.covariance = jl * c_from_b.covariance * jl.transpose() +
                   jr * b_from_a.covariance * jr.transpose();
  out.covariance = 0.5 * (out.covariance + out.covariance.transpose());
  return out;
}

UncertainTransform inverse(const UncertainTransform& b_from_a) {
  const Matrix6d j = inverse_jacobian(b_from_a.value);
  UncertainTransform out;
  out.value = b_from_a.value.inverse();
  out.covariance = j * b_from_a.covariance * j.transpose();
  out.covariance = 0.5 * (out.covariance + out.covariance.transpose());
  return out;
}

void check_uncertain_transform(const UncertainTransform& t, double rotation_tolerance,
                               const std::string& where) {
  const Eigen::Matrix3d r = t.value.linear();
  if (!r.allFinite() || !t.value.translation().allFinite())
    throw InputError(where + ": the transform has a non-finite entry");
  const double orth = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orth > rotation_tolerance)
    throw InputError(where + ": the rotation is not orthonormal (largest |RᵀR − I| entry " +
                     fmt(orth) + ", tolerance " + fmt(rotation_tolerance) + ")");
  if (r.determinant() < 0)
    throw InputError(where + ": the rotation is a reflection (det R = −1): a left-handed frame");
  const Matrix6d& c = t.covariance;
  if (!c.allFinite()) throw InputError(where + ": the covariance has a non-finite entry");
  const double scale = std::max(c.cwiseAbs().maxCoeff(), 1e-300);
  if ((c - c.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale)
    throw InputError(where + ": the covariance is not symmetric");
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(c);
  if (eig.eigenvalues()(0) < -1e-9 * scale)
    throw InputError(where + ": the covariance is not positive semi-definite (eigenvalue " +
                     fmt(eig.eigenvalues()(0)) + ")");
}

UncertainTransform uncertain_transform_from_json(const Json& json, const std::string& where,
                                                 bool covariance_required) {
  JsonObjectReader r(json, where);
  UncertainTransform t;
  const Eigen::Matrix3d rotation = r.matrix("rotation", 3, 3);
  t.value.translation() = r.vector3("translation_mm");
  if (covariance_required || r.has("covariance_rad_mm"))
    t.covariance = r.matrix("covariance_rad_mm", 6, 6);
  r.finish();
  t.value.linear() = rotation;
  check_uncertain_transform(t, kFileRotationTolerance, where);
  // The nearest rotation (polar decomposition); a no-op for exactly orthonormal input.
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(rotation, Eigen::ComputeFullU | Eigen::ComputeFullV);
  t.value.linear() = svd.matrixU() * svd.matrixV().transpose();
  return t;
}

Json to_json(const UncertainTransform& t) {
  return {{"rotation", matrix_to_json(t.value.linear())},
          {"translation_mm", to_json(Eigen::Vector3d(t.value.translation()))},
          {"covariance_rad_mm", matrix_to_json(t.covariance)}};
}

}  // namespace tracemet
