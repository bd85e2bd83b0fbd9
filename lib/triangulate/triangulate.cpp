#include "triangulate/triangulate.h"

#include <cmath>

#include "core/error.h"

namespace tracemet {

void TriangulationOptions::validate() const {
  require(back_project.max_iterations > 0, "triangulation options",
          "back_project.max_iterations must be > 0");
  require(back_project.tolerance_px > 0, "triangulation options",
          "back_project.tolerance_px must be > 0");
  require(min_ray_plane_cos >= 0 && min_ray_plane_cos < 1, "triangulation options",
          "min_ray_plane_cos must be in [0, 1)");
}

std::optional<Eigen::Vector3d> triangulate_pixel(const SheetOfLightSensor& sensor,
                                                 const Eigen::Vector2d& uv_px,
                                                 const TriangulationOptions& options) {
  const std::optional<Ray> ray = back_project(sensor.camera, uv_px, options.back_project);
  if (!ray) return std::nullopt;
  const Plane& plane = sensor.laser_plane_in_cam;
  const double cos_angle = plane.normal.dot(ray->direction);
  if (std::abs(cos_angle) < options.min_ray_plane_cos) return std::nullopt;
  const double t = -(plane.normal.dot(ray->origin) + plane.d) / cos_angle;
  // Telecentric rays start in the plane z = 0 and extend both ways (the camera frame origin
  // along z is arbitrary, seed 000 §4.2); central rays only forwards.
  if (!sensor.camera.is_telecentric() && t <= 0) return std::nullopt;
  return ray->origin + t * ray->direction;
}

}  // namespace tracemet
