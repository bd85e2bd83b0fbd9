// Poses cam_from_target of a calibration target for the virtual scanner: a reproducible random
// generator of well-conditioned views and the check that a (given or generated) pose is usable.
//
// Generator (one draw; rejected draws are redrawn, up to max_attempts):
//   rotation  R = Rot(axis(φ), tilt) · Rot(z, roll): tilt uniform in [min_tilt, max_tilt]
//             about an in-plane axis at a uniform azimuth φ, roll uniform in ±max_roll about
//             the target normal (small enough that OpenCV keeps point 0 near the top left);
//   position  an anchor pixel uniform in the central `anchor_region` of the ROI (per axis);
//             its viewing ray meets the laser sheet (on_laser_plane: every laser image then
//             shows the stripe across the plate) or the plane z = anchor depth (uniform in the
//             middle half of depth_range_mm); the plate centre sits on that point, offset in
//             the plate by up to max_offset_fraction of the plate half-size, so that the
//             stripes cross different parts of the target.
// Acceptance (check_calibration_pose, also applied to explicit poses):
//   - the printed side faces the camera at <= 75° and, for laser views, the laser at <= 75°;
//   - the plate outline (corners and 16 points per edge, so distortion is accounted for)
//     projects inside the ROI with margin_px to spare;
//   - every plate corner lies in depth_range_mm (camera-frame z; for a telecentric camera z = 0
//     is the focal plane of the camera frame, so this is the depth of field);
//   - the projected plate covers at least min_fill of the ROI area;
//   - laser views: the sheet crosses the pattern (not only the margin).
// Motion series: each reading's pose (cam_from_target translated by reading·n_d) must pass.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "acquire/sim/calib_pattern.h"
#include "acquire/sim/sim_config.h"
#include "core/random.h"
#include "io/scan_dir.h"

namespace tracemet::sim {

struct CalibPoseOptions {
  double min_tilt_rad = 0.17453292519943295;  // 10°, angle of the target normal to the axis
  double max_tilt_rad = 0.69813170079773179;  // 40°
  double max_roll_rad = 0.5;                  // |rotation about the target normal|, < π/2
  double anchor_region = 0.5;                 // (0, 1]: central fraction of the ROI for the anchor
  double max_offset_fraction = 0.3;           // [0, 1): plate centre offset, of the plate half-size
  // Camera-frame z range of every plate corner, mm (min < max; min > 0 for central cameras).
  double depth_min_mm = -5.0;
  double depth_max_mm = 5.0;
  double margin_px = 4.0;    // >= 0: plate outline this far inside the ROI
  double min_fill = 0.08;    // [0, 1): projected plate area / ROI area
  int max_attempts = 20000;  // >= 1

  // InputError "<where>.<field>: ...".
  void validate(const std::string& where) const;
};

struct PoseCheck {
  bool ok = false;
  std::string reason;  // why not, for messages ("plate leaves the image", ...)
  double fill = 0.0;   // projected plate area / ROI area
};

// Checks one pose (see acceptance above). `laser` adds the laser conditions.
[[nodiscard]] PoseCheck check_calibration_pose(const SimConfig& sensor, const Roi& roi,
                                               const TargetPattern& pattern,
                                               const CalibPoseOptions& options,
                                               const Eigen::Isometry3d& cam_from_target,
                                               bool laser);

struct PoseDraw {
  Eigen::Isometry3d cam_from_target = Eigen::Isometry3d::Identity();
  double tilt_rad = 0.0;
  double roll_rad = 0.0;
  double fill = 0.0;
  int attempts = 0;  // draws used, including this one
};

// Draws one accepted pose. on_laser_plane: anchor on the laser sheet and laser conditions.
// readings_mm (may be empty): the pose must also pass at cam_from_target + reading·n_d for each
// reading (a motion series; the anchor is placed at the middle of the readings).
// InputError naming "pose_generator" when max_attempts draws are all rejected (the target is
// too large for the field, the depth range too narrow, ...), with the most common reason.
[[nodiscard]] PoseDraw draw_calibration_pose(const SimConfig& sensor, const Roi& roi,
                                             const TargetPattern& pattern,
                                             const CalibPoseOptions& options, bool on_laser_plane,
                                             const std::vector<double>& readings_mm, Rng& rng);

// cam_from_target moved by the stage to `reading_mm` (the part moves by +reading·n_d,
// sim_config.h).
[[nodiscard]] Eigen::Isometry3d moved_by_stage(const SimConfig& sensor,
                                               const Eigen::Isometry3d& cam_from_target,
                                               double reading_mm);

}  // namespace tracemet::sim
