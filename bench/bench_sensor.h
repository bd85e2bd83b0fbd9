// The sensor of the benchmark programs: a simulator preset's true sensor with a Table 1-like
// joint covariance (seed 000), so that every uncertainty path has work to do.
#pragma once

#include <cmath>
#include <string>

#include "acquire/sim/sim_config.h"
#include "triangulate/sensor.h"

namespace tracemet::bench {

// u(m) from u(M) = 2e-6 (1 % of 1 % of each camera parameter), rank-2 unit-vector blocks with
// σ ≈ 3e-4 (laser plane) / 1e-4 (stage), d_p 1 µm.
inline SheetOfLightSensor bench_sensor(const std::string& preset) {
  SheetOfLightSensor s =
      sensor_from_json(sim::truth_calibration_json(sim::preset_sim_config(preset)), preset);
  const int n_cam = num_params(s.camera.model);
  s.covariance = Eigen::MatrixXd::Zero(n_cam + 7, n_cam + 7);
  for (int i = 0; i < n_cam; ++i)
    s.covariance(i, i) = 1e-2 * std::pow(1e-2 * s.camera.params[i], 2) + 1e-14;
  const Eigen::Vector3d& np = s.laser_plane_in_cam.normal;
  const Eigen::Vector3d& nd = s.stage_direction_in_cam;
  s.covariance.block<3, 3>(n_cam, n_cam) =
      1e-7 * (Eigen::Matrix3d::Identity() - np * np.transpose());
  s.covariance(n_cam + 3, n_cam + 3) = 1e-6;
  s.covariance.block<3, 3>(n_cam + 4, n_cam + 4) =
      1e-8 * (Eigen::Matrix3d::Identity() - nd * nd.transpose());
  return s;
}

}  // namespace tracemet::bench
