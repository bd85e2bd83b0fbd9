#include "evaluate/cloud_point_terms.h"

#include <algorithm>

#include "camera/camera.h"
#include "core/error.h"
#include "triangulate/point_uncertainty.h"

namespace tracemet {

CloudPointTerms::CloudPointTerms(const PointCloud& cloud, const SheetOfLightSensor* sensor)
    : cloud_(cloud), sensor_(sensor) {
  const std::size_t n = cloud.xyz.size();
  has_ply_cov_ = cloud.has_covariance();
  has_sigma_ = cloud.sigma_px.size() == n && n > 0;
  has_uv_ = sensor && cloud.u.size() == n && cloud.v.size() == n;
  calibration_term_ = sensor && sensor->covariance.size() > 0;
  n_theta_ = calibration_term_ ? static_cast<int>(sensor->covariance.rows()) : 0;
  random_source_ = has_ply_cov_ ? "ply_covariance" : (sensor && has_sigma_) ? "sigma_px" : "none";
  if (has_uv_) mismatch_done_.assign(n, 0);
}

CloudPointTerms::CameraPoint CloudPointTerms::camera_point(std::size_t i) {
  const Eigen::Vector3d& p = cloud_.xyz[i];
  const Eigen::Vector3d& np = sensor_->laser_plane_in_cam.normal;
  const Eigen::Vector3d& nd = sensor_->stage_direction_in_cam;
  const double d = -(np.dot(p) + sensor_->laser_plane_in_cam.d) / np.dot(nd);
  const CameraPoint c{p + d * nd, d};
  if (has_uv_ && !mismatch_done_[i]) {
    mismatch_done_[i] = 1;
    if (const auto uv = project(sensor_->camera, c.p_in_cam))
      mismatch_px_.push_back((*uv - Eigen::Vector2d(cloud_.u[i], cloud_.v[i])).norm());
  }
  return c;
}

bool CloudPointTerms::random_covariance(std::size_t i, Eigen::Matrix3d* covariance) {
  if (has_ply_cov_) {
    *covariance = unpack_covariance(cloud_.covariance_mm2[i]);
    if (has_uv_) (void)camera_point(i);
    return true;
  }
  if (!sensor_) return false;
  const CameraPoint c = camera_point(i);
  if (!has_sigma_) return false;
  *covariance = Eigen::Matrix3d::Zero();
  if (!random_point_covariance_at(*sensor_, c.p_in_cam, cloud_.sigma_px[i], 0.0, covariance)) {
    record_failure(i);
    return false;
  }
  return true;
}

bool CloudPointTerms::calibration_jacobian(std::size_t i,
                                           Eigen::Matrix<double, 3, Eigen::Dynamic>* jacobian) {
  if (!calibration_term_) return false;
  const CameraPoint c = camera_point(i);
  const auto jac = point_jacobian_at(*sensor_, c.p_in_cam, c.stage_position_mm, true);
  if (!jac) {
    record_failure(i);
    return false;
  }
  *jacobian = jac->d_p_d_sensor;
  return true;
}

void CloudPointTerms::record_failure(std::size_t i) {
  if (failed_.empty()) failed_.assign(cloud_.xyz.size(), 0);
  if (!failed_[i]) ++jacobian_failures_;
  failed_[i] = 1;
}

double CloudPointTerms::finish(const std::string& what, double max_stripe_mismatch_px) {
  if (jacobian_failures_ > 0)
    throw NumericalError(what + ": " + std::to_string(jacobian_failures_) +
                         " fitted points cannot be differentiated with the calibration (they do "
                         "not triangulate with it)");
  if (mismatch_px_.empty()) return -1.0;
  std::vector<double> m = mismatch_px_;
  const std::size_t mid = m.size() / 2;
  std::nth_element(m.begin(), m.begin() + mid, m.end());
  const double median = m[mid];
  if (median > max_stripe_mismatch_px)
    throw InputError(what + ": the calibration '" + sensor_->id +
                     "' does not reproduce the cloud: its points re-project a median " +
                     std::to_string(median) +
                     " px from their recorded stripe positions (limit max_stripe_mismatch_px = " +
                     std::to_string(max_stripe_mismatch_px) +
                     "); give the calibration the cloud was reconstructed with");
  return median;
}

}  // namespace tracemet
