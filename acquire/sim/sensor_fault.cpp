#include "acquire/sim/sensor_fault.h"

#include <cmath>

#include "core/error.h"

namespace tracemet::sim {

namespace {

constexpr double kMaxFaultAngleDeg = 10.0;
constexpr double kMinMagnificationRelative = -0.5;
constexpr double kPi = 3.14159265358979323846;

}  // namespace

void SensorFault::validate(const std::string& where) const {
  for (const auto& [name, deg] : {std::pair<const char*, double>{"laser_plane_tilt_deg",
                                                                 laser_plane_tilt_deg},
                                  {"stage_direction_deg", stage_direction_deg}})
    require(std::isfinite(deg) && std::abs(deg) <= kMaxFaultAngleDeg, where + "." + name,
            "must be a finite angle within +-10 degrees, got " + std::to_string(deg));
  require(std::isfinite(magnification_relative) &&
              magnification_relative > kMinMagnificationRelative,
          where + ".magnification_relative",
          "must be finite and > -0.5, got " + std::to_string(magnification_relative));
}

SimConfig apply_sensor_fault(const SimConfig& nominal, const SensorFault& fault,
                             const std::string& where) {
  fault.validate(where);
  if (!fault.any()) return nominal;
  SimConfig c = nominal;
  const Eigen::Vector3d n = nominal.laser.plane.normal;
  const Eigen::Vector3d t = n.cross(nominal.laser.direction).normalized();  // the stripe line
  if (fault.laser_plane_tilt_deg != 0.0) {
    const Eigen::AngleAxisd rotation(fault.laser_plane_tilt_deg * kPi / 180.0, t);
    // Rotate about the line along t through the sheet's point nearest the camera origin, so
    // that the sheet tilts in place instead of swinging away from the field of view.
    const Eigen::Vector3d p0 = -nominal.laser.plane.d * n;
    c.laser.plane.normal = (rotation * n).normalized();
    c.laser.plane.d = -c.laser.plane.normal.dot(p0);
    c.laser.direction = (rotation * nominal.laser.direction).normalized();
  }
  if (fault.stage_direction_deg != 0.0) {
    const Eigen::AngleAxisd rotation(fault.stage_direction_deg * kPi / 180.0, t);
    c.stage.direction = (rotation * nominal.stage.direction).normalized();
  }
  if (fault.magnification_relative != 0.0) {
    const double s = 1.0 + fault.magnification_relative;
    c.camera.params[0] *= s;  // telecentric m_px_per_mm, pinhole/Scheimpflug fx
    if (c.camera.model != CameraModel::kTelecentric) c.camera.params[1] *= s;  // fy
  }
  c.sensor_name = nominal.sensor_name + " (simulated fault)";
  c.validate(where + " (faulted sensor)");
  return c;
}

Json to_json(const SensorFault& fault) {
  return {{"laser_plane_tilt_deg", fault.laser_plane_tilt_deg},
          {"stage_direction_deg", fault.stage_direction_deg},
          {"magnification_relative", fault.magnification_relative}};
}

}  // namespace tracemet::sim
