// Internal to lib/io: the per-format mesh parsers behind io/mesh_io.h's parse_mesh. Each returns
// the mesh in the file's units with coordinates finite and face indices in range (checked with
// the file position in the message), plus what only the format can tell.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "geometry/triangle_mesh.h"

namespace tracemet::mesh_formats {

struct ParsedMesh {
  TriangleMesh mesh;
  std::string format;                             // for MeshSummary::format
  std::vector<std::string> warnings;              // "<name>: ..."
  std::size_t facet_normals_against_winding = 0;  // STL only
};

[[nodiscard]] ParsedMesh parse_stl(const std::string& bytes, const std::string& name);
[[nodiscard]] ParsedMesh parse_ply_mesh(const std::string& bytes, const std::string& name);
[[nodiscard]] ParsedMesh parse_obj(const std::string& bytes, const std::string& name);
[[nodiscard]] ParsedMesh parse_off(const std::string& bytes, const std::string& name);

// Appends `polygon` (>= 3 vertex indices) as a fan of triangles (0, j, j+1).
void append_fan(const std::vector<int>& polygon, TriangleMesh& mesh);

}  // namespace tracemet::mesh_formats
