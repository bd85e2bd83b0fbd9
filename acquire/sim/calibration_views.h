// Simulated calibration image sets: the virtual scanner photographs a certified planar target
// (calib/target.h) at many poses, with and without the laser line, and moved by the stage, so
// that every calibration (camera, laser plane, stage direction) can be tested against truth.
// Rendering: calib_renderer.h; poses: calib_poses.h; the printed pattern: calib_pattern.h.
//
// Output directory (staged and renamed into place; nothing appears on failure; an existing
// directory is refused before any work):
//   images/view_NN.png       target view NN (room light), NN = 00, 01, ...
//   images/view_NN_laser.png the same pose with the laser sheet on (laser_images.enabled)
//   images/motion_SS_K.png   stage series SS, capture K at stage reading readings_mm[K]
//                            (room light, no laser; only the stage moved between captures)
//   calibset.json            manifest, schema "tracemet.calibration_set/1":
//     {"schema", "created_by", "sensor_name", "camera_model", "image_width", "image_height"
//      (full sensor, px), "roi" {"x","y","width","height"} (image pixel (0,0) is sensor pixel
//      (x, y); detections must add it before calibrating), "bit_depth",
//      "noise": {"read_noise_dn", "dn_per_electron"} (0 when off, as scan.json),
//      "target_id", "target": the certificate JSON (target_from_json reads it),
//      "images": [{"file", "kind": "target"|"laser"|"motion", "sha256", "view" (target/laser)
//                  or "series" + "index" + "stage_reading_mm" (motion)}],
//      "motion_series": [{"series", "readings_mm": [...], "files": [...]}],
//      "environment": {...}}
//   truth.json               schema "tracemet.calibration_set_truth/1":
//     {"calibration": the true sensor as the calibration object of triangulate/sensor.h (with
//                     id, as truth_calibration_json() of virtual_scanner.h),
//      "target_frame": text, "pattern": {"circle_diameter_mm", "margin_mm", reflectances,
//      "plate_corners_mm"},
//      "views": [{"view", "cam_from_target": {"rotation", "translation_mm", "angle_axis"},
//                 "tilt_rad", "fill", "image_points_px": true projections of the object points
//                 (image = ROI coordinates; for circles the image of the centre, not the
//                 centroid of the imaged disc), "laser_line_in_cam": {"point_mm", "direction"}
//                 (sheet ∩ plate, point nearest the plate centre; laser sets only)}],
//      "motion_series": [{"series", "cam_from_target" (reading 0), "readings_mm",
//                         "poses": [{"stage_reading_mm", "cam_from_target",
//                                    "image_points_px"}]}],
//      "seed", "sim_config": to_json(sensor), "calibration_set_config": to_json(config)}
// Images have the sensor's bit depth (8-bit, or 16-bit PNG holding 12/16-bit values, as scan
// frames); calib/detect.h wants 8 bit, so scale deeper images to 0..255 before detecting.
// Determinism: the same (sensor, config, seed) gives byte-identical files. Poses come from
// their own random stream, image noise from one stream per image, so the noise settings never
// move a pose and images can be rendered in any order.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "acquire/sim/calib_poses.h"
#include "acquire/sim/calib_renderer.h"
#include "acquire/sim/sim_config.h"
#include "calib/target.h"
#include "core/json_reader.h"
#include "io/scan_dir.h"

namespace tracemet::sim {

struct CalibrationSetConfig {
  // Name of the SimConfig preset the set is meant for ("pinhole_step_master"); informational,
  // may be empty; simulate_calibration_set() does not read it (the CLI may).
  std::string sensor_preset;
  Target target;  // the certificate of the rendered target
  CalibRenderOptions render;
  // Image region on the sensor; width = height = 0: the full sensor (the default).
  Roi roi;
  // Target views: `view_count` random poses, or the explicit `view_poses` when non-empty.
  int view_count = 12;  // 1..1000
  std::vector<Eigen::Isometry3d> view_poses;
  // A laser image of every view pose (random poses then put the anchor on the laser sheet).
  bool laser_images = true;
  CalibPoseOptions pose_generator;
  // Stage-motion series: `motion_series` random base poses (reading 0), or the explicit
  // `motion_poses` when non-empty; each captured at every reading of `motion_readings_mm`
  // (>= 2 distinct finite values, the stage moves the part by reading·n_d). 0 series: none.
  int motion_series = 2;  // 0..100
  std::vector<Eigen::Isometry3d> motion_poses;
  std::vector<double> motion_readings_mm = {0.0, 1.0, 2.0};
  Json environment = Json::object();  // copied into calibset.json

  // InputError "<where>: <field>: ..." naming the first bad field (target, pattern,
  // illumination, counts, readings, poses that are not rigid transforms, ...). Checks that
  // need the sensor (ROI inside it, explicit poses inside the image) happen in
  // simulate_calibration_set().
  void validate(const std::string& where = "calibration set config") const;
};

// JSON ("tracemet.calibration_set_config/1"; strict: unknown members are InputErrors naming
// them; members marked optional take the defaults above):
//   {"schema", "sensor_preset" (optional), "target": {certificate, calib/target.h},
//    "pattern": {"circle_diameter_mm" (optional, circles only), "margin_mm",
//                "white_reflectance", "black_reflectance"},
//    "illumination": {"diffuse_electrons", "directional_electrons", "direction": [3],
//                     "background_electrons"},
//    "optics": {"blur_sigma_px"},
//    "sampling": {"subsamples", "band_widths"},
//    "roi": {"x", "y", "width", "height"} (optional; absent = full sensor),
//    "views": {"count"} or {"poses": [{"rotation": [[3],[3],[3]], "translation_mm": [3]}]},
//    "laser_images": {"enabled", "pattern_visibility", "modulated_by_pattern"},
//    "pose_generator": {"min_tilt_rad", "max_tilt_rad", "max_roll_rad", "anchor_region",
//                       "max_offset_fraction", "depth_range_mm": [min, max], "margin_px",
//                       "min_fill", "max_attempts"},
//    "motion": {"series" or "poses": [...], "readings_mm": [...]},
//    "environment": {...} (optional)}
[[nodiscard]] Json to_json(const CalibrationSetConfig& config);
[[nodiscard]] CalibrationSetConfig calibration_set_config_from_json(const Json& json,
                                                                    const std::string& where);
[[nodiscard]] CalibrationSetConfig calibration_set_config_from_file(const std::string& path);

// Presets shipped as acquire/sim/configs/<name>.json (each file == to_json(preset)):
//   "calib_telecentric"  for default_step_master: 7x9 symmetric circle grid, 1 mm pitch,
//                        0.5 mm discs (the ~20 x 17 mm telecentric field), depth ±6 mm
//   "calib_pinhole"      for pinhole_step_master: 6x7 chessboard (inner corners), 1.5 mm
//                        squares, 0.75 mm quiet zone, at 50-72 mm (the ~20 x 17 mm field
//                        at 60 mm)
//   "calib_scheimpflug"  for scheimpflug_step_master: as calib_pinhole
// 15 views with laser images, 2 motion series at 0, 1, 2 mm. InputError for an unknown name.
[[nodiscard]] CalibrationSetConfig preset_calibration_set_config(const std::string& name);
[[nodiscard]] const std::vector<std::string>& calibration_preset_names();

struct CalibrationSetSummary {
  bool completed = false;  // false until the directory has been committed
  std::string out_dir;
  std::uint64_t seed = 0;
  std::string set_id;          // SHA-256 of calibset.json
  std::string calibration_id;  // id of the true sensor (truth.json)
  int target_images = 0;
  int laser_images = 0;
  int motion_images = 0;
  int pose_draws = 0;  // random poses drawn, rejected ones included
  std::vector<double> view_tilt_rad;
  std::vector<double> view_fill;  // projected plate area / ROI area per view
  std::int64_t saturated_pixels = 0;
  std::int64_t supersampled_pixels = 0;
  std::uint64_t bytes_written = 0;
  double elapsed_s = 0.0;  // wall time; reported, never written into the set
  std::vector<std::string> warnings;
};
[[nodiscard]] Json to_json(const CalibrationSetSummary& summary);

// Validates both configs, draws or checks the poses, renders every image and writes the set
// `out_dir` (see the file comment). IoError if `out_dir` exists (checked before any work) or
// cannot be written; InputError for an invalid config, an explicit pose whose plate leaves the
// image or the depth range (naming "views.poses[i]" / "motion.poses[i]"), or poses that
// cannot be drawn; NumericalError for an ROI that cannot be back-projected.
[[nodiscard]] CalibrationSetSummary simulate_calibration_set(const SimConfig& sensor,
                                                             const CalibrationSetConfig& config,
                                                             std::uint64_t seed,
                                                             const std::filesystem::path& out_dir);

// The poses of a set as simulate_calibration_set() uses them (explicit or drawn from `seed`),
// without rendering; for tests and planning. Same errors as above for the poses.
struct CalibrationPoses {
  std::vector<PoseDraw> views;
  std::vector<PoseDraw> motion;  // base poses (reading 0)
};
[[nodiscard]] CalibrationPoses calibration_set_poses(const SimConfig& sensor,
                                                     const CalibrationSetConfig& config,
                                                     std::uint64_t seed);

// The true image points (ROI pixel coordinates) of the target's object points at a pose:
// project() of every object point in calib/target.h order. NumericalError if one does not
// project.
[[nodiscard]] std::vector<Eigen::Vector2d> true_image_points(
    const SimConfig& sensor, const Roi& roi, const Target& target,
    const Eigen::Isometry3d& cam_from_target);

// Resolves a config's ROI against the sensor (width 0 = full sensor).
[[nodiscard]] Roi calibration_roi(const SimConfig& sensor, const CalibrationSetConfig& config);

}  // namespace tracemet::sim
