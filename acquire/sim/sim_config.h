// Configuration of the virtual sheet-of-light scanner (camera, ROI, photometry, laser sheet,
// stage, artefact and its pose, pixel sampling), its strict JSON form and the shipped presets.
//
// Frames (docs/conventions.md): everything geometric is in the camera frame (+z along the
// optical axis towards the scene, +x along columns, +y along rows, mm). The stage moves the
// part along stage.direction (unit n_d) by the stage reading d: at reading d the artefact is at
// cam_from_artefact translated by +d * n_d, so a point seen at reading d_i at p_cam is at
// p_cam - d_i * n_d in the scan frame (= camera frame at reading 0, seed 000 eq 17).
//
// JSON ("tracemet.sim_config/1"; every member is required unless marked optional, unknown
// members are an InputError naming them):
//   {"schema": "tracemet.sim_config/1",
//    "sensor_name": "...",
//    "camera": {camera JSON, camera/camera.h},
//    "roi": {"x", "y", "width", "height"},                 // px on the full sensor
//    "bit_depth": 8 | 12 | 16,                               // 12-bit: values 0..4095 in 16-bit
//    PNG "photometry": {"peak_electrons", "ambient_electrons", "full_well_electrons",
//                   "dn_per_electron", "read_noise_electrons", "black_level_dn",
//                   "shot_noise": bool, "noise": bool},
//    "laser": {"plane": {"normal": [3], "d_mm"}, "direction": [3], "line_width_mm"},
//    "stage": {"direction": [3], "pitch_mm", "frames", "frame_interval_s",
//              "start_mm" (only when frames > 0), "auto_margin_mm" (only when frames == 0),
//              "position_noise_mm" (optional, default 0; written only when > 0)},
//    "artefact": {artefact JSON, acquire/sim/artefact.h},
//    "cam_from_artefact": {"rotation": [[3],[3],[3]] (row-major), "translation_mm": [3]},
//    "sampling": {"subsamples_u", "subsamples_v", "band_widths"},
//    "environment": {...free JSON object copied into scan.json...}}
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>

#include "acquire/sim/artefact.h"
#include "camera/camera.h"
#include "core/json_reader.h"
#include "geometry/plane.h"
#include "io/scan_dir.h"

namespace tracemet::sim {

// Photometry of one pixel (all noise Gaussian; shot noise in the Gaussian approximation):
//   mean_e   = ambient_electrons + (1/S) Σ_samples peak_electrons · cosθ_i · exp(-2 s²/ω²)
//   e        = clamp(mean_e + sqrt(mean_e·[shot_noise] + read_noise_electrons²)·N(0,1),
//                    0, full_well_electrons)               (noise = false: e = min(mean_e, FW))
//   DN       = clamp(round(dn_per_electron·e + black_level_dn), 0, 2^bit_depth - 1)
// with cosθ_i = max(0, -normal·laser_direction) (Lambert, seed 004 eq 3.10) and s the distance
// of the surface point from the laser plane.
struct PhotometryConfig {
  // Electrons a pixel collects from a surface lit at normal incidence at the centre of the
  // sheet (s = 0), before pixel-area integration. Default 7000 e- = 178.5 DN at 8 bit.
  double peak_electrons = 7000.0;
  // Uniform background (ambient light + dark current), e-. Default 160 e- = 4.1 DN.
  double ambient_electrons = 160.0;
  double full_well_electrons = 10000.0;  // e-; the signal is clipped here
  double dn_per_electron = 0.0255;       // conversion gain, DN/e- (10000 e- -> 255 DN)
  double read_noise_electrons = 60.0;    // 1σ, e- (default 1.53 DN)
  double black_level_dn = 0.0;           // offset added before quantisation, DN
  bool shot_noise = true;                // Poisson noise of the signal (Gaussian approx.)
  bool noise = true;                     // master switch: false -> no shot and no read noise
};

// The signal-independent pixel noise of these photometrics, DN rms, as the stripe extractor's
// noise model defines it (stripe.h StripeNoiseModel::read_noise_dn: read noise + background shot
// noise + quantisation): sqrt((read_e·g)² + g²·ambient_e·[shot_noise] + 1/12), g =
// dn_per_electron; 0 when noise is off. What the manifests write as sensor.noise.read_noise_dn,
// so that the σ of the stripe positions counts every noise the frames have (the read noise alone
// left it ~4 % small at the defaults: 2.34 of 2.53 DN²).
[[nodiscard]] double signal_independent_noise_dn(const PhotometryConfig& p);

struct LaserConfig {
  // Laser sheet n·p + d = 0 in the camera frame; |normal| = 1 within 1e-6.
  Plane plane;
  // Propagation direction of the light, unit, in the sheet (|n·dir| < 1e-6), towards the part.
  // A surface point is lit only if the ray from it along -direction does not hit the part.
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
  // Gaussian 1/e² full width of the sheet at the object, mm: irradiance ∝ exp(-2 s²/ω²),
  // ω = line_width_mm / 2 (so the 1σ of the profile is line_width_mm / 4).
  double line_width_mm = 0.020;
};

struct StageConfig {
  Eigen::Vector3d direction = Eigen::Vector3d::UnitY();  // unit n_d, camera frame
  double pitch_mm = 0.01;  // reading increment per frame, non-zero (sign = direction)
  // Number of frames; 0 = derive start and count from the artefact's scan extent (ScanPlan).
  int frames = 0;
  double start_mm = 0.0;  // reading of frame 0 (frames > 0 only)
  // Automatic plan only: distance beyond the artefact's scan extent at both ends, mm. Negative
  // keeps the scan inside it (a step master's first and last levels are its margins).
  double auto_margin_mm = 0.0;
  double frame_interval_s = 0.01;  // time between frames for stage.csv, >= 0
  // 1σ of the stage reading error, mm, >= 0. stage.csv logs the planned reading d_i
  // (ScanPlan); the part is really at d_i + ε_i, ε_i ~ N(0, σ²) independent per frame, drawn
  // from their own stream (Rng(stage_noise_seed(seed))), and the frame is rendered there.
  // truth.json then lists the true positions ("stage": {"true_positions_mm"}). 0 (default):
  // exact readings, and every output is byte-identical to a simulator without this option.
  double position_noise_mm = 0.0;
};

struct SamplingConfig {
  // Area sampling: every pixel near the stripe is the mean of an S_u x S_v grid of sample rays
  // at the centres of equal sub-cells (more samples across the stripe).
  int subsamples_u = 2;
  int subsamples_v = 8;
  // Pixels whose centre is farther than band_widths·ω from the sheet (and whose neighbours
  // show no edge or sign change) are background: exp(-2·4²) ≈ 1e-14 of the peak.
  double band_widths = 4.0;
};

struct SimConfig {
  std::string sensor_name = "tracemet virtual telecentric sheet-of-light sensor";
  Camera camera;
  Roi roi;
  int bit_depth = 8;
  PhotometryConfig photometry;
  LaserConfig laser;
  StageConfig stage;
  ArtefactConfig artefact;
  // Pose of the artefact in the camera frame at stage reading 0 (= artefact in the scan frame).
  Eigen::Isometry3d cam_from_artefact = Eigen::Isometry3d::Identity();
  SamplingConfig sampling;
  Json environment = Json::object();

  // InputError "<where>: <field>: ..." naming the first bad field: invalid camera, ROI outside
  // the sensor, bit depth not 8/12/16, non-positive photometry, non-unit laser normal /
  // direction / stage direction, laser direction not in the sheet, stage parallel to the
  // sheet, zero pitch, a rotation that is not orthonormal (1e-9) with det +1, bad sampling,
  // invalid artefact parameters.
  void validate(const std::string& where = "sim config") const;
};

// The seed 000 system (telecentric M = 0.4269, 3.45 µm pixels, 2456x2058 sensor, Table 1 laser
// and stage directions, laser sheet through the camera origin, 20 µm line, ~30° triangulation)
// scanning the default step master (jumps 20, 50, 100, 300 µm) at 10 µm pitch, 8-bit frames of
// a 1024x160 ROI with realistic noise. acquire/sim/configs/default_step_master.json is exactly
// to_json(default_sim_config()).
[[nodiscard]] SimConfig default_sim_config();

// Named presets shipped as acquire/sim/configs/<name>.json (each file == to_json(preset)):
//   "default_step_master"    default_sim_config()
//   "default_ball_bar"       the same sensor on a ball bar (two 2 mm balls 8.85 mm apart,
//                            inclined in x, y and z), 1024x320 ROI, 20 µm pitch, automatic range
//   "default_flat"           the same sensor, with its noise, on an optical flat (radius 5 mm, bow
//                            0.5 µm; 0.125 µm over the central 5 mm), 768x160 ROI, 105 profiles
//                            at 50 µm through the centre
//   "default_sphere"         the same sensor on a reference sphere (radius 1.5 mm, no base) for the
//                            VDI/VDE 2634-2 probing errors P_F and P_S, 512x160 ROI, 20 µm
//                            pitch, automatic range
//   "flat_noise_free_16bit"  optical flat (bow 0.5 µm), 16-bit frames, all noise off
//   "pinhole_step_master"    25 mm lens (fx = fy = 7246 px) at ~60 mm, sheet not through the
//                            projection centre (d != 0), same step master
//   "scheimpflug_step_master" as pinhole with a tilted sensor (tau_x = 0.05 rad)
// InputError for an unknown name.
[[nodiscard]] SimConfig preset_sim_config(const std::string& name);
[[nodiscard]] const std::vector<std::string>& preset_names();

[[nodiscard]] Json to_json(const SimConfig& config);
// Strict reader; validates. `where` prefixes error messages (e.g. the file name).
[[nodiscard]] SimConfig sim_config_from_json(const Json& json, const std::string& where);
// Reads a config file; a relative mesh path is resolved against the file's directory.
[[nodiscard]] SimConfig sim_config_from_file(const std::string& path);

// The stage readings of a scan: frame i is taken at start_mm + i * pitch_mm.
struct ScanPlan {
  double start_mm = 0.0;
  double pitch_mm = 0.0;
  int frames = 0;
  [[nodiscard]] double position_mm(int frame) const { return start_mm + frame * pitch_mm; }
};
// stage.frames > 0: the configured readings. stage.frames == 0: readings that move the laser
// sheet from the artefact's scan_extent().first - auto_margin_mm·x to last + auto_margin_mm·x
// (artefact frame), start rounded to whole µm. InputError if that range is empty or would need
// more than 100000 frames.
[[nodiscard]] ScanPlan plan_scan(const SimConfig& config, const Artefact& artefact);
// The stage reading at which the laser sheet passes through `p_in_artefact`.
[[nodiscard]] double reading_through(const SimConfig& config, const Eigen::Vector3d& p_in_artefact);

[[nodiscard]] Json to_json(const Eigen::Isometry3d& b_from_a);  // {"rotation", "translation_mm"}
[[nodiscard]] Json to_json(const Roi& roi);

// The laser sheet's unit-ish normal and propagation direction of the seed 000 system, and the
// artefact pose used by the presets (exposed for tests).
struct SeedGeometry {
  Eigen::Vector3d laser_normal;     // normalised seed 000 Table 1 n_p
  Eigen::Vector3d stage_direction;  // normalised seed 000 Table 1 n_d
  Eigen::Vector3d laser_direction;  // in the sheet, towards the part, ≈ -z_artefact
  Eigen::Matrix3d cam_R_artefact;   // columns: x = -n_d, y = z × x, z ⟂ n_d at ~30° to -z_cam
};
[[nodiscard]] SeedGeometry seed000_geometry();

}  // namespace tracemet::sim
