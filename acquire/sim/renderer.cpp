#include "acquire/sim/renderer.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/random.h"

namespace tracemet::sim {
namespace {

// Beyond this many ω from the sheet the irradiance is < exp(-72) of the peak: skip the shadow
// test and return 0.
constexpr double kSignalCutoffWidths = 6.0;
// Offset of a shadow ray's origin along the surface normal, mm: far above the rounding of a
// hit point (~1e-13 mm) and far below anything measurable.
constexpr double kShadowOffsetMm = 1e-7;
// Telecentric rays are lines; their origin is moved this far (plus the artefact's extent)
// towards the camera so that the whole part lies ahead of it.
constexpr double kTelecentricBackoffMm = 1000.0;

}  // namespace

std::uint64_t frame_seed(std::uint64_t scan_seed, int frame) {
  return splitmix64(splitmix64(scan_seed) ^
                    (0xD1B54A32D192ED03ull * (static_cast<std::uint64_t>(frame) + 1)));
}

std::uint64_t stage_noise_seed(std::uint64_t scan_seed) {
  // frame_seed uses the multipliers (frame + 1) >= 1; index 0 is free for the stage stream.
  return splitmix64(splitmix64(scan_seed) ^ 0x5354414745ull);
}

FrameRenderer::FrameRenderer(const SimConfig& config, const Artefact& artefact)
    : config_(config), artefact_(artefact) {
  config_.validate();
  const Eigen::Matrix3d r_t = config_.cam_from_artefact.linear().transpose();
  const Eigen::Vector3d t = config_.cam_from_artefact.translation();
  laser_normal_a_ = r_t * config_.laser.plane.normal;
  laser_direction_a_ = r_t * config_.laser.direction;
  stage_shift_a_ = -(r_t * config_.stage.direction);
  omega_mm_ = 0.5 * config_.laser.line_width_mm;

  double backoff = 0.0;
  if (config_.camera.is_telecentric()) {
    const Aabb b = artefact_.bounds();
    double reach = 0.0;
    for (int k = 0; k < 8; ++k) {
      const Eigen::Vector3d corner((k & 1) ? b.max.x() : b.min.x(), (k & 2) ? b.max.y() : b.min.y(),
                                   (k & 4) ? b.max.z() : b.min.z());
      reach = std::max(reach, (config_.cam_from_artefact * corner).norm());
    }
    backoff = reach + kTelecentricBackoffMm;
  }
  const Roi& roi = config_.roi;
  auto fill = [&](Rays& rays, int w, int h, double offset, bool unit) {
    rays.origin.resize(static_cast<std::size_t>(w) * h);
    rays.direction.resize(static_cast<std::size_t>(w) * h);
    for (int row = 0; row < h; ++row) {
      for (int col = 0; col < w; ++col) {
        const Eigen::Vector2d uv(roi.x + col + offset, roi.y + row + offset);
        const auto ray = back_project(config_.camera, uv);
        if (!ray || !(ray->direction.z() > 1e-9)) {
          throw NumericalError("virtual scanner: pixel (" + std::to_string(uv.x()) + ", " +
                               std::to_string(uv.y()) +
                               ") cannot be back-projected (distortion too strong at the ROI "
                               "border?); shrink the ROI or reduce the distortion");
        }
        // Scaled to unit camera-z, so that bilinear interpolation between corners is exact for
        // the undistorted central and telecentric models.
        const Eigen::Vector3d d_cam = ray->direction / ray->direction.z();
        const Eigen::Vector3d o_cam = ray->origin - backoff * ray->direction;
        const std::size_t i = static_cast<std::size_t>(row) * w + col;
        rays.origin[i] = r_t * (o_cam - t);
        rays.direction[i] =
            unit ? Eigen::Vector3d(r_t * ray->direction) : Eigen::Vector3d(r_t * d_cam);
      }
    }
  };
  fill(centres_, roi.width, roi.height, 0.0, true);
  fill(corners_, roi.width + 1, roi.height + 1, -0.5, false);
}

double FrameRenderer::laser_signal(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                                   double plane_offset, const Eigen::Vector3d& shift) const {
  const Ray ray{origin + shift, direction.normalized()};
  const auto hit = artefact_.intersect(ray);
  if (!hit) return 0.0;
  const double s = laser_normal_a_.dot(hit->point) + plane_offset;
  if (std::abs(s) > kSignalCutoffWidths * omega_mm_) return 0.0;
  const double cos_incidence = -hit->normal.dot(laser_direction_a_);  // Lambert, seed 004 3.10
  if (cos_incidence <= 0.0) return 0.0;
  // Laser shadow: the light reaches the point only if nothing lies between it and the laser.
  const Ray to_laser{hit->point + kShadowOffsetMm * hit->normal, -laser_direction_a_};
  if (artefact_.intersect(to_laser)) return 0.0;
  return config_.photometry.peak_electrons * cos_incidence *
         std::exp(-2.0 * s * s / (omega_mm_ * omega_mm_));
}

RenderedFrame FrameRenderer::render(double reading, Rng& rng) const {
  RenderedFrame out;
  const cv::Mat mean = compute_mean(reading, &out.supersampled_pixels);
  const PhotometryConfig& p = config_.photometry;
  const int w = config_.roi.width, h = config_.roi.height;
  const double max_dn = std::ldexp(1.0, config_.bit_depth) - 1.0;
  out.image = cv::Mat(h, w, config_.bit_depth == 8 ? CV_8UC1 : CV_16UC1);
  const double lit_threshold = 1e-3 * p.peak_electrons;
  for (int row = 0; row < h; ++row) {
    const double* m = mean.ptr<double>(row);
    for (int col = 0; col < w; ++col) {
      const double e = m[col];
      if (e - p.ambient_electrons > lit_threshold) {
        ++out.lit_pixels;
        if (row == 0 || row == h - 1) ++out.lit_border_pixels;
      }
      bool saturated = false;
      const double dn = digitise_pixel(e, p, max_dn, rng, &saturated);
      if (saturated) ++out.saturated_pixels;
      if (config_.bit_depth == 8) {
        out.image.at<std::uint8_t>(row, col) = static_cast<std::uint8_t>(dn);
      } else {
        out.image.at<std::uint16_t>(row, col) = static_cast<std::uint16_t>(dn);
      }
    }
  }
  return out;
}

cv::Mat FrameRenderer::mean_electrons(double reading) const {
  return compute_mean(reading, nullptr);
}

cv::Mat FrameRenderer::compute_mean(double reading, std::int64_t* supersampled) const {
  const int w = config_.roi.width, h = config_.roi.height;
  const Eigen::Vector3d shift = reading * stage_shift_a_;
  const double plane_offset =
      config_.laser.plane.normal.dot(config_.cam_from_artefact.translation()) +
      config_.laser.plane.d + reading * config_.laser.plane.normal.dot(config_.stage.direction);
  const double band = config_.sampling.band_widths * omega_mm_;

  // 1. Coarse pass at pixel centres.
  const std::size_t n = static_cast<std::size_t>(w) * h;
  std::vector<double> s(n, std::numeric_limits<double>::quiet_NaN());
  std::vector<int> id(n, -1);
  for (std::size_t i = 0; i < n; ++i) {
    const Ray ray{centres_.origin[i] + shift, centres_.direction[i]};
    const auto hit = artefact_.intersect(ray);
    if (!hit) continue;
    s[i] = laser_normal_a_.dot(hit->point) + plane_offset;
    id[i] = hit->surface_id;
  }

  // 2 + 3. Supersample the pixels whose s-range (centre, midpoints towards same-patch
  // neighbours, values of other-patch neighbours) comes within the band.
  cv::Mat mean(h, w, CV_64FC1, cv::Scalar(config_.photometry.ambient_electrons));
  const int su = config_.sampling.subsamples_u, sv = config_.sampling.subsamples_v;
  const double inv_samples = 1.0 / (su * sv);
  const int cw = w + 1;
  for (int row = 0; row < h; ++row) {
    for (int col = 0; col < w; ++col) {
      const std::size_t i = static_cast<std::size_t>(row) * w + col;
      const bool hit_i = id[i] >= 0;
      double lo = std::numeric_limits<double>::infinity();
      double hi = -std::numeric_limits<double>::infinity();
      auto include = [&](double v) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      };
      if (hit_i) include(s[i]);
      const int nr[4] = {row - 1, row + 1, row, row};
      const int nc[4] = {col, col, col - 1, col + 1};
      for (int k = 0; k < 4; ++k) {
        if (nr[k] < 0 || nr[k] >= h || nc[k] < 0 || nc[k] >= w) continue;
        const std::size_t j = static_cast<std::size_t>(nr[k]) * w + nc[k];
        if (id[j] < 0) continue;
        include((hit_i && id[j] == id[i]) ? 0.5 * (s[i] + s[j]) : s[j]);
      }
      if (!(lo <= band && hi >= -band)) continue;
      if (supersampled) ++*supersampled;
      const std::size_t c00 = static_cast<std::size_t>(row) * cw + col;
      const std::size_t c01 = c00 + 1, c10 = c00 + cw, c11 = c10 + 1;
      double sum = 0.0;
      for (int b = 0; b < sv; ++b) {
        const double fv = (b + 0.5) / sv;
        for (int a = 0; a < su; ++a) {
          const double fu = (a + 0.5) / su;
          const double w00 = (1 - fu) * (1 - fv), w01 = fu * (1 - fv), w10 = (1 - fu) * fv,
                       w11 = fu * fv;
          const Eigen::Vector3d o = w00 * corners_.origin[c00] + w01 * corners_.origin[c01] +
                                    w10 * corners_.origin[c10] + w11 * corners_.origin[c11];
          const Eigen::Vector3d d = w00 * corners_.direction[c00] + w01 * corners_.direction[c01] +
                                    w10 * corners_.direction[c10] + w11 * corners_.direction[c11];
          sum += laser_signal(o, d, plane_offset, shift);
        }
      }
      mean.at<double>(row, col) += sum * inv_samples;
    }
  }
  return mean;
}

RenderedFrame render_frame(const SimConfig& config, const Artefact& artefact,
                           double stage_reading_mm, Rng& rng) {
  const FrameRenderer renderer(config, artefact);
  return renderer.render(stage_reading_mm, rng);
}

}  // namespace tracemet::sim
