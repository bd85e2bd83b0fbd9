// Triangle-mesh files (CAD models, artefact geometry), read into geometry/triangle_mesh.h's
// TriangleMesh in mm:
//   .stl  ASCII or binary; binary is recognised by its size (84 + 50 n bytes for the n
//         triangles its header declares), not by a "solid" prefix, which many binary files
//         carry too. Facet normals are checked against the vertex order, not used.
//   .ply  ASCII (CRLF tolerated), binary little- or big-endian (io/ply_format.h); needs a face
//         element with a vertex_indices (or vertex_index) list: a PLY without faces is a point
//         cloud (io/cloud_io.h) and an error here.
//   .obj  v and f lines (f with v, v/vt, v//vn, v/vt/vn and negative indices); other statements
//         (vt, vn, g, o, s, usemtl, mtllib, l, p, ...) are ignored.
//   .off  OFF, also COFF/NOFF/STOFF (per-vertex extras ignored); binary OFF is refused.
// Extensions are case-insensitive. Polygons are fan-triangulated (convex polygons assumed).
//
// The file's unit is declared in MeshReadOptions (mm by default) and converted to mm. After
// reading, the mesh is checked (MeshSummary): an empty mesh, a non-finite coordinate or a face
// index out of range is an InputError; what a comparison can still work with — degenerate
// triangles, duplicate vertices, an open or non-manifold mesh, inconsistent or inward
// orientation, STL normals against the winding, an implausible extent for the declared unit —
// is a warning in the summary.
//
// Errors: IoError when the file cannot be read; InputError naming the file and the place:
// "<path>: line N: ..." (text formats), "<path>: byte offset B: ..." (binary), e.g.
// "<path>: byte offset 84: truncated binary STL (expected 12 triangles, 684 bytes; the file has
// 600 bytes)".
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "core/json_reader.h"
#include "core/length_unit.h"
#include "geometry/mesh_topology.h"
#include "geometry/triangle_mesh.h"

namespace tracemet {

enum class MeshFormat { kStl, kPly, kObj, kOff };

struct MeshReadOptions {
  // The file's unit (converted to mm) and the plausible extent (warned about outside it).
  DeclaredUnits units;
  // STL repeats every shared vertex once per facet: merge the bitwise-equal copies so that
  // neighbouring facets share edges (the topology checks need it; the geometry is unchanged).
  // Other formats keep their vertices as written (duplicates are reported, not merged).
  bool merge_stl_vertices = true;
  void validate() const;  // InputError "mesh read options: ..." naming the option
};

struct MeshSummary {
  std::string status = "not run";  // "ok" once the mesh was read
  std::string source;              // the path (or name) read
  std::string format;              // "binary STL", "ASCII STL", "ASCII PLY", "OBJ", "OFF", ...
  LengthUnit units = LengthUnit::kMillimetre;           // declared unit of the file
  Eigen::Vector3d extent_mm = Eigen::Vector3d::Zero();  // bounding-box sides, mm
  std::size_t merged_vertices = 0;                      // STL copies merged (merge_stl_vertices)
  // STL facets whose stored normal points against the normal of their vertex order
  // (dot < 0): the file disagrees with itself about which side is outside. 0 for other formats.
  std::size_t facet_normals_against_winding = 0;
  MeshTopology topology;              // of the mesh as returned
  std::vector<std::string> warnings;  // each "<source>: ..."
};

// {"status", "source", "format", "units", "extent_mm", "vertices", "triangles",
//  "merged_vertices", "facet_normals_against_winding", "topology": {...}, "warnings"}
[[nodiscard]] Json to_json(const MeshSummary& summary);

// The format of `path` by its extension. InputError naming the path and the accepted ones.
[[nodiscard]] MeshFormat mesh_format_from_path(const std::string& path);

// Reads, converts to mm, checks. `summary` (may be null) receives the checks and warnings.
[[nodiscard]] TriangleMesh read_mesh(const std::string& path, const MeshReadOptions& options = {},
                                     MeshSummary* summary = nullptr);
// The same from bytes in memory; `name` names them in messages.
[[nodiscard]] TriangleMesh parse_mesh(const std::string& bytes, const std::string& name,
                                      MeshFormat format, const MeshReadOptions& options = {},
                                      MeshSummary* summary = nullptr);

// Writers, for tests and tools; coordinates written as they are (mm). STL stores every
// triangle with its own vertices (float32 in binary); PLY, OBJ and OFF store doubles with 17
// significant digits (bit-exact round trip), binary PLY as double x, y, z and uchar/int lists.
[[nodiscard]] std::string encode_stl(const TriangleMesh& mesh, bool binary);
[[nodiscard]] std::string encode_ply_mesh(const TriangleMesh& mesh, bool binary);
[[nodiscard]] std::string encode_obj(const TriangleMesh& mesh);
[[nodiscard]] std::string encode_off(const TriangleMesh& mesh);

}  // namespace tracemet
