// The geometric model of a sheet-of-light sensor: camera, laser plane and linear stage, all in
// the camera frame. This is what a calibration produces and what triangulation consumes.
//
// JSON (the "calibration" object; docs/formats.md):
//   {"schema": "tracemet.calibration/1", "id": "...",
//    "camera": {camera JSON, see camera/camera.h},
//    "laser_plane": {"normal": [nx, ny, nz], "d_mm": d},       // n·p + d = 0, |n| = 1
//    "stage": {"direction": [dx, dy, dz]},                      // unit n_d, camera frame
//    "covariance": {"parameters": [names], "matrix": [[...]]},  // optional, see below
//    "provenance": {...}}                                        // optional, free-form object
// A simulator truth.json ("tracemet.sim_truth/1" of a scan, "tracemet.calibration_set_truth/1"
// of a calibration set) holds such an object under "calibration", and
// read_sensor_calibration() accepts either file.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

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
  // Joint covariance of all parameters in sensor_parameter_names() order, as the calibration
  // estimated it; empty = unknown (a simulator truth, a hand-made file). Units: each
  // parameter's own (px, mm, 1/mm², rad, unitless). The unit-vector blocks are rank-deficient
  // (n·δn = 0). Cross-blocks between parts calibrated one after the other hold what that
  // calibration propagated (the laser plane's dependence on the camera, ...), else zero.
  Eigen::MatrixXd covariance;
  // Where the calibration came from (tracemet calibrate: image hashes, target certificate,
  // RMS residuals, views, date, software); stored and written back verbatim.
  Json provenance = Json::object();

  // InputError naming `where` for a non-unit normal/direction, a laser plane that contains
  // the viewing direction (no triangulation possible), an invalid camera, or a covariance of
  // the wrong size, not symmetric or with a negative variance.
  void validate(const std::string& where) const;
};

// The covariance's parameter order: "camera.<name>" for every camera parameter (camera.h
// storage order), then "laser_plane.nx", "laser_plane.ny", "laser_plane.nz",
// "laser_plane.d_mm", "stage.dx", "stage.dy", "stage.dz".
[[nodiscard]] std::vector<std::string> sensor_parameter_names(CameraModel model);
// Index of the first laser-plane / stage parameter in that order.
[[nodiscard]] int laser_plane_parameter_index(CameraModel model);
[[nodiscard]] int stage_parameter_index(CameraModel model);

[[nodiscard]] Json to_json(const SheetOfLightSensor& sensor);
// Reads the calibration object itself (strict: unknown fields are an InputError).
[[nodiscard]] SheetOfLightSensor sensor_from_json(const Json& json, const std::string& where);
// Reads a calibration file or a simulator truth.json (its "calibration" member).
[[nodiscard]] SheetOfLightSensor read_sensor_calibration(const std::string& path);

}  // namespace tracemet
