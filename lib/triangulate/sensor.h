// The geometric model of a sheet-of-light sensor: camera, laser plane and linear stage, all in
// the camera frame. This is what a calibration produces and what triangulation consumes.
//
// JSON (the "calibration" object; docs/formats.md):
//   {"schema": "tracemet.calibration/1", "id": "...",
//    "camera": {camera JSON, see camera/camera.h},
//    "laser_plane": {"normal": [nx, ny, nz], "d_mm": d},       // n·p + d = 0, |n| = 1
//    "stage": {"direction": [dx, dy, dz]}}                      // unit n_d, camera frame
// A simulator truth.json ("tracemet.sim_truth/1") holds such an object under "calibration",
// and read_sensor_calibration() accepts either file.
#pragma once

#include <Eigen/Core>
#include <string>

#include "camera/camera.h"
#include "core/json_reader.h"
#include "geometry/plane.h"

namespace tracemet {

struct SheetOfLightSensor {
  std::string id;                 // calibration id (free text or hash)
  Camera camera;
  Plane laser_plane_in_cam;       // n·p + d = 0 in the camera frame, mm
  // Unit direction in the camera frame along which the stage moves the part when its reading
  // increases (seed 000 n_d). A point seen at stage reading d_i is at p_cam - d_i * n_d in the
  // scan frame (= camera frame at stage reading 0), seed 000 eq 17.
  Eigen::Vector3d stage_direction_in_cam = Eigen::Vector3d::UnitY();

  // InputError naming `where` for a non-unit normal/direction, a laser plane that contains
  // the viewing direction (no triangulation possible), or an invalid camera.
  void validate(const std::string& where) const;
};

[[nodiscard]] Json to_json(const SheetOfLightSensor& sensor);
// Reads the calibration object itself (strict: unknown fields are an InputError).
[[nodiscard]] SheetOfLightSensor sensor_from_json(const Json& json, const std::string& where);
// Reads a calibration file or a simulator truth.json (its "calibration" member).
[[nodiscard]] SheetOfLightSensor read_sensor_calibration(const std::string& path);

}  // namespace tracemet
