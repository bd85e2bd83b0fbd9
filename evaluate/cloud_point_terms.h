// The per-point inputs that an evaluation of a reconstructed cloud propagates (step heights,
// spheres): each point's random covariance V_i, mm² (the PLY's cxx..czz, else from its sigma_px
// through the calibration's Jacobian), its Jacobian ∂p_i/∂θ with respect to the sensor
// parameters (only with a calibration that has a covariance), and the check that the
// calibration reproduces the cloud's recorded stripe positions (u, v), i.e. that it is the
// calibration the cloud was reconstructed with.
//
// A scan-frame point p came from the camera point p + d·n_d, d the stage reading at which p lay
// in the laser sheet (seed 000 eq 17 inverted).
//
// Failure modes: finish() throws NumericalError when some points could not be differentiated
// with the calibration, and InputError when the median stripe mismatch exceeds the limit.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "geometry/point_cloud.h"
#include "triangulate/sensor.h"

namespace tracemet {

class CloudPointTerms {
 public:
  // `sensor` may be null: no sigma_px covariances, no calibration term, no mismatch check.
  // Both references must outlive this object.
  CloudPointTerms(const PointCloud& cloud, const SheetOfLightSensor* sensor);

  // "ply_covariance", "sigma_px" or "none".
  [[nodiscard]] const std::string& random_source() const { return random_source_; }
  // The sensor has a covariance: calibration_jacobian() is filled.
  [[nodiscard]] bool calibration_term() const { return calibration_term_; }
  [[nodiscard]] int calibration_parameters() const { return n_theta_; }

  // Point i: its random covariance into *covariance (false: none), ∂p/∂θ into *jacobian (3 × N,
  // with the calibration term; left untouched and false returned otherwise or on failure, which
  // finish() reports, counting each failed point once however often it is asked for). Records
  // the stripe mismatch of point i.
  bool random_covariance(std::size_t i, Eigen::Matrix3d* covariance);
  bool calibration_jacobian(std::size_t i, Eigen::Matrix<double, 3, Eigen::Dynamic>* jacobian);

  // Throws as described above; `what` names the evaluation ("step evaluation"). Returns the
  // median stripe mismatch, px, or -1 when it was not checked.
  double finish(const std::string& what, double max_stripe_mismatch_px);

 private:
  struct CameraPoint {
    Eigen::Vector3d p_in_cam;
    double stage_position_mm;
  };
  CameraPoint camera_point(std::size_t i);
  void record_failure(std::size_t i);

  const PointCloud& cloud_;
  const SheetOfLightSensor* sensor_;
  bool has_ply_cov_ = false, has_sigma_ = false, has_uv_ = false, calibration_term_ = false;
  int n_theta_ = 0;
  std::string random_source_ = "none";
  std::vector<double> mismatch_px_;
  std::vector<char> mismatch_done_;
  std::size_t jacobian_failures_ = 0;  // distinct points
  std::vector<char> failed_;           // per point, allocated at the first failure
};

}  // namespace tracemet
