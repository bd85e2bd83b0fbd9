// The one triangle-mesh type of tracemet (CAD models, artefact geometry): shared vertices in mm
// and triangles as index triples, counter-clockwise seen from outside (STL/PLY/OBJ/OFF
// convention), so (b - a) x (c - a) is the outward normal. Readers and writers are in
// io/mesh_io.h; topology checks in geometry/mesh_topology.h; generators in
// geometry/mesh_shapes.h.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstddef>
#include <vector>

namespace tracemet {

struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;  // mm
  std::vector<std::array<int, 3>> faces;  // indices into vertices, CCW seen from outside
};

// Axis-aligned bounding box of `points` (empty box when there are none).
[[nodiscard]] Eigen::AlignedBox3d bounding_box(const std::vector<Eigen::Vector3d>& points);

// Largest side of the bounding box, mm; 0 for no points. The size the unit plausibility
// checks (core/length_unit.h) compare.
[[nodiscard]] double largest_extent(const std::vector<Eigen::Vector3d>& points);

// Merges vertices with exactly equal coordinates (as STL writes each shared vertex once per
// facet), keeping the first occurrence and renumbering faces. Returns how many were removed.
// Exact equality only: vertices a rounding apart stay distinct (see mesh_topology.h).
// Precondition: finite coordinates and face indices in range (the readers check both first).
std::size_t merge_identical_vertices(TriangleMesh& mesh);

}  // namespace tracemet
