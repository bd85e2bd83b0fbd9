#include "geometry/spatial_order.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>

namespace tracemet {
namespace {

constexpr int kBitsPerAxis = 21;  // 3 × 21 = 63 bits of the 64-bit key

// The bits of v (< 2^21) spread to every third position.
std::uint64_t spread_bits(std::uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}

}  // namespace

std::vector<std::size_t> morton_order(const std::vector<Eigen::Vector3d>& points) {
  Eigen::AlignedBox3d box;
  for (const Eigen::Vector3d& p : points)
    if (p.allFinite()) box.extend(p);
  constexpr double kCells = static_cast<double>((1u << kBitsPerAxis) - 1);
  Eigen::Vector3d scale = Eigen::Vector3d::Zero();
  if (!box.isEmpty()) {
    for (int k = 0; k < 3; ++k) {
      const double size = box.max()[k] - box.min()[k];
      // A flat or overflowing extent (huge coordinates) leaves that axis out of the key.
      scale[k] = size > 0.0 && std::isfinite(size) ? kCells / size : 0.0;
    }
  }
  std::vector<std::pair<std::uint64_t, std::size_t>> keyed(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    std::uint64_t key = ~std::uint64_t{0};  // non-finite: last
    if (points[i].allFinite()) {
      key = 0;
      for (int k = 0; k < 3; ++k) {
        const double q = std::clamp((points[i][k] - box.min()[k]) * scale[k], 0.0, kCells);
        key |= spread_bits(static_cast<std::uint64_t>(q)) << k;
      }
    }
    keyed[i] = {key, i};
  }
  std::sort(keyed.begin(), keyed.end());
  std::vector<std::size_t> order(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) order[i] = keyed[i].second;
  return order;
}

}  // namespace tracemet
