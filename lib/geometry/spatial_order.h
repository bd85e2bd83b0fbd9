// A permutation that puts 3-D points in Morton (Z-curve) order: points close in the order are
// close in space, so that a pass over them touches the memory of a spatial index (a grid, the
// triangles of a mesh) in runs instead of at random. Used to order the triangles of
// evaluate/mesh_distance.h and the scan points of the ICP (evaluate/align.h); a scan that
// comes in random order costs several cache misses per closest-point query otherwise.
//
// Deterministic: the same points give the same permutation (ties by index). Non-finite points
// go last, in their input order. Units: any (the order is scale-free).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <vector>

namespace tracemet {

// order[k] = index of the k-th point along the curve (21 bits per axis over the bounding box
// of the finite points).
[[nodiscard]] std::vector<std::size_t> morton_order(const std::vector<Eigen::Vector3d>& points);

}  // namespace tracemet
