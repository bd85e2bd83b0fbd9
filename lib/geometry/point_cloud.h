// The one point-set type of tracemet: structure of arrays, double coordinates in mm.
// Extras are per point and either empty or of the same length as xyz.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace tracemet {

struct PointCloud {
  std::vector<Eigen::Vector3d> xyz;  // mm, in the frame named by the producer (usually scan)
  std::vector<std::int32_t> frame;   // index of the image the point came from
  std::vector<float> u;              // image column of the stripe point, px (full sensor)
  std::vector<float> v;              // image row, px
  std::vector<float> sigma_px;       // 1σ of the stripe position along the search direction

  [[nodiscard]] std::size_t size() const { return xyz.size(); }
  [[nodiscard]] bool has_image_extras() const { return frame.size() == xyz.size() && !xyz.empty(); }
};

}  // namespace tracemet
