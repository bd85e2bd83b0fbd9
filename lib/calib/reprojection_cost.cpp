#include "calib/reprojection_cost.h"

#include "calib/ceres_setup.h"
#include "calib/pose.h"

namespace tracemet {

ReprojectionCost::ReprojectionCost(CameraModel model, int width, int height,
                                   const Eigen::Vector3d& p_in_target,
                                   const Eigen::Vector2d& uv_observed_px, double sigma_px)
    : model_(model),
      width_(width),
      height_(height),
      p_in_target_(p_in_target),
      uv_observed_px_(uv_observed_px),
      inv_sigma_(1.0 / sigma_px) {
  set_num_residuals(2);
  mutable_parameter_block_sizes()->push_back(num_params(model));
  mutable_parameter_block_sizes()->push_back(6);
}

bool ReprojectionCost::Evaluate(double const* const* parameters, double* residuals,
                                double** jacobians) const {
  const int n = num_params(model_);
  const Camera camera = calib_detail::camera_from_block(model_, width_, height_, parameters[0]);
  const Vector6d pose = Eigen::Map<const Vector6d>(parameters[1]);

  const bool want_cam = jacobians && jacobians[0];
  const bool want_pose = jacobians && jacobians[1];
  Eigen::Matrix<double, 3, 6> d_p_d_pose;
  const Eigen::Vector3d p_in_cam =
      transform_point(pose, p_in_target_, want_pose ? &d_p_d_pose : nullptr);
  Eigen::Matrix<double, 2, 3> d_uv_d_point;
  Eigen::Matrix<double, 2, Eigen::Dynamic> d_uv_d_params;
  const auto uv = project(camera, p_in_cam, want_pose ? &d_uv_d_point : nullptr,
                          want_cam ? &d_uv_d_params : nullptr);
  if (!uv) return false;

  Eigen::Map<Eigen::Vector2d> r(residuals);
  r = (*uv - uv_observed_px_) * inv_sigma_;
  // Ceres Jacobians are row-major: rows = residuals, columns = block parameters.
  using RowMajor2X = Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor>;
  if (want_cam) {
    Eigen::Map<RowMajor2X> j_cam(jacobians[0], 2, n);
    j_cam = d_uv_d_params * inv_sigma_;
  }
  if (want_pose) {
    Eigen::Map<Eigen::Matrix<double, 2, 6, Eigen::RowMajor>> j_pose(jacobians[1]);
    j_pose = (d_uv_d_point * d_p_d_pose) * inv_sigma_;
  }
  return true;
}

}  // namespace tracemet
