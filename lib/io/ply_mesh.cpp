// PLY mesh reader and writer (io/mesh_io.h) over the shared PLY container (io/ply_format.h).
#include <cmath>
#include <cstdio>
#include <cstring>
#include <sstream>

#include "core/error.h"
#include "io/byte_order.h"
#include "io/mesh_formats.h"
#include "io/mesh_io.h"
#include "io/ply_format.h"

namespace tracemet {
namespace mesh_formats {
namespace {

std::string format_index(double k) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", k);
  return buf;
}

}  // namespace

ParsedMesh parse_ply_mesh(const std::string& bytes, const std::string& name) {
  const ply::Header header = ply::parse_header(bytes, name);
  const ply::Element* vertex = header.find("vertex");
  const ply::Element* face = header.find("face");
  if (!vertex) throw InputError(name + ": PLY has no vertex element");
  if (!face)
    throw InputError(name +
                     ": PLY has no face element: it is a point cloud, not a mesh "
                     "(read it as a cloud)");
  const int ix = vertex->property_index("x"), iy = vertex->property_index("y"),
            iz = vertex->property_index("z");
  if (ix < 0 || iy < 0 || iz < 0) throw InputError(name + ": PLY vertex element lacks x, y, z");
  int indices = face->property_index("vertex_indices");
  if (indices < 0) indices = face->property_index("vertex_index");
  if (indices < 0 || !face->properties[indices].is_list)
    throw InputError(name + ": PLY face element has no vertex_indices list");

  ParsedMesh out;
  out.format = ply::encoding_name(header.encoding) + " PLY";
  TriangleMesh& mesh = out.mesh;
  mesh.vertices.reserve(vertex->count);
  mesh.faces.reserve(face->count);
  const double vertex_count = static_cast<double>(vertex->count);
  ply::DataReader reader(bytes, header, name);
  std::vector<double> values, items;
  std::vector<int> polygon;
  for (const ply::Element& e : header.elements) {
    const bool is_vertex = &e == vertex, is_face = &e == face;
    for (std::size_t i = 0; i < e.count; ++i) {
      reader.read_record(e, i, values, is_face ? indices : -1, items);
      if (is_vertex) {
        const Eigen::Vector3d p(values[ix], values[iy], values[iz]);
        if (!p.allFinite()) throw InputError(reader.record_context() + ": non-finite coordinate");
        mesh.vertices.push_back(p);
      } else if (is_face) {
        if (items.size() < 3)
          throw InputError(reader.record_context() +
                           ": a face needs at least 3 vertices, this "
                           "one has " +
                           std::to_string(items.size()));
        polygon.clear();
        for (double k : items) {
          // The header's vertex count is known before any face is read, whatever the order.
          if (!(k >= 0.0 && k < vertex_count) || k != std::floor(k))
            throw InputError(reader.record_context() + ": vertex index " + format_index(k) +
                             " is out of range (" + std::to_string(vertex->count) + " vertices)");
          polygon.push_back(static_cast<int>(k));
        }
        append_fan(polygon, mesh);
      }
    }
  }
  return out;
}

}  // namespace mesh_formats

std::string encode_ply_mesh(const TriangleMesh& mesh, bool binary) {
  std::ostringstream os;
  os.precision(17);
  os << "ply\nformat " << (binary ? "binary_little_endian" : "ascii") << " 1.0\n"
     << "comment tracemet mesh\n"
     << "element vertex " << mesh.vertices.size() << "\n"
     << "property double x\nproperty double y\nproperty double z\n"
     << "element face " << mesh.faces.size() << "\n"
     << "property list uchar int vertex_indices\nend_header\n";
  if (!binary) {
    for (const auto& v : mesh.vertices) os << v.x() << ' ' << v.y() << ' ' << v.z() << '\n';
    for (const auto& f : mesh.faces) os << "3 " << f[0] << ' ' << f[1] << ' ' << f[2] << '\n';
    return os.str();
  }
  std::string out = os.str();
  out.reserve(out.size() + 24 * mesh.vertices.size() + 13 * mesh.faces.size());
  for (const auto& v : mesh.vertices)
    for (int k = 0; k < 3; ++k) append_le(out, v[k]);
  for (const auto& f : mesh.faces) {
    append_le(out, std::uint8_t{3});
    for (int idx : f) append_le(out, static_cast<std::int32_t>(idx));
  }
  return out;
}

}  // namespace tracemet
