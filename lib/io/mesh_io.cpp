#include "io/mesh_io.h"

#include <utility>

#include "core/error.h"
#include "core/file_util.h"
#include "io/mesh_formats.h"

namespace tracemet {
namespace mesh_formats {

void append_fan(const std::vector<int>& polygon, TriangleMesh& mesh) {
  for (std::size_t j = 1; j + 1 < polygon.size(); ++j)
    mesh.faces.push_back({polygon[0], polygon[j], polygon[j + 1]});
}

}  // namespace mesh_formats

void MeshReadOptions::validate() const { units.validate("mesh read options"); }

Json to_json(const MeshSummary& s) {
  const MeshTopology& t = s.topology;
  return {{"status", s.status},
          {"source", s.source},
          {"format", s.format},
          {"units", unit_name(s.units)},
          {"extent_mm", {s.extent_mm.x(), s.extent_mm.y(), s.extent_mm.z()}},
          {"vertices", t.vertices},
          {"triangles", t.triangles},
          {"merged_vertices", s.merged_vertices},
          {"facet_normals_against_winding", s.facet_normals_against_winding},
          {"topology",
           {{"degenerate_triangles", t.degenerate_triangles},
            {"duplicate_vertices", t.duplicate_vertices},
            {"unreferenced_vertices", t.unreferenced_vertices},
            {"edges", t.edges},
            {"boundary_edges", t.boundary_edges},
            {"non_manifold_edges", t.non_manifold_edges},
            {"inconsistently_oriented_edges", t.inconsistently_oriented_edges},
            {"signed_volume_mm3", t.signed_volume_mm3}}},
          {"warnings", s.warnings}};
}

MeshFormat mesh_format_from_path(const std::string& path) {
  const std::string ext = lowercase_extension(path);
  if (ext == ".stl") return MeshFormat::kStl;
  if (ext == ".ply") return MeshFormat::kPly;
  if (ext == ".obj") return MeshFormat::kObj;
  if (ext == ".off") return MeshFormat::kOff;
  throw InputError(path + ": unknown mesh format '" + ext +
                   "' (expected .stl, .ply, .obj or .off)");
}

TriangleMesh parse_mesh(const std::string& bytes, const std::string& name, MeshFormat format,
                        const MeshReadOptions& options, MeshSummary* summary) {
  options.validate();
  mesh_formats::ParsedMesh parsed;
  switch (format) {
    case MeshFormat::kStl:
      parsed = mesh_formats::parse_stl(bytes, name);
      break;
    case MeshFormat::kPly:
      parsed = mesh_formats::parse_ply_mesh(bytes, name);
      break;
    case MeshFormat::kObj:
      parsed = mesh_formats::parse_obj(bytes, name);
      break;
    case MeshFormat::kOff:
      parsed = mesh_formats::parse_off(bytes, name);
      break;
  }
  TriangleMesh& mesh = parsed.mesh;
  if (mesh.faces.empty())
    throw InputError(name + ": empty mesh: the " + parsed.format + " file has no triangles (" +
                     std::to_string(mesh.vertices.size()) + " vertices)");
  // The parsers check as they read; this guards the invariants the rest relies on.
  const int n = static_cast<int>(mesh.vertices.size());
  for (std::size_t i = 0; i < mesh.faces.size(); ++i)
    for (int k : mesh.faces[i])
      if (k < 0 || k >= n)
        throw InputError(name + ": triangle " + std::to_string(i) + " refers to vertex " +
                         std::to_string(k) + " of " + std::to_string(n));
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i)
    if (!mesh.vertices[i].allFinite())
      throw InputError(name + ": vertex " + std::to_string(i) + " has a non-finite coordinate");

  MeshSummary s;
  s.source = name;
  s.format = parsed.format;
  s.units = options.units.unit;
  s.facet_normals_against_winding = parsed.facet_normals_against_winding;
  s.warnings = std::move(parsed.warnings);
  if (format == MeshFormat::kStl && options.merge_stl_vertices)
    s.merged_vertices = merge_identical_vertices(mesh);
  const double scale = mm_per_unit(options.units.unit);
  if (scale != 1.0)
    for (auto& v : mesh.vertices) v *= scale;

  s.topology = analyse_mesh_topology(mesh);
  s.extent_mm = bounding_box(mesh.vertices).sizes();
  if (s.facet_normals_against_winding > 0)
    s.warnings.push_back(
        name + ": inconsistent normals: " + std::to_string(s.facet_normals_against_winding) +
        " of " + std::to_string(mesh.faces.size()) +
        " facet normals point against their vertex order (the vertex order "
        "is used)");
  for (auto& w : topology_warnings(s.topology, name)) s.warnings.push_back(std::move(w));
  if (auto w = options.units.extent_warning(s.extent_mm.maxCoeff(), name)) s.warnings.push_back(*w);
  s.status = "ok";
  if (summary) *summary = std::move(s);
  return std::move(parsed.mesh);  // `mesh` names it; moved, not copied
}

TriangleMesh read_mesh(const std::string& path, const MeshReadOptions& options,
                       MeshSummary* summary) {
  const MeshFormat format = mesh_format_from_path(path);
  return parse_mesh(read_file(path), path, format, options, summary);
}

}  // namespace tracemet
