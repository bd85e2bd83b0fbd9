// Sheet-of-light triangulation: a stripe pixel's viewing ray intersected with the laser plane
// (seed 000 eq 16 for telecentric, seed 003 eq 20 / seed 004 eq 3.18 for pinhole and tilted
// cameras), and the mosaic into the scan frame by the stage motion, P_w = P_c − d_i·n_d
// (seed 000 eq 17). The scan frame is the camera frame at stage reading 0.
#pragma once

#include <Eigen/Core>
#include <optional>

#include "camera/camera.h"
#include "triangulate/sensor.h"

namespace tracemet {

struct TriangulationOptions {
  BackProjectOptions back_project;
  // Rays meeting the laser plane at a grazing angle (|cos| between ray and plane normal below
  // this) are rejected: their depth is ill-conditioned.
  double min_ray_plane_cos = 0.05;
  void validate() const;  // InputError naming the option
};

// Point in the camera frame (mm) where the viewing ray of full-sensor pixel `uv_px` meets the
// laser plane; nullopt when back-projection fails, the ray is (nearly) parallel to the plane
// (|cos| < min_ray_plane_cos) or the intersection lies behind a central camera.
[[nodiscard]] std::optional<Eigen::Vector3d> triangulate_pixel(
    const SheetOfLightSensor& sensor, const Eigen::Vector2d& uv_px,
    const TriangulationOptions& options = {});

// Seed 000 eq 17: the point seen at stage reading d (mm) expressed in the scan frame.
[[nodiscard]] inline Eigen::Vector3d scan_from_cam_at(const SheetOfLightSensor& sensor,
                                                      const Eigen::Vector3d& p_in_cam,
                                                      double stage_position_mm) {
  return p_in_cam - stage_position_mm * sensor.stage_direction_in_cam;
}

}  // namespace tracemet
