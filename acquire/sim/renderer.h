// Frame rendering of the virtual scanner: one ROI image of the laser stripe on the artefact
// at a given stage reading.
//
// Per pixel (ROI pixel (c, r) is sensor pixel (roi.x + c, roi.y + r), covering
// [u - 0.5, u + 0.5] x [v - 0.5, v + 0.5]):
//  1. coarse pass: the ray through the pixel centre gives the visible surface point (FIRST hit:
//     hidden surfaces are never imaged) and its signed distance s from the laser sheet;
//  2. a pixel is supersampled when the range of s over it comes within band_widths·ω of the
//     sheet: the hull of s at its centre, of the midpoints towards 4-neighbours on the same
//     surface patch and of the full s of neighbours on another patch (an edge or occlusion lies
//     inside the pixel) or of hitting neighbours of a pixel that sees nothing; every other pixel
//     is background (its signal < exp(-2·band²) of the peak);
//  3. area sampling: a supersampled pixel's signal is the mean over an S_u x S_v grid of rays
//     (bilinear between the exactly back-projected pixel corners, exact for undistorted
//     pinhole/telecentric models, ~1e-9 mm otherwise) of
//        peak_electrons · max(0, -n·l) · exp(-2 s²/ω²) · [lit],
//     where lit = the ray from the point along -l (towards the laser) does not hit the part;
//  4. noise, full-well clip, quantisation and ADC clip (PhotometryConfig in sim_config.h).
//
// Threading: FrameRenderer::render is const and thread-safe; all randomness comes from the
// Rng argument, consumed in row-major pixel order (one normal deviate per pixel when noise is
// on), so a frame depends only on (config, artefact, reading, rng state).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "acquire/sim/artefact.h"
#include "acquire/sim/sim_config.h"
#include "core/random.h"

namespace tracemet::sim {

// One pixel's digital number from its mean signal in electrons, with the photometry of
// sim_config.h: Gaussian shot + read noise, full-well clip, rounding, ADC clip at max_dn.
// Sets *saturated when either clip applies. Shared by the scan and calibration renderers so
// that both sensors behave identically.
[[nodiscard]] inline double digitise_pixel(double mean_e, const PhotometryConfig& p,
                                           double max_dn, Rng& rng, bool* saturated) {
  double e = mean_e;
  if (p.noise) {
    const double var = (p.shot_noise ? std::max(e, 0.0) : 0.0) +
                       p.read_noise_electrons * p.read_noise_electrons;
    e += std::sqrt(var) * rng.normal();
  }
  *saturated = false;
  if (e >= p.full_well_electrons) {
    e = p.full_well_electrons;
    *saturated = true;
  }
  if (e < 0.0) e = 0.0;
  double dn = std::floor(p.dn_per_electron * e + p.black_level_dn + 0.5);
  if (dn >= max_dn) {
    dn = max_dn;
    *saturated = true;
  }
  return dn;
}

struct RenderedFrame {
  cv::Mat image;                      // CV_8UC1 (8 bit) or CV_16UC1 (12/16 bit), ROI size
  std::int64_t saturated_pixels = 0;  // pixels clipped at the full well or at 2^bits - 1
  std::int64_t supersampled_pixels = 0;
  std::int64_t lit_pixels = 0;         // pixels with laser signal > 1e-3 of the peak
  std::int64_t lit_border_pixels = 0;  // of those, in the first or last ROI row
};

class FrameRenderer {
 public:
  // Validates the config and back-projects every pixel centre and corner of the ROI once.
  // NumericalError if a ROI pixel cannot be back-projected. Keeps a reference to `artefact`.
  FrameRenderer(const SimConfig& config, const Artefact& artefact);

  [[nodiscard]] RenderedFrame render(double stage_reading_mm, Rng& rng) const;

  // Noise-free mean electrons of every ROI pixel (CV_64FC1), laser signal plus ambient, before
  // clipping: the expected image of the photometric model.
  [[nodiscard]] cv::Mat mean_electrons(double stage_reading_mm) const;

  [[nodiscard]] const SimConfig& config() const { return config_; }

 private:
  struct Rays {
    std::vector<Eigen::Vector3d> origin;  // artefact frame at reading 0
    // Artefact frame; unit for the centres, scaled to unit camera-z for the corners.
    std::vector<Eigen::Vector3d> direction;
  };
  [[nodiscard]] cv::Mat compute_mean(double stage_reading_mm, std::int64_t* supersampled) const;
  [[nodiscard]] double laser_signal(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                                    double plane_offset, const Eigen::Vector3d& shift) const;

  SimConfig config_;
  const Artefact& artefact_;
  Rays centres_;                       // roi.width * roi.height, row-major
  Rays corners_;                       // (roi.width + 1) * (roi.height + 1), row-major
  Eigen::Vector3d laser_normal_a_;     // laser sheet normal, artefact frame
  Eigen::Vector3d laser_direction_a_;  // light propagation, artefact frame
  Eigen::Vector3d stage_shift_a_;  // artefact-frame displacement of the camera per mm of reading
  double omega_mm_ = 0.0;
};

// One-shot convenience for tests: builds a FrameRenderer and renders one frame.
[[nodiscard]] RenderedFrame render_frame(const SimConfig& config, const Artefact& artefact,
                                         double stage_reading_mm, Rng& rng);

// Seed of frame `frame` of a scan with seed `scan_seed` (splitmix64 mixing), so frames can be
// rendered in any order or in parallel with identical results.
[[nodiscard]] std::uint64_t frame_seed(std::uint64_t scan_seed, int frame);
// Seed of the stage reading errors of a scan (StageConfig::position_noise_mm): a stream apart
// from every frame's, so that switching the stage noise on does not change the pixel noise.
[[nodiscard]] std::uint64_t stage_noise_seed(std::uint64_t scan_seed);

}  // namespace tracemet::sim
