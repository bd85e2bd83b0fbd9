#include "geometry/triangle_mesh.h"

#include <algorithm>
#include <numeric>

namespace tracemet {

Eigen::AlignedBox3d bounding_box(const std::vector<Eigen::Vector3d>& points) {
  Eigen::AlignedBox3d box;  // empty
  for (const auto& p : points) box.extend(p);
  return box;
}

double largest_extent(const std::vector<Eigen::Vector3d>& points) {
  if (points.empty()) return 0.0;
  return bounding_box(points).sizes().maxCoeff();
}

std::size_t merge_identical_vertices(TriangleMesh& mesh) {
  const std::size_t n = mesh.vertices.size();
  // Sort indices by coordinates (ties by index, so the first occurrence leads its run).
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  const auto& v = mesh.vertices;
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    if (v[a].x() != v[b].x()) return v[a].x() < v[b].x();
    if (v[a].y() != v[b].y()) return v[a].y() < v[b].y();
    if (v[a].z() != v[b].z()) return v[a].z() < v[b].z();
    return a < b;
  });
  std::vector<int> representative(n);
  for (std::size_t i = 0; i < n; ++i) {
    const int k = order[i];
    representative[k] = (i > 0 && v[order[i - 1]] == v[k]) ? representative[order[i - 1]] : k;
  }
  // Keep the representatives in their original order.
  std::vector<int> new_index(n, -1);
  std::vector<Eigen::Vector3d> kept;
  kept.reserve(n);
  for (std::size_t k = 0; k < n; ++k) {
    if (representative[k] == static_cast<int>(k)) {
      new_index[k] = static_cast<int>(kept.size());
      kept.push_back(v[k]);
    }
  }
  for (auto& f : mesh.faces)
    for (int& k : f) k = new_index[representative[k]];
  const std::size_t removed = n - kept.size();
  mesh.vertices.swap(kept);
  return removed;
}

}  // namespace tracemet
