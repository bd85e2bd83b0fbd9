#include "acquire/sim/calib_renderer.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "acquire/sim/calib_field.h"
#include "acquire/sim/renderer.h"
#include "core/error.h"

namespace tracemet::sim {
namespace {

// Smallest cos between the plate normal and the direction to the camera that still renders:
// below it the plate is seen edge-on or from behind.
constexpr double kMinViewCos = 1e-6;

// Where a ray meets the plate: target-frame (x, y), signed distance s from the laser sheet.
struct PlatePoint {
  double x = 0, y = 0, s = 0;
  bool valid = false;
};

// Per-view constants of the plate and the laser sheet.
struct ViewGeometry {
  Eigen::Vector3d n;    // plate normal (+z of the target) in the camera frame
  double c = 0;         // plane n·p = c
  Eigen::Vector3d t;    // target origin in the camera frame
  Eigen::Vector3d ex;   // target x axis in the camera frame
  Eigen::Vector3d ey;   // target y axis
  Eigen::Vector3d n_l;  // laser sheet normal
  double d_l = 0;       // laser sheet offset
  bool telecentric = false;

  [[nodiscard]] PlatePoint at(double a, double b) const {
    PlatePoint q;
    Eigen::Vector3d p;
    if (telecentric) {
      // p = (a, b, 0) + s (0, 0, 1); n.z > 0 checked per view.
      const double s = (c - n.x() * a - n.y() * b) / n.z();
      p = Eigen::Vector3d(a, b, s);
    } else {
      const double den = n.x() * a + n.y() * b + n.z();
      if (!(den > 0.0)) return q;  // ray parallel to or leaving the plane (c > 0 per view)
      const double s = c / den;
      p = Eigen::Vector3d(s * a, s * b, s);
    }
    const Eigen::Vector3d rel = p - t;
    q.x = ex.dot(rel);
    q.y = ey.dot(rel);
    q.s = n_l.dot(p) + d_l;
    q.valid = std::isfinite(q.x) && std::isfinite(q.y);
    return q;
  }
};

Roi resolve_roi(const SimConfig& sensor, const Roi& roi) {
  if (roi.width == 0 && roi.height == 0 && roi.x == 0 && roi.y == 0)
    return Roi{0, 0, sensor.camera.width, sensor.camera.height};
  require(roi.width > 0 && roi.height > 0 && roi.x >= 0 && roi.y >= 0 &&
              roi.x + roi.width <= sensor.camera.width &&
              roi.y + roi.height <= sensor.camera.height,
          "calibration images: roi",
          "must lie inside the " + std::to_string(sensor.camera.width) + "x" +
              std::to_string(sensor.camera.height) + " sensor (width 0 = full sensor)");
  return roi;
}

// Separable Gaussian blur, radius ceil(4σ), replicated border; deterministic, in place.
void gaussian_blur(cv::Mat& image, double sigma) {
  if (!(sigma > 0.0)) return;
  const int radius = static_cast<int>(std::ceil(4.0 * sigma));
  std::vector<double> k(2 * radius + 1);
  double sum = 0.0;
  for (int i = -radius; i <= radius; ++i) {
    k[i + radius] = std::exp(-0.5 * i * i / (sigma * sigma));
    sum += k[i + radius];
  }
  for (double& v : k) v /= sum;
  const int w = image.cols, h = image.rows;
  cv::Mat tmp(h, w, CV_64FC1);
  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& range) {
    for (int r = range.begin(); r != range.end(); ++r) {
      const double* in = image.ptr<double>(r);
      double* out = tmp.ptr<double>(r);
      for (int c = 0; c < w; ++c) {
        double acc = 0.0;
        if (c >= radius && c + radius < w) {  // interior: no clamping
          const double* p = in + c - radius;
          for (int i = 0; i <= 2 * radius; ++i) acc += k[i] * p[i];
        } else {
          for (int i = -radius; i <= radius; ++i)
            acc += k[i + radius] * in[std::clamp(c + i, 0, w - 1)];
        }
        out[c] = acc;
      }
    }
  });
  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& range) {
    for (int r = range.begin(); r != range.end(); ++r) {
      double* out = image.ptr<double>(r);
      for (int c = 0; c < w; ++c) out[c] = 0.0;
      for (int i = -radius; i <= radius; ++i) {
        const double* in = tmp.ptr<double>(std::clamp(r + i, 0, h - 1));
        const double ki = k[i + radius];
        for (int c = 0; c < w; ++c) out[c] += ki * in[c];
      }
    }
  });
}

}  // namespace

std::string to_string(CalibImageKind kind) {
  return kind == CalibImageKind::kLaser ? "laser" : "target";
}

void CalibIllumination::validate(const std::string& where) const {
  auto nonneg = [&](double v, const char* key) {
    require(std::isfinite(v) && v >= 0.0, calib_field(where, key), "must be finite and >= 0");
  };
  nonneg(diffuse_electrons, "diffuse_electrons");
  nonneg(directional_electrons, "directional_electrons");
  nonneg(background_electrons, "background_electrons");
  require(direction.allFinite() && std::abs(direction.norm() - 1.0) <= 1e-6,
          calib_field(where, "direction"), "must be a unit vector");
  require(diffuse_electrons + directional_electrons > 0.0, where,
          "diffuse_electrons + directional_electrons must be > 0 (the target would be black)");
}

void CalibRenderOptions::validate(const Target& target, const std::string& where) const {
  pattern.validate(target, calib_field(where, "pattern"));
  illumination.validate(calib_field(where, "illumination"));
  require(std::isfinite(blur_sigma_px) && blur_sigma_px >= 0.0 && blur_sigma_px <= 20.0,
          calib_field(where, "optics.blur_sigma_px"), "must be in [0, 20] px");
  require(subsamples >= 1 && subsamples <= 32, calib_field(where, "sampling.subsamples"),
          "must be in 1..32");
  require(std::isfinite(laser_pattern_visibility) && laser_pattern_visibility >= 0.0 &&
              laser_pattern_visibility <= 1.0,
          calib_field(where, "laser_images.pattern_visibility"), "must be in [0, 1]");
  require(std::isfinite(band_widths) && band_widths >= 2.0 && band_widths <= 20.0,
          calib_field(where, "sampling.band_widths"), "must be in 2..20");
}

CalibrationRenderer::CalibrationRenderer(const SimConfig& sensor, const Target& target,
                                         const CalibRenderOptions& options, const Roi& roi)
    : sensor_(sensor), options_(options), pattern_(target, options.pattern) {
  sensor_.validate("calibration images: sensor");
  options_.validate(target, "calibration images");
  roi_ = resolve_roi(sensor_, roi);
  const int cw = roi_.width + 1, ch = roi_.height + 1;
  corner_ab_.assign(static_cast<std::size_t>(cw) * ch, Eigen::Vector2d::Zero());
  const Camera& cam = sensor_.camera;
  std::vector<char> ok(corner_ab_.size(), 0);
  tbb::parallel_for(tbb::blocked_range<int>(0, ch), [&](const tbb::blocked_range<int>& range) {
    for (int r = range.begin(); r != range.end(); ++r) {
      for (int c = 0; c < cw; ++c) {
        const std::size_t i = static_cast<std::size_t>(r) * cw + c;
        const auto ray = back_project(cam, Eigen::Vector2d(roi_.x + c - 0.5, roi_.y + r - 0.5));
        if (!ray || !(ray->direction.z() > 1e-9)) continue;
        corner_ab_[i] = cam.is_telecentric()
                            ? Eigen::Vector2d(ray->origin.x(), ray->origin.y())
                            : Eigen::Vector2d(ray->direction.x() / ray->direction.z(),
                                              ray->direction.y() / ray->direction.z());
        ok[i] = 1;
      }
    }
  });
  for (std::size_t i = 0; i < ok.size(); ++i) {
    if (!ok[i]) {
      const int c = static_cast<int>(i % cw), r = static_cast<int>(i / cw);
      throw NumericalError("calibration images: pixel corner (" + std::to_string(roi_.x + c - 0.5) +
                           ", " + std::to_string(roi_.y + r - 0.5) +
                           ") cannot be back-projected (distortion too strong at the border?); "
                           "use a smaller roi or reduce the distortion");
    }
  }
}

cv::Mat CalibrationRenderer::mean_electrons(const Eigen::Isometry3d& cam_from_target,
                                            CalibImageKind kind,
                                            std::int64_t* supersampled_pixels) const {
  const Eigen::Matrix3d r = cam_from_target.linear();
  require(r.allFinite() && (r.transpose() * r - Eigen::Matrix3d::Identity()).norm() < 1e-9 &&
              r.determinant() > 0.0 && cam_from_target.translation().allFinite(),
          "calibration images: cam_from_target",
          "must be a rigid transform (rotation within 1e-9)");
  ViewGeometry g;
  g.n = r.col(2);
  g.t = cam_from_target.translation();
  g.c = g.n.dot(g.t);
  g.ex = r.col(0);
  g.ey = r.col(1);
  g.n_l = sensor_.laser.plane.normal;
  g.d_l = sensor_.laser.plane.d;
  g.telecentric = sensor_.camera.is_telecentric();
  // The printed side faces -z of the target: it is visible when the camera lies on that side.
  const double view_cos = g.telecentric ? g.n.z() : g.c / g.t.norm();
  require(view_cos > kMinViewCos, "calibration images: cam_from_target",
          "the camera sees the target edge-on or from behind (its +z axis must point away from "
          "the camera)");

  const CalibIllumination& il = options_.illumination;
  const double irradiance =
      il.diffuse_electrons + il.directional_electrons * std::max(0.0, g.n.dot(il.direction));
  const bool laser = kind == CalibImageKind::kLaser;
  const double room = laser ? options_.laser_pattern_visibility : 1.0;
  const double laser_peak = sensor_.photometry.peak_electrons *
                            std::max(0.0, g.n.dot(sensor_.laser.direction));  // Lambert
  const double omega = 0.5 * sensor_.laser.line_width_mm;
  const double inv_omega2 = 1.0 / (omega * omega);
  const double band = options_.band_widths * omega;
  const double white = options_.pattern.white_reflectance;
  const bool modulated = options_.laser_modulated_by_pattern;
  const double ambient = sensor_.photometry.ambient_electrons;
  const TargetPattern& pattern = pattern_;

  auto radiance = [&](const PlatePoint& q) {
    if (!q.valid) return room * il.background_electrons;
    const double rho = pattern.reflectance(q.x, q.y);
    if (rho < 0.0) return room * il.background_electrons;
    double e = room * rho * irradiance;
    if (laser)
      e += (modulated ? rho : white) * laser_peak * std::exp(-2.0 * q.s * q.s * inv_omega2);
    return e;
  };

  const int w = roi_.width, h = roi_.height, cw = w + 1;
  const int n_sub = options_.subsamples;
  const double inv_samples = 1.0 / (n_sub * n_sub);
  cv::Mat mean(h, w, CV_64FC1);
  std::vector<std::int64_t> row_supersampled(h, 0);
  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& range) {
    std::vector<PlatePoint> top(cw), bottom(cw);
    for (int row = range.begin(); row != range.end(); ++row) {
      const Eigen::Vector2d* ab0 = &corner_ab_[static_cast<std::size_t>(row) * cw];
      const Eigen::Vector2d* ab1 = ab0 + cw;
      // The bottom corners of a row are the top corners of the next one.
      if (row == range.begin()) {
        for (int c = 0; c < cw; ++c) top[c] = g.at(ab0[c].x(), ab0[c].y());
      } else {
        std::swap(top, bottom);
      }
      for (int c = 0; c < cw; ++c) bottom[c] = g.at(ab1[c].x(), ab1[c].y());
      double* out = mean.ptr<double>(row);
      for (int col = 0; col < w; ++col) {
        const PlatePoint* k[4] = {&top[col], &top[col + 1], &bottom[col], &bottom[col + 1]};
        bool simple = k[0]->valid && k[1]->valid && k[2]->valid && k[3]->valid;
        if (simple) {
          double x0 = k[0]->x, x1 = x0, y0 = k[0]->y, y1 = y0;
          double s0 = k[0]->s, s1 = s0;
          for (int i = 1; i < 4; ++i) {
            x0 = std::min(x0, k[i]->x);
            x1 = std::max(x1, k[i]->x);
            y0 = std::min(y0, k[i]->y);
            y1 = std::max(y1, k[i]->y);
            s0 = std::min(s0, k[i]->s);
            s1 = std::max(s1, k[i]->s);
          }
          simple = pattern.uniform(x0, y0, x1, y1) && !(laser && s0 <= band && s1 >= -band);
          if (simple) {
            PlatePoint centre;
            centre.x = 0.25 * (k[0]->x + k[1]->x + k[2]->x + k[3]->x);
            centre.y = 0.25 * (k[0]->y + k[1]->y + k[2]->y + k[3]->y);
            centre.s = std::numeric_limits<double>::infinity();  // no laser light
            centre.valid = true;
            out[col] = ambient + radiance(centre);
            continue;
          }
        }
        ++row_supersampled[row];
        const Eigen::Vector2d& a00 = ab0[col];
        const Eigen::Vector2d& a01 = ab0[col + 1];
        const Eigen::Vector2d& a10 = ab1[col];
        const Eigen::Vector2d& a11 = ab1[col + 1];
        double sum = 0.0;
        for (int b = 0; b < n_sub; ++b) {
          const double fv = (b + 0.5) / n_sub;
          for (int a = 0; a < n_sub; ++a) {
            const double fu = (a + 0.5) / n_sub;
            const Eigen::Vector2d ab = (1 - fu) * (1 - fv) * a00 + fu * (1 - fv) * a01 +
                                       (1 - fu) * fv * a10 + fu * fv * a11;
            sum += radiance(g.at(ab.x(), ab.y()));
          }
        }
        out[col] = ambient + sum * inv_samples;
      }
    }
  });
  gaussian_blur(mean, options_.blur_sigma_px);
  if (supersampled_pixels) {
    *supersampled_pixels = 0;
    for (std::int64_t n : row_supersampled) *supersampled_pixels += n;
  }
  return mean;
}

RenderedCalibImage digitise(const cv::Mat& mean, const PhotometryConfig& p, int bit_depth,
                            Rng& rng) {
  require(mean.type() == CV_64FC1, "digitise", "needs a CV_64FC1 mean-electron image");
  require(bit_depth == 8 || bit_depth == 12 || bit_depth == 16, "digitise: bit_depth",
          "must be 8, 12 or 16");
  RenderedCalibImage out;
  const double max_dn = std::ldexp(1.0, bit_depth) - 1.0;
  out.image = cv::Mat(mean.rows, mean.cols, bit_depth == 8 ? CV_8UC1 : CV_16UC1);
  for (int row = 0; row < mean.rows; ++row) {
    const double* m = mean.ptr<double>(row);
    for (int col = 0; col < mean.cols; ++col) {
      bool saturated = false;
      const double dn = digitise_pixel(m[col], p, max_dn, rng, &saturated);
      if (saturated) ++out.saturated_pixels;
      if (bit_depth == 8) {
        out.image.at<std::uint8_t>(row, col) = static_cast<std::uint8_t>(dn);
      } else {
        out.image.at<std::uint16_t>(row, col) = static_cast<std::uint16_t>(dn);
      }
    }
  }
  return out;
}

RenderedCalibImage CalibrationRenderer::render(const Eigen::Isometry3d& cam_from_target,
                                               CalibImageKind kind, Rng& rng) const {
  std::int64_t supersampled = 0;
  const cv::Mat mean = mean_electrons(cam_from_target, kind, &supersampled);
  RenderedCalibImage out = digitise(mean, sensor_.photometry, sensor_.bit_depth, rng);
  out.supersampled_pixels = supersampled;
  return out;
}

RenderedCalibImage render_calibration_image(const SimConfig& sensor, const Target& target,
                                            const CalibRenderOptions& options,
                                            const Eigen::Isometry3d& cam_from_target,
                                            CalibImageKind kind, std::uint64_t seed,
                                            const Roi& roi) {
  const CalibrationRenderer renderer(sensor, target, options, roi);
  Rng rng(seed);
  return renderer.render(cam_from_target, kind, rng);
}

}  // namespace tracemet::sim
