// The reprojection residual of one target point, as a Ceres cost function. Used by
// intrinsics.cpp and by the tests (which link Ceres themselves); everything else in lib/calib
// is Ceres-free at its interface.
//
//   residual (2) = (project(camera, R(ω) X + t) - uv_observed) / sigma_px      (dimensionless)
//   parameter blocks: [0] camera params (num_params(model), camera.h storage order),
//                     [1] pose [ω, t] (6, calib/pose.h)
// Jacobians are analytic: camera.h's d_uv_d_params and d_uv_d_point chained with the pose
// Jacobian of transform_point(). Evaluate returns false (Ceres then shortens the step) where
// project() has no value: point behind the camera or outside the model's one-to-one region.
#pragma once

#include <ceres/cost_function.h>

#include <Eigen/Core>

#include "camera/camera.h"

namespace tracemet {

class ReprojectionCost final : public ceres::CostFunction {
 public:
  // `sigma_px` > 0 (the detection prior); width/height only fill the Camera passed to project().
  ReprojectionCost(CameraModel model, int width, int height, const Eigen::Vector3d& p_in_target,
                   const Eigen::Vector2d& uv_observed_px, double sigma_px);

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  CameraModel model_;
  int width_, height_;
  Eigen::Vector3d p_in_target_;
  Eigen::Vector2d uv_observed_px_;
  double inv_sigma_;
};

}  // namespace tracemet
