#include "acquire/sim/calib_pattern.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "acquire/sim/calib_field.h"
#include "core/error.h"

namespace tracemet::sim {
namespace {

std::string num(double x) {
  std::ostringstream os;
  os.precision(12);
  os << x;
  return os.str();
}

bool is_circles(const Target& t) { return t.type != TargetType::kChessboard; }

}  // namespace

void CalibPatternOptions::validate(const Target& target, const std::string& where) const {
  const double p = target.pitch_mm;
  require(std::isfinite(circle_diameter_mm) && circle_diameter_mm >= 0.0,
          calib_field(where, "circle_diameter_mm"), "must be finite and >= 0 (0 = 0.5 x pitch)");
  if (!is_circles(target)) {
    require(circle_diameter_mm == 0.0, calib_field(where, "circle_diameter_mm"),
            "is only for circle targets; target '" + target.id + "' is a chessboard");
  } else {
    const double spacing = target.type == TargetType::kAsymmetricCircles ? std::sqrt(2.0) * p : p;
    const double diameter = circle_diameter_mm > 0.0 ? circle_diameter_mm : 0.5 * p;
    require(diameter < spacing, calib_field(where, "circle_diameter_mm"),
            "circles of " + num(diameter) + " mm touch (nearest centres " + num(spacing) +
                " mm apart); use a smaller diameter");
  }
  require(std::isfinite(margin_mm) && margin_mm >= 0.0, calib_field(where, "margin_mm"),
          "must be finite and >= 0 (0 = one pitch)");
  require(std::isfinite(white_reflectance) && white_reflectance > 0.0 && white_reflectance <= 1.0,
          calib_field(where, "white_reflectance"), "must be in (0, 1]");
  require(std::isfinite(black_reflectance) && black_reflectance >= 0.0 &&
              black_reflectance < white_reflectance,
          calib_field(where, "black_reflectance"), "must be in [0, white_reflectance)");
}

TargetPattern::TargetPattern(const Target& target, const CalibPatternOptions& options)
    : target_(target), options_(options) {
  target_.validate("target '" + target_.id + "'");
  options_.validate(target_, "pattern");
  pitch_ = target_.pitch_mm;
  margin_ = options_.margin_mm > 0.0 ? options_.margin_mm : pitch_;
  if (is_circles(target_)) {
    radius_ =
        0.5 * (options_.circle_diameter_mm > 0.0 ? options_.circle_diameter_mm : 0.5 * pitch_);
    const double max_x = target_.type == TargetType::kAsymmetricCircles
                             ? (2.0 * (target_.cols - 1) + 1.0) * pitch_
                             : (target_.cols - 1) * pitch_;
    pat_x0_ = -radius_;
    pat_y0_ = -radius_;
    pat_x1_ = max_x + radius_;
    pat_y1_ = (target_.rows - 1) * pitch_ + radius_;
  } else {
    pat_x0_ = -pitch_;
    pat_y0_ = -pitch_;
    pat_x1_ = target_.cols * pitch_;
    pat_y1_ = target_.rows * pitch_;
  }
  plate_x0_ = pat_x0_ - margin_;
  plate_y0_ = pat_y0_ - margin_;
  plate_x1_ = pat_x1_ + margin_;
  plate_y1_ = pat_y1_ + margin_;
}

std::array<Eigen::Vector3d, 4> TargetPattern::plate_corners() const {
  return {Eigen::Vector3d(plate_x0_, plate_y0_, 0.0), Eigen::Vector3d(plate_x1_, plate_y0_, 0.0),
          Eigen::Vector3d(plate_x1_, plate_y1_, 0.0), Eigen::Vector3d(plate_x0_, plate_y1_, 0.0)};
}

std::array<Eigen::Vector3d, 4> TargetPattern::pattern_corners() const {
  return {Eigen::Vector3d(pat_x0_, pat_y0_, 0.0), Eigen::Vector3d(pat_x1_, pat_y0_, 0.0),
          Eigen::Vector3d(pat_x1_, pat_y1_, 0.0), Eigen::Vector3d(pat_x0_, pat_y1_, 0.0)};
}

double TargetPattern::reflectance(double x, double y) const {
  if (!(x >= plate_x0_ && x < plate_x1_ && y >= plate_y0_ && y < plate_y1_)) return -1.0;
  const double white = options_.white_reflectance, black = options_.black_reflectance;
  if (!(x >= pat_x0_ && x < pat_x1_ && y >= pat_y0_ && y < pat_y1_)) return white;
  if (!is_circles(target_)) {
    const long ix = static_cast<long>(std::floor(x / pitch_));
    const long iy = static_cast<long>(std::floor(y / pitch_));
    return ((ix + iy) & 1) ? white : black;
  }
  const bool asym = target_.type == TargetType::kAsymmetricCircles;
  const double spacing = asym ? 2.0 * pitch_ : pitch_;
  const long i0 = std::lround(y / pitch_);
  // The nearest centre of row i is the only candidate of that row (radius < spacing / 2);
  // rows i0 ± 1 matter for the asymmetric grid, whose diagonal neighbours are closest.
  for (long i = std::max(0L, i0 - 1); i <= std::min<long>(target_.rows - 1, i0 + 1); ++i) {
    const double offset = asym ? static_cast<double>(i % 2) * pitch_ : 0.0;
    const long j = std::lround((x - offset) / spacing);
    if (j < 0 || j >= target_.cols) continue;
    const double dx = x - (offset + j * spacing), dy = y - i * pitch_;
    if (dx * dx + dy * dy <= radius_ * radius_) return black;
  }
  return white;
}

bool TargetPattern::uniform(double x0, double y0, double x1, double y1) const {
  // Entirely off the plate, or crossing its border.
  const bool off = x1 < plate_x0_ || x0 >= plate_x1_ || y1 < plate_y0_ || y0 >= plate_y1_;
  if (off) return true;
  const bool on = x0 >= plate_x0_ && x1 < plate_x1_ && y0 >= plate_y0_ && y1 < plate_y1_;
  if (!on) return false;
  // In the margin only.
  const bool outside_pattern = x1 < pat_x0_ || x0 >= pat_x1_ || y1 < pat_y0_ || y0 >= pat_y1_;
  if (outside_pattern) return true;
  if (!is_circles(target_)) {
    const bool inside_pattern = x0 >= pat_x0_ && x1 < pat_x1_ && y0 >= pat_y0_ && y1 < pat_y1_;
    return inside_pattern && std::floor(x0 / pitch_) == std::floor(x1 / pitch_) &&
           std::floor(y0 / pitch_) == std::floor(y1 / pitch_);
  }
  // Circles: every circle near the box must contain it entirely or miss it entirely.
  const bool asym = target_.type == TargetType::kAsymmetricCircles;
  const double spacing = asym ? 2.0 * pitch_ : pitch_;
  const long i_lo = std::max(0L, static_cast<long>(std::floor((y0 - radius_) / pitch_)));
  const long i_hi =
      std::min<long>(target_.rows - 1, static_cast<long>(std::ceil((y1 + radius_) / pitch_)));
  const double r2 = radius_ * radius_;
  for (long i = i_lo; i <= i_hi; ++i) {
    const double offset = asym ? static_cast<double>(i % 2) * pitch_ : 0.0;
    const long j_lo =
        std::max(0L, static_cast<long>(std::floor((x0 - radius_ - offset) / spacing)));
    const long j_hi = std::min<long>(
        target_.cols - 1, static_cast<long>(std::ceil((x1 + radius_ - offset) / spacing)));
    for (long j = j_lo; j <= j_hi; ++j) {
      const double cx = offset + j * spacing, cy = i * pitch_;
      // Nearest and farthest point of the box from the centre.
      const double nx = std::clamp(cx, x0, x1) - cx, ny = std::clamp(cy, y0, y1) - cy;
      const double fx = std::max(std::abs(x0 - cx), std::abs(x1 - cx));
      const double fy = std::max(std::abs(y0 - cy), std::abs(y1 - cy));
      const bool misses = nx * nx + ny * ny > r2;
      const bool inside = fx * fx + fy * fy < r2;
      if (!misses && !inside) return false;
    }
  }
  return true;
}

}  // namespace tracemet::sim
