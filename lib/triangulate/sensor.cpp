#include "triangulate/sensor.h"

#include <cmath>

#include "core/error.h"

namespace tracemet {

void SheetOfLightSensor::validate(const std::string& where) const {
  camera.validate(where + ": camera");
  if (!laser_plane_in_cam.normal.allFinite() || std::abs(laser_plane_in_cam.normal.norm() - 1) > 1e-6)
    throw InputError(where + ": laser_plane.normal must be a unit vector");
  if (!std::isfinite(laser_plane_in_cam.d)) throw InputError(where + ": laser_plane.d_mm must be finite");
  if (!stage_direction_in_cam.allFinite() || std::abs(stage_direction_in_cam.norm() - 1) > 1e-6)
    throw InputError(where + ": stage.direction must be a unit vector");
  // For a telecentric camera every viewing ray is parallel to +z: a laser plane containing
  // that direction cannot be intersected. (Central cameras are checked per ray.)
  if (camera.is_telecentric() && std::abs(laser_plane_in_cam.normal.z()) < 1e-3)
    throw InputError(where + ": laser_plane.normal is perpendicular to the telecentric viewing "
                     "direction (|n_z| < 1e-3): the plane cannot be triangulated");
}

Json to_json(const SheetOfLightSensor& s) {
  return Json{{"schema", "tracemet.calibration/1"},
              {"id", s.id},
              {"camera", to_json(s.camera)},
              {"laser_plane", {{"normal", to_json(s.laser_plane_in_cam.normal)},
                               {"d_mm", s.laser_plane_in_cam.d}}},
              {"stage", {{"direction", to_json(s.stage_direction_in_cam)}}}};
}

SheetOfLightSensor sensor_from_json(const Json& json, const std::string& where) {
  JsonObjectReader r(json, where);
  const std::string schema = r.string("schema");
  if (schema != "tracemet.calibration/1")
    throw InputError(r.where("schema") + ": unsupported schema '" + schema +
                     "' (expected tracemet.calibration/1)");
  SheetOfLightSensor s;
  s.id = r.string_or("id", "");
  s.camera = camera_from_json(r.raw("camera"), r.where("camera"));
  auto plane = r.object("laser_plane");
  s.laser_plane_in_cam.normal = plane.unit_vector3("normal");
  s.laser_plane_in_cam.d = plane.number("d_mm");
  plane.finish();
  auto stage = r.object("stage");
  s.stage_direction_in_cam = stage.unit_vector3("direction");
  stage.finish();
  r.finish();
  s.validate(where);
  return s;
}

SheetOfLightSensor read_sensor_calibration(const std::string& path) {
  const Json json = read_json_file(path);
  if (schema_of(json) == "tracemet.sim_truth/1") {
    if (!json.contains("calibration"))
      throw InputError(path + ": simulator truth file has no 'calibration' object");
    return sensor_from_json(json.at("calibration"), path + ": calibration");
  }
  return sensor_from_json(json, path);
}

}  // namespace tracemet
