// The one point-set type of tracemet: structure of arrays, double coordinates in mm.
// Extras are per point and either empty or of the same length as xyz.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

namespace tracemet {

struct PointCloud {
  std::vector<Eigen::Vector3d> xyz;  // mm, in the frame named by the producer (usually scan)
  std::vector<std::int32_t> frame;   // index of the image the point came from
  std::vector<float> u;              // image column of the stripe point, px (full sensor)
  std::vector<float> v;              // image row, px
  std::vector<float> sigma_px;       // 1σ of the stripe position along the search direction
  // Covariance of each point, mm², same frame as xyz, as its 6 upper-triangle terms
  // (xx, xy, xz, yy, yz, zz; pack_covariance). covariance_mm2: the per-point random part
  // (stripe position + stage reading, triangulate/point_uncertainty.h); total_covariance_mm2:
  // random + calibration (the calibration part is shared by all points of the scan).
  std::vector<std::array<float, 6>> covariance_mm2;
  std::vector<std::array<float, 6>> total_covariance_mm2;

  [[nodiscard]] std::size_t size() const { return xyz.size(); }
  [[nodiscard]] bool has_image_extras() const { return frame.size() == xyz.size() && !xyz.empty(); }
  [[nodiscard]] bool has_covariance() const {
    return covariance_mm2.size() == xyz.size() && !xyz.empty();
  }
  [[nodiscard]] bool has_total_covariance() const {
    return total_covariance_mm2.size() == xyz.size() && !xyz.empty();
  }
};

[[nodiscard]] inline std::array<float, 6> pack_covariance(const Eigen::Matrix3d& c) {
  return {static_cast<float>(c(0, 0)), static_cast<float>(c(0, 1)), static_cast<float>(c(0, 2)),
          static_cast<float>(c(1, 1)), static_cast<float>(c(1, 2)), static_cast<float>(c(2, 2))};
}

[[nodiscard]] inline Eigen::Matrix3d unpack_covariance(const std::array<float, 6>& t) {
  Eigen::Matrix3d c;
  c << t[0], t[1], t[2], t[1], t[3], t[4], t[2], t[4], t[5];
  return c;
}

}  // namespace tracemet
