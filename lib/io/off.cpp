// Object File Format (OFF) reader and writer (io/mesh_io.h).
#include <algorithm>
#include <sstream>

#include "core/error.h"
#include "io/mesh_formats.h"
#include "io/mesh_io.h"
#include "io/text_scan.h"

namespace tracemet {
namespace mesh_formats {

ParsedMesh parse_off(const std::string& bytes, const std::string& name) {
  ParsedMesh out;
  out.format = "OFF";
  TriangleMesh& mesh = out.mesh;
  LineReader lines(bytes);
  std::string_view line;
  std::vector<std::string_view> fields;
  // The next line with content ('#' starts a comment); false at the end of the file.
  auto next_fields = [&]() {
    while (lines.next(line)) {
      split_fields(strip_comment(line), fields);
      if (!fields.empty()) return true;
    }
    return false;
  };
  auto where = [&]() { return name + ": line " + std::to_string(lines.line_number()); };
  if (!next_fields()) throw InputError(name + ": empty file (expected an OFF header)");
  // [ST][C][N][4][n]OFF: texture, colour and normal extras follow x y z on vertex lines and
  // are ignored; 4D and n-dimensional variants are not meshes in 3D.
  const std::string keyword(fields[0]);
  const std::size_t off_at = keyword.size() >= 3 ? keyword.size() - 3 : std::string::npos;
  if (off_at == std::string::npos || keyword.compare(off_at, 3, "OFF") != 0)
    throw InputError(where() + ": not an OFF file (the first keyword is '" + keyword +
                     "', expected OFF, COFF, NOFF, STOFF, ...)");
  const std::string prefix = keyword.substr(0, off_at);
  if (prefix.find_first_of("4n") != std::string::npos)
    throw InputError(where() + ": '" + keyword + "' (4D / n-dimensional OFF) is not supported");
  if (prefix.find_first_not_of("STCN") != std::string::npos)
    throw InputError(where() + ": unknown OFF variant '" + keyword + "'");
  std::size_t first_count = 1;
  if (fields.size() > 1 && fields[1] == "BINARY")
    throw InputError(where() + ": binary OFF is not supported (write it as ASCII OFF)");
  if (fields.size() == 1) {  // counts on the next line (the usual layout)
    if (!next_fields()) throw InputError(name + ": the file ends before the OFF counts");
    first_count = 0;
  }
  if (fields.size() < first_count + 2)
    throw InputError(where() + ": expected the counts 'vertices faces [edges]'");
  const auto nv = parse_integer(fields[first_count]);
  const auto nf = parse_integer(fields[first_count + 1]);
  if (!nv || !nf || *nv < 0 || *nf < 0)
    throw InputError(where() + ": the counts must be non-negative integers");
  // A count read from the file only bounds the loops; reserve what the bytes can hold.
  const std::size_t max_lines = bytes.size() / 2 + 1;
  mesh.vertices.reserve(std::min<std::size_t>(static_cast<std::size_t>(*nv), max_lines));
  mesh.faces.reserve(std::min<std::size_t>(static_cast<std::size_t>(*nf), max_lines));
  for (long long i = 0; i < *nv; ++i) {
    if (!next_fields())
      throw InputError(where() + ": the file ends after " + std::to_string(i) + " of " +
                       std::to_string(*nv) + " vertices (truncated?)");
    if (fields.size() < 3) throw InputError(where() + ": a vertex line needs x y z");
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k) {
      const auto x = parse_double(fields[k]);
      if (!x) throw InputError(where() + ": '" + std::string(fields[k]) + "' is not a number");
      p[k] = *x;
    }
    if (!p.allFinite()) throw InputError(where() + ": non-finite vertex coordinate");
    mesh.vertices.push_back(p);
  }
  std::vector<int> polygon;
  for (long long i = 0; i < *nf; ++i) {
    if (!next_fields())
      throw InputError(where() + ": the file ends after " + std::to_string(i) + " of " +
                       std::to_string(*nf) + " faces (truncated?)");
    const auto n = parse_integer(fields[0]);
    if (!n || *n < 3)
      throw InputError(where() + ": a face line starts with its vertex count, at least 3");
    if (static_cast<unsigned long long>(*n) > fields.size() - 1)
      throw InputError(where() + ": the face lists fewer than its " + std::to_string(*n) +
                       " vertices");
    polygon.clear();
    for (long long j = 1; j <= *n; ++j) {
      const auto k = parse_integer(fields[j]);
      if (!k || *k < 0 || *k >= *nv)
        throw InputError(where() + ": vertex index '" + std::string(fields[j]) +
                         "' is out of range (" + std::to_string(*nv) + " vertices)");
      polygon.push_back(static_cast<int>(*k));
    }
    append_fan(polygon, mesh);  // a trailing colour is ignored
  }
  return out;
}

}  // namespace mesh_formats

std::string encode_off(const TriangleMesh& mesh) {
  std::ostringstream os;
  os.precision(17);
  os << "OFF\n# tracemet mesh\n" << mesh.vertices.size() << ' ' << mesh.faces.size() << " 0\n";
  for (const auto& v : mesh.vertices) os << v.x() << ' ' << v.y() << ' ' << v.z() << '\n';
  for (const auto& f : mesh.faces) os << "3 " << f[0] << ' ' << f[1] << ' ' << f[2] << '\n';
  return os.str();
}

}  // namespace tracemet
