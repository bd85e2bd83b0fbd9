// Internal to lib/calib (.cpp files that already use Ceres): the solver set-up and the camera of a
// parameter block, shared by the camera refinement (camera_refinement.cpp), the reprojection cost
// (reprojection_cost.cpp) and the stage-direction calibration (stage_direction.cpp).
#pragma once

#include <ceres/solver.h>

#include <Eigen/Core>

#include "camera/camera.h"

namespace tracemet::calib_detail {

// Levenberg-Marquardt with the given limits (ceres::Solver::Options fields of the same names),
// one thread (deterministic results) and no logging.
inline ceres::Solver::Options lm_options(ceres::LinearSolverType linear_solver, int max_iterations,
                                         double function_tolerance, double gradient_tolerance,
                                         double parameter_tolerance) {
  ceres::Solver::Options o;
  o.linear_solver_type = linear_solver;
  o.max_num_iterations = max_iterations;
  o.function_tolerance = function_tolerance;
  o.gradient_tolerance = gradient_tolerance;
  o.parameter_tolerance = parameter_tolerance;
  o.num_threads = 1;
  o.logging_type = ceres::SILENT;
  o.minimizer_progress_to_stdout = false;
  return o;
}

// The camera whose params are the first num_params(model) values of a parameter block.
inline Camera camera_from_block(CameraModel model, int width, int height, const double* params) {
  Camera camera;
  camera.model = model;
  camera.width = width;
  camera.height = height;
  camera.params = Eigen::Map<const Eigen::VectorXd>(params, num_params(model));
  return camera;
}

}  // namespace tracemet::calib_detail
