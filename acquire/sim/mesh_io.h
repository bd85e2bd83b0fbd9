// Triangle meshes for the virtual scanner's "mesh" artefact: STL (binary and ASCII) and PLY
// (ASCII and binary little-endian, faces as vertex_indices lists; polygons are fan-triangulated)
// readers, writers for tests and tools, and two generators (box, icosphere).
//
// lib/io/ply.h reads point clouds only (no faces), hence a mesh reader here. Units are the
// file's; the artefact scales them to mm.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

namespace tracemet::sim {

struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  // Counter-clockwise seen from outside (STL/PLY convention); indices into vertices.
  std::vector<std::array<int, 3>> faces;
};

// Dispatches on the extension (.stl / .ply, case-insensitive). IoError if unreadable,
// InputError "<path>: ..." if malformed (bad header, truncated data, index out of range,
// non-finite coordinate, no triangles).
[[nodiscard]] TriangleMesh read_mesh(const std::string& path);
[[nodiscard]] TriangleMesh parse_stl(const std::string& bytes, const std::string& name);
[[nodiscard]] TriangleMesh parse_ply_mesh(const std::string& bytes, const std::string& name);

// STL stores every triangle with its own vertices (no sharing).
[[nodiscard]] std::string encode_stl(const TriangleMesh& mesh, bool binary);
[[nodiscard]] std::string encode_ply_mesh(const TriangleMesh& mesh, bool binary);

// Closed box [lo, hi], outward-facing triangles.
[[nodiscard]] TriangleMesh make_box_mesh(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);
// Icosahedron subdivided `subdivisions` times, vertices on the sphere (|.| = radius).
[[nodiscard]] TriangleMesh make_icosphere_mesh(const Eigen::Vector3d& centre, double radius,
                                               int subdivisions);

}  // namespace tracemet::sim
