// Closest points and signed distances from points to the surface of a triangle mesh (the CAD
// model of an inspection): the exact closest point on the triangles, not on the vertices.
//
// Two query paths that give the same answer (tests/evaluate/mesh_distance_test.cpp):
//   - CGAL::AABB_tree over the triangles (mesh_distance_cgal.cpp, the reference, any distance;
//     built on the first query that needs it, so a run that the grid answers never pays for it);
//   - a narrow-band grid: every cell of a uniform grid over the mesh lists the triangles that
//     come within `band_mm` of the cell. For a point in a cell whose nearest listed triangle is
//     within band_mm, that triangle is the exact closest one (any closer triangle would be
//     within band_mm of the cell and so in the list). Otherwise the cells around it are searched
//     in rings of growing Chebyshev radius r: once the best distance found is <= (r + f)·cell +
//     band_mm (f: the point's distance to its own cell's faces, in cells) no unvisited triangle
//     can be closer. Beyond kMaxRingRadius rings, outside the grid, or with no grid, the query
//     goes to the AABB tree. ICP queries after a coarse alignment are almost all in the band, a
//     few mm off they are answered by the rings; both are several times faster than the tree's
//     descent (bench/README.md "bench_align").
// The grid is not built (every query goes to the tree, MeshDistanceSummary::grid_note says why)
// when it would need more than max_cells cells or max_entries (cell, triangle) pairs, or when
// the mesh's extent is not finite in cells.

// Sign (positive outside the material): the sign of (p − closest)·n with n the angle-weighted
// pseudo-normal of the feature the closest point lies on (the face normal inside a face, the sum
// of the two face normals on an edge, the angle-weighted vertex normal at a vertex; Bærentzen &
// Aanæs, IEEE TVCG 11(3) 2005). It is exact for a closed, consistently oriented (outward)
// manifold mesh; on an open mesh it is the side of the nearest face. The caller checks the
// orientation (geometry/mesh_topology.h); MeshDistanceSummary counts what was skipped.
//
// Units: mm. Failure modes: InputError for a mesh without a non-degenerate triangle, a vertex
// index out of range or a non-finite vertex; InputError for invalid options. A query of a
// non-finite point returns NaN distances and face −1.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "geometry/triangle_mesh.h"

namespace tracemet {

enum class SurfaceFeature { kFace, kEdge, kVertex };

struct SurfacePoint {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   // closest point on the surface, mm
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ(); // unit pseudo-normal of the feature
  Eigen::Vector3d face_normal = Eigen::Vector3d::UnitZ();  // unit normal of `face`
  double distance_mm = 0.0;         // |p − point|
  double signed_distance_mm = 0.0;  // ± distance_mm, + outside the material
  int face = -1;                    // triangle of the closest point (index into mesh.faces)
  SurfaceFeature feature = SurfaceFeature::kFace;
};

struct MeshDistanceOptions {
  // Half-width of the grid's band around the surface, mm; <= 0: 0.3 mean edge lengths
  // (bench_align: wider bands list more triangles per cell and are slower; queries beyond the
  // band are answered by the ring search, a few times slower than in-band ones).
  double band_mm = 0.0;
  // Grid cell size, mm; <= 0: the mean edge length. Grown if the grid would exceed max_cells.
  double cell_mm = 0.0;
  // At most this many cells, in [1, kMaxGridCells] (~32 M cells: 128 MB of cell offsets).
  std::size_t max_cells = std::size_t{1} << 25;
  // At most this many (cell, triangle) pairs, in [1, kMaxGridEntries] (4 bytes each, 12 while
  // building); beyond it the grid is not built and every query goes to the tree.
  std::size_t max_entries = std::size_t{1} << 26;
  bool use_grid = true;  // false: every query goes to the AABB tree
  void validate() const;  // InputError "mesh distance options: <field> ..."
};

// Hard limits of the grid's 32-bit cell and entry indices.
inline constexpr std::size_t kMaxGridCells = std::size_t{1} << 31;
inline constexpr std::size_t kMaxGridEntries = (std::size_t{1} << 32) - 1;
// Rings of cells searched around a point beyond the band before the tree answers it.
inline constexpr int kMaxRingRadius = 6;

struct MeshDistanceSummary {
  std::size_t faces = 0, degenerate_faces = 0;  // degenerate (zero-area) faces are skipped
  double mean_edge_mm = 0.0;
  bool grid = false;      // the narrow-band grid was built
  std::string grid_note;  // why not (empty when it was)
  double band_mm = 0.0, cell_mm = 0.0;
  Eigen::Vector3i grid_cells = Eigen::Vector3i::Zero();
  std::size_t grid_entries = 0;  // (cell, triangle) pairs
};
class MeshDistance {
 public:
  explicit MeshDistance(const TriangleMesh& mesh, const MeshDistanceOptions& options = {});
  ~MeshDistance();
  MeshDistance(MeshDistance&&) noexcept;
  MeshDistance& operator=(MeshDistance&&) noexcept;

  // Exact closest point on the surface (grid cell, grid rings, else AABB tree). Thread-safe
  // (const; the tree's lazy construction is synchronised).
  [[nodiscard]] SurfacePoint closest(const Eigen::Vector3d& p) const;
  // The same through the AABB tree only (the reference path).
  [[nodiscard]] SurfacePoint closest_by_tree(const Eigen::Vector3d& p) const;

  [[nodiscard]] const MeshDistanceSummary& summary() const;
  [[nodiscard]] const TriangleMesh& mesh() const;

  // Queries answered by the grid's own cell / by its ring search / by the tree since
  // construction (statistics for the benchmark; relaxed atomics, approximate under
  // concurrency), and whether the tree has been built.
  [[nodiscard]] std::size_t grid_queries() const;
  [[nodiscard]] std::size_t ring_queries() const;
  [[nodiscard]] std::size_t tree_queries() const;
  [[nodiscard]] bool tree_built() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// --- lower level, exposed for the tests --------------------------------------------------

// Closest point to p on triangle (a, b, c) (Ericson, Real-Time Collision Detection 5.1.5),
// with the feature it lies on: kFace, kEdge (`index` 0: ab, 1: bc, 2: ca) or kVertex
// (`index` 0: a, 1: b, 2: c).
struct TrianglePoint {
  Eigen::Vector3d point;
  SurfaceFeature feature = SurfaceFeature::kFace;
  int index = 0;
};
[[nodiscard]] TrianglePoint closest_point_on_triangle(const Eigen::Vector3d& p,
                                                      const Eigen::Vector3d& a,
                                                      const Eigen::Vector3d& b,
                                                      const Eigen::Vector3d& c);

}  // namespace tracemet
