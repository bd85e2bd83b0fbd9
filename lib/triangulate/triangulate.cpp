#include "triangulate/triangulate.h"

#include <cmath>

#include "core/error.h"

namespace tracemet {

void TriangulationOptions::validate() const {
  back_project.validate("triangulation options: back_project");
  require(min_ray_plane_cos >= 0 && min_ray_plane_cos < 1, "triangulation options",
          "min_ray_plane_cos must be in [0, 1)");
}

std::optional<Eigen::Vector3d> triangulate_pixel(const SheetOfLightSensor& sensor,
                                                 const Eigen::Vector2d& uv_px,
                                                 const TriangulationOptions& options) {
  const std::optional<Ray> ray = back_project(sensor.camera, uv_px, options.back_project);
  if (!ray) return std::nullopt;
  const std::optional<double> t =
      intersect(*ray, sensor.laser_plane_in_cam, options.min_ray_plane_cos);
  if (!t) return std::nullopt;
  // Telecentric rays start in the plane z = 0 and extend both ways (the camera frame origin
  // along z is arbitrary, seed 000 §4.2); central rays only forwards.
  if (!sensor.camera.is_telecentric() && *t <= 0) return std::nullopt;
  return ray->at(*t);
}

}  // namespace tracemet
