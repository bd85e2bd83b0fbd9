// Wavefront OBJ reader and writer (io/mesh_io.h): geometry only.
#include <sstream>

#include "core/error.h"
#include "io/mesh_formats.h"
#include "io/mesh_io.h"
#include "io/text_scan.h"

namespace tracemet {
namespace mesh_formats {

ParsedMesh parse_obj(const std::string& bytes, const std::string& name) {
  ParsedMesh out;
  out.format = "OBJ";
  TriangleMesh& mesh = out.mesh;
  LineReader lines(bytes);
  std::string_view physical;
  std::string line;
  std::vector<std::string_view> fields;
  std::vector<int> polygon;
  // Positive indices may name vertices defined further down: checked at the end, by line.
  struct ForwardReference {
    int index, line;
  };
  std::vector<ForwardReference> forward;
  while (lines.next(physical)) {
    const int line_number = lines.line_number();
    line.assign(physical);
    // A trailing backslash continues the statement on the next line.
    while (!line.empty() && line.back() == '\\' && lines.next(physical)) {
      line.pop_back();
      line += ' ';
      line.append(physical);
    }
    split_fields(strip_comment(line), fields);
    if (fields.empty()) continue;
    const std::string where = name + ": line " + std::to_string(line_number);
    if (fields[0] == "v") {
      if (fields.size() < 4) throw InputError(where + ": 'v' needs x y z");
      Eigen::Vector3d p;
      for (int k = 0; k < 3; ++k) {
        const auto x = parse_double(fields[1 + k]);
        if (!x) throw InputError(where + ": '" + std::string(fields[1 + k]) + "' is not a number");
        p[k] = *x;
      }
      if (!p.allFinite()) throw InputError(where + ": non-finite vertex coordinate");
      mesh.vertices.push_back(p);  // a 4th value (w) or colours are ignored
    } else if (fields[0] == "f" || fields[0] == "fo") {
      polygon.clear();
      const long long defined = static_cast<long long>(mesh.vertices.size());
      for (std::size_t j = 1; j < fields.size(); ++j) {
        // v, v/vt, v//vn or v/vt/vn: the vertex index is before the first '/'.
        const std::string_view token = fields[j].substr(0, fields[j].find('/'));
        const auto k = parse_integer(token);
        if (!k)
          throw InputError(where + ": face vertex '" + std::string(fields[j]) +
                           "' is not an index");
        if (*k == 0) throw InputError(where + ": face vertex index 0 (OBJ counts from 1)");
        // Negative: relative to the vertices defined so far (-1 is the last one).
        const long long index = *k > 0 ? *k - 1 : defined + *k;
        if (index < 0)
          throw InputError(where + ": face vertex " + std::to_string(*k) + " reaches before " +
                           "the first vertex (" + std::to_string(defined) + " defined so far)");
        if (index > 2147483646LL)
          throw InputError(where + ": face vertex " + std::to_string(*k) + " is out of range");
        if (index >= defined) forward.push_back({static_cast<int>(index), line_number});
        polygon.push_back(static_cast<int>(index));
      }
      if (polygon.size() < 3)
        throw InputError(where + ": a face needs at least 3 vertices, this one has " +
                         std::to_string(polygon.size()));
      append_fan(polygon, mesh);
    }
    // Everything else (vt, vn, g, o, s, usemtl, mtllib, l, p, curves) carries no triangles.
  }
  for (const ForwardReference& r : forward)
    if (r.index >= static_cast<int>(mesh.vertices.size()))
      throw InputError(name + ": line " + std::to_string(r.line) + ": face vertex " +
                       std::to_string(r.index + 1) + " is out of range (the file defines " +
                       std::to_string(mesh.vertices.size()) + " vertices)");
  return out;
}

}  // namespace mesh_formats

std::string encode_obj(const TriangleMesh& mesh) {
  std::ostringstream os;
  os.precision(17);
  os << "# tracemet mesh: " << mesh.vertices.size() << " vertices, " << mesh.faces.size()
     << " triangles\n";
  for (const auto& v : mesh.vertices) os << "v " << v.x() << ' ' << v.y() << ' ' << v.z() << '\n';
  for (const auto& f : mesh.faces)
    os << "f " << f[0] + 1 << ' ' << f[1] + 1 << ' ' << f[2] + 1 << '\n';
  return os.str();
}

}  // namespace tracemet
