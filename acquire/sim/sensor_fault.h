// Simulated sensor faults for the verification acceptance tests (issue 8): a plan's simulated
// scan may carry a fault that is applied to the SIMULATED sensor only, while the calibration
// that reconstructs the scan stays the nominal one (the truth of the unfaulted sensor) — the
// situation of a scanner that has drifted since its calibration.
//
//   laser_plane_tilt_deg     the laser sheet rotated by this angle (degrees) about its own
//                            stripe line t = n × l (n the sheet normal, l the propagation
//                            direction), through the sheet's point nearest the camera origin:
//                            the triangulation angle changes, so heights scale (the laser
//                            direction turns with the sheet and stays in it);
//   stage_direction_deg      the stage direction n_d rotated by this angle about the same
//                            stripe line t: the motion tilts towards the depth direction, so
//                            the mosaic is sheared (heights change only where the stage reading
//                            at which a point is seen depends on its height);
//   magnification_relative   the camera's scale multiplied by (1 + this): telecentric
//                            m_px_per_mm, pinhole/Scheimpflug fx and fy.
// All zero = no fault (the config is returned unchanged, bit for bit).
//
// Failure modes: InputError naming the member for a non-finite value, |angle| > 10° (a fault,
// not a different sensor), magnification_relative <= -0.5, or a faulted config that no longer
// validates (e.g. a stage parallel to the sheet).
#pragma once

#include "acquire/sim/sim_config.h"

namespace tracemet::sim {

struct SensorFault {
  double laser_plane_tilt_deg = 0.0;
  double stage_direction_deg = 0.0;
  double magnification_relative = 0.0;
  [[nodiscard]] bool any() const {
    return laser_plane_tilt_deg != 0.0 || stage_direction_deg != 0.0 ||
           magnification_relative != 0.0;
  }
  // InputError "<where>.<member>: ..." for the values above.
  void validate(const std::string& where) const;
};

// The config of the faulted sensor (validated). `where` prefixes errors.
[[nodiscard]] SimConfig apply_sensor_fault(const SimConfig& nominal, const SensorFault& fault,
                                           const std::string& where);

[[nodiscard]] Json to_json(const SensorFault& fault);

}  // namespace tracemet::sim
