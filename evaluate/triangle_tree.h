// Private to evaluate/: the CGAL AABB tree behind MeshDistance (mesh_distance_cgal.cpp is the
// only translation unit that includes CGAL's AABB headers, so the rest rebuilds quickly).
#pragma once

#include <Eigen/Core>
#include <array>
#include <memory>
#include <vector>

namespace tracemet::detail {

class TriangleTree {
 public:
  // `triangles` must be non-degenerate; the tree keeps its own copy.
  explicit TriangleTree(const std::vector<std::array<Eigen::Vector3d, 3>>& triangles);
  ~TriangleTree();
  // Index into `triangles` of a triangle nearest to p (ties: any of them).
  [[nodiscard]] int nearest_triangle(const Eigen::Vector3d& p) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tracemet::detail
