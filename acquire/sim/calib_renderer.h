// Rendering of calibration images: a planar target (calib_pattern.h) at a pose cam_from_target
// seen by the camera of a SimConfig, lit by the room light (target images) or by the laser
// sheet (laser images, for the laser-plane calibration).
//
// Model, per pixel (image pixel (c, r) is sensor pixel (roi.x + c, roi.y + r) and covers
// [u - 0.5, u + 0.5] x [v - 0.5, v + 0.5]):
//  1. Geometry: the viewing rays through the pixel corners are back-projected once (exact, with
//     the camera's distortion and tilt; camera/camera.h) and intersected with the target plane
//     of each view. Sub-pixel rays are bilinear between the corner rays (exact for undistorted
//     pinhole and telecentric models, ~1e-9 mm otherwise, as in renderer.h).
//  2. Area sampling: a pixel whose footprint on the plate crosses no edge (TargetPattern::
//     uniform on the bounding box of its corners) and, in laser images, lies farther than
//     band_widths·ω from the sheet at every corner, takes the value at its centre; every other
//     pixel is the mean over an N x N grid of sub-pixel rays (N = subsamples).
//  3. Radiance, electrons per pixel:
//       target image:  E = ambient + ρ(x, y) · I,   I = diffuse_electrons +
//                          directional_electrons · max(0, -n·l_room)   (Lambert, seed 004 eq 3.10)
//                      and E = ambient + background_electrons off the plate,
//       laser image:   E = ambient + v · (E_target - ambient)
//                          + ρ_l(x, y) · peak_electrons · max(0, -n·l_laser) · exp(-2 s²/ω²)
//      with ρ the reflectance of the print (ρ_l = ρ, or white everywhere when
//      laser_modulated_by_pattern is false), n the plate normal towards the camera, s the
//      distance of the plate point from the laser sheet, ω = line_width_mm / 2, v =
//      laser_pattern_visibility (room light left on while the laser image is taken) and
//      peak_electrons, ambient_electrons from the SimConfig's photometry. The laser sheet is
//      that of the SimConfig (renderer.h physics), and nothing but the plate is lit by it.
//  4. Optics: a Gaussian blur of σ = blur_sigma_px (separable, radius ceil(4σ), replicated
//     border) of the electron image.
//  5. Sensor: shot and read noise, full-well clip, conversion gain, black level, quantisation
//     and ADC clip of the SimConfig (PhotometryConfig in sim_config.h), one normal deviate per
//     pixel in row-major order when noise is on; 8-bit (CV_8UC1) or 12/16-bit (CV_16UC1)
//     images as the scanner's frames.
// Determinism: the mean image does not depend on the thread count; all randomness comes from
// the Rng argument, so an image depends only on (sensor, target, options, pose, rng state).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "acquire/sim/calib_pattern.h"
#include "acquire/sim/sim_config.h"
#include "calib/target.h"
#include "core/random.h"
#include "io/scan_dir.h"

namespace tracemet::sim {

// Light of the room in which the target images are taken, in electrons a pixel collects from a
// white (ρ = 1) Lambertian surface.
struct CalibIllumination {
  // Uniform light from the whole hemisphere: the same irradiance at every tilt. Default 2000 e-.
  double diffuse_electrons = 2000.0;
  // A distant lamp, irradiance ∝ cos of incidence (Lambert). Default 5500 e- at normal
  // incidence: with the defaults a white plate at 25° tilt gives ~6.3k e- = 160 DN at 8 bit.
  double directional_electrons = 5500.0;
  // Propagation direction of the lamp's light, camera frame, unit; default along the optical
  // axis (a ring light at the lens).
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
  // What a pixel that misses the plate sees (a dark wall behind the target), e-. Default 400.
  double background_electrons = 400.0;

  void validate(const std::string& where) const;  // InputError naming the field
};

struct CalibRenderOptions {
  CalibPatternOptions pattern;
  CalibIllumination illumination;
  // Optics: Gaussian blur σ, px (>= 0; 0 = none). Default 0.7 px, a sharp lens at f/8.
  double blur_sigma_px = 0.7;
  // N x N sub-pixel rays in pixels crossing an edge or near the laser sheet, 1..32. Default 8
  // (1/64 px² area resolution; only the few edge pixels pay for it).
  int subsamples = 8;
  // Laser images: fraction of the room light left on (0..1), so that the pattern shows faintly
  // under the stripe as in real light-plane images. Default 0.1.
  double laser_pattern_visibility = 0.1;
  // Laser images: the stripe is reflected by the print (dark on black squares and circles);
  // false = by a white plate everywhere (the stripe is uniform; for analytic tests).
  bool laser_modulated_by_pattern = true;
  // Laser images: pixels whose corners are all farther than band_widths·ω from the sheet get
  // no laser light (exp(-2·4²) ≈ 1e-14 of the peak). 2..20. Default 4.
  double band_widths = 4.0;

  // InputError naming the field as in the calibration-set JSON ("<where>: optics.blur_sigma_px",
  // "<where>: pattern.margin_mm", ...); needs the target for the pattern options.
  void validate(const Target& target, const std::string& where) const;
};

enum class CalibImageKind {
  kTarget,  // room light, no laser (intrinsic views and stage-motion captures)
  kLaser,   // laser sheet on the plate, room light dimmed to laser_pattern_visibility
};
[[nodiscard]] std::string to_string(CalibImageKind kind);  // "target" | "laser"

struct RenderedCalibImage {
  cv::Mat image;                      // CV_8UC1 or CV_16UC1, ROI size
  std::int64_t saturated_pixels = 0;  // clipped at the full well or at 2^bits - 1
  std::int64_t supersampled_pixels = 0;
};

class CalibrationRenderer {
 public:
  // Validates everything (InputError) and back-projects every pixel corner of the ROI once
  // (NumericalError if one cannot be back-projected). roi.width == 0 means the full sensor.
  // Keeps copies of its arguments; render() is const and thread-safe.
  CalibrationRenderer(const SimConfig& sensor, const Target& target,
                      const CalibRenderOptions& options, const Roi& roi = Roi{});

  // Noise-free mean electrons of every ROI pixel (CV_64FC1), after the blur, before clipping.
  [[nodiscard]] cv::Mat mean_electrons(const Eigen::Isometry3d& cam_from_target,
                                       CalibImageKind kind,
                                       std::int64_t* supersampled_pixels = nullptr) const;
  // The image as the camera records it (noise, quantisation; see the file comment).
  [[nodiscard]] RenderedCalibImage render(const Eigen::Isometry3d& cam_from_target,
                                          CalibImageKind kind, Rng& rng) const;

  [[nodiscard]] const Roi& roi() const { return roi_; }
  [[nodiscard]] const SimConfig& sensor() const { return sensor_; }
  [[nodiscard]] const TargetPattern& pattern() const { return pattern_; }
  [[nodiscard]] const CalibRenderOptions& options() const { return options_; }

 private:
  SimConfig sensor_;
  CalibRenderOptions options_;
  TargetPattern pattern_;
  Roi roi_;
  // Corner rays, (roi.width + 1) x (roi.height + 1), row-major, camera frame: central models
  // p = s·(a, b, 1), s > 0; telecentric p = (a, b, 0) + s·(0, 0, 1).
  std::vector<Eigen::Vector2d> corner_ab_;
};

// Converts a mean-electron image (CV_64FC1) to the sensor's digital image with the noise,
// clipping and quantisation of `photometry` and `bit_depth` (sim_config.h), consuming one
// normal deviate per pixel in row-major order when noise is on. Counts saturated pixels.
[[nodiscard]] RenderedCalibImage digitise(const cv::Mat& mean_electrons,
                                          const PhotometryConfig& photometry, int bit_depth,
                                          Rng& rng);

// One-shot convenience for tests: one image of `target` at `cam_from_target`.
[[nodiscard]] RenderedCalibImage render_calibration_image(const SimConfig& sensor,
                                                          const Target& target,
                                                          const CalibRenderOptions& options,
                                                          const Eigen::Isometry3d& cam_from_target,
                                                          CalibImageKind kind, std::uint64_t seed,
                                                          const Roi& roi = Roi{});

}  // namespace tracemet::sim
