#include "triangulate/sensor.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace tracemet {

std::vector<std::string> sensor_parameter_names(CameraModel model) {
  std::vector<std::string> names;
  for (const std::string& p : param_names(model)) names.push_back("camera." + p);
  for (const char* p : {"laser_plane.nx", "laser_plane.ny", "laser_plane.nz", "laser_plane.d_mm",
                        "stage.dx", "stage.dy", "stage.dz"})
    names.emplace_back(p);
  return names;
}

int laser_plane_parameter_index(CameraModel model) {
  return static_cast<int>(param_names(model).size());
}
int stage_parameter_index(CameraModel model) { return laser_plane_parameter_index(model) + 4; }

void SheetOfLightSensor::validate(const std::string& where) const {
  camera.validate(where + ": camera");
  if (covariance.size() > 0) {
    const auto n = static_cast<Eigen::Index>(sensor_parameter_names(camera.model).size());
    if (covariance.rows() != n || covariance.cols() != n)
      throw InputError(where + ": covariance.matrix must be " + std::to_string(n) + " x " +
                       std::to_string(n) + " for a " + to_string(camera.model) +
                       " camera, got " + std::to_string(covariance.rows()) + " x " +
                       std::to_string(covariance.cols()));
    if (!covariance.allFinite()) throw InputError(where + ": covariance.matrix is not finite");
    const double scale = std::max(covariance.diagonal().cwiseAbs().maxCoeff(), 1e-300);
    if ((covariance - covariance.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale)
      throw InputError(where + ": covariance.matrix is not symmetric");
    for (Eigen::Index i = 0; i < n; ++i)
      if (covariance(i, i) < 0)
        throw InputError(where + ": covariance.matrix has a negative variance for '" +
                         sensor_parameter_names(camera.model)[static_cast<std::size_t>(i)] + "'");
  }
  if (!provenance.is_object()) throw InputError(where + ": provenance must be an object");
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
  Json j{{"schema", "tracemet.calibration/1"},
         {"id", s.id},
         {"camera", to_json(s.camera)},
         {"laser_plane", {{"normal", to_json(s.laser_plane_in_cam.normal)},
                          {"d_mm", s.laser_plane_in_cam.d}}},
         {"stage", {{"direction", to_json(s.stage_direction_in_cam)}}}};
  if (s.covariance.size() > 0)
    j["covariance"] = {{"parameters", sensor_parameter_names(s.camera.model)},
                       {"matrix", matrix_to_json(s.covariance)}};
  if (!s.provenance.empty()) j["provenance"] = s.provenance;
  return j;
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
  if (r.has("covariance")) {
    auto cov = r.object("covariance");
    const std::vector<std::string> names = cov.strings("parameters");
    if (names != sensor_parameter_names(s.camera.model))
      throw InputError(cov.where("parameters") + ": expected the parameters of a " +
                       to_string(s.camera.model) +
                       " sensor in order (camera.*, laser_plane.nx..d_mm, stage.dx..dz)");
    s.covariance = cov.matrix("matrix", static_cast<int>(names.size()),
                              static_cast<int>(names.size()));
    cov.finish();
  }
  if (r.has("provenance")) {
    s.provenance = r.raw("provenance");
    if (!s.provenance.is_object()) throw InputError(r.where("provenance") + ": expected an object");
  }
  r.finish();
  s.validate(where);
  return s;
}

SheetOfLightSensor read_sensor_calibration(const std::string& path) {
  const Json json = read_json_file(path);
  // A simulated scan's or calibration set's truth holds the true sensor under "calibration".
  if (schema_of(json) == "tracemet.sim_truth/1" ||
      schema_of(json) == "tracemet.calibration_set_truth/1") {
    if (!json.contains("calibration"))
      throw InputError(path + ": simulator truth file has no 'calibration' object");
    return sensor_from_json(json.at("calibration"), path + ": calibration");
  }
  return sensor_from_json(json, path);
}

}  // namespace tracemet
