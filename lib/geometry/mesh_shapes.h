// Triangle meshes of simple solids, for the virtual scanner's artefacts and for tests. Outward
// counter-clockwise faces, closed and consistently oriented (mesh_topology.h reports no
// boundary, non-manifold or inconsistent edges for either). Lengths in mm.
#pragma once

#include <Eigen/Core>

#include "geometry/triangle_mesh.h"

namespace tracemet {

// Closed box [lo, hi]: 8 vertices, 12 triangles.
[[nodiscard]] TriangleMesh make_box_mesh(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);

// Icosahedron subdivided `subdivisions` (>= 0) times, vertices on the sphere (|v - centre| =
// radius): 20 * 4^subdivisions triangles.
[[nodiscard]] TriangleMesh make_icosphere_mesh(const Eigen::Vector3d& centre, double radius,
                                               int subdivisions);

}  // namespace tracemet
