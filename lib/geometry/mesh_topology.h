// Topology and orientation checks of a triangle mesh: what a CAD comparison must know before it
// trusts a signed point-to-mesh distance. Unsigned distances stay defined on any mesh; signed
// ones need a consistent orientation, and "inside" needs a closed mesh.
//
// Edges are undirected vertex-index pairs, so vertices duplicated at the same coordinates make
// the mesh look open along them (duplicate_vertices says so; merge_identical_vertices in
// triangle_mesh.h repairs exact duplicates).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "geometry/triangle_mesh.h"

namespace tracemet {

struct MeshTopology {
  std::size_t vertices = 0;
  std::size_t triangles = 0;
  // Triangles with a repeated vertex index or zero area (|(b-a) x (c-a)| <= 1e-12 * longest
  // edge²): they have no normal. Triangles with a repeated index are left out of the edge
  // counts below; zero-area ones with distinct indices still connect their neighbours.
  std::size_t degenerate_triangles = 0;
  // Vertices with exactly the coordinates of another (each group counts all but its first).
  std::size_t duplicate_vertices = 0;
  // Vertices no triangle refers to.
  std::size_t unreferenced_vertices = 0;
  std::size_t edges = 0;               // distinct undirected edges
  std::size_t boundary_edges = 0;      // used by one triangle: the mesh is open there
  std::size_t non_manifold_edges = 0;  // used by more than two triangles
  // Edges shared by exactly two triangles that traverse it in the same direction (a -> b in
  // both): one of the two is wound the other way, so their normals disagree.
  std::size_t inconsistently_oriented_edges = 0;
  // Σ a·(b×c)/6 over the triangles, mm³ (about the vertex centroid, for rounding): the
  // enclosed volume when the mesh is closed and consistent; negative when the faces are wound
  // clockwise seen from outside (normals pointing inward). Meaningless on an open mesh.
  double signed_volume_mm3 = 0.0;

  [[nodiscard]] bool closed() const { return boundary_edges == 0 && non_manifold_edges == 0; }
  [[nodiscard]] bool consistently_oriented() const { return inconsistently_oriented_edges == 0; }
};

// Counts the above, O(F log F). Precondition: face indices in range and finite coordinates
// (io/mesh_io.h's readers guarantee both); never throws.
[[nodiscard]] MeshTopology analyse_mesh_topology(const TriangleMesh& mesh);

// One sentence per problem found, each starting with "<name>: " and saying what it means for a
// comparison against the mesh: degenerate triangles, duplicate and unreferenced vertices,
// boundary (open mesh) and non-manifold edges, inconsistent orientation, and inward winding (a
// closed, consistent mesh with negative volume). Empty for a clean closed mesh.
[[nodiscard]] std::vector<std::string> topology_warnings(const MeshTopology& topology,
                                                         const std::string& name);

}  // namespace tracemet
