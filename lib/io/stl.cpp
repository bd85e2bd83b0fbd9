// STL reader and writer (io/mesh_io.h).
#include <algorithm>
#include <cctype>
#include <cstdint>
#include <sstream>

#include "core/error.h"
#include "io/byte_order.h"
#include "io/mesh_formats.h"
#include "io/mesh_io.h"
#include "io/text_scan.h"

namespace tracemet {
namespace mesh_formats {
namespace {

constexpr std::size_t kBinaryHeaderBytes = 84;  // 80-byte comment + uint32 triangle count
constexpr std::size_t kBinaryFacetBytes = 50;   // normal, 3 vertices (float32 x 12), uint16

// Counts facets whose stored normal opposes the normal of their vertex order (zero normals,
// written by many exporters, say nothing and are not counted).
bool normal_against_winding(const Eigen::Vector3d& stored, const Eigen::Vector3d& a,
                            const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  return stored.dot((b - a).cross(c - a)) < 0.0;
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// True when the bytes hold no control characters other than white space: ASCII STL (UTF-8
// names allowed). Binary STL nearly always has zero bytes (attribute words, 0.0f normals).
bool looks_like_text(const std::string& bytes) {
  return std::none_of(bytes.begin(), bytes.end(), [](char ch) {
    const auto c = static_cast<unsigned char>(ch);
    return c < 0x20 && c != '\t' && c != '\n' && c != '\r' && c != '\f' && c != '\v';
  });
}

bool starts_with_solid(const std::string& bytes) {
  const std::size_t start = bytes.find_first_not_of(" \t\r\n");
  return start != std::string::npos && lower(bytes.substr(start, 5)) == "solid";
}

ParsedMesh parse_binary(const std::string& bytes, const std::string& name, std::uint32_t count) {
  ParsedMesh out;
  out.format = "binary STL";
  const std::size_t expected = kBinaryHeaderBytes + kBinaryFacetBytes * std::size_t{count};
  if (bytes.size() > expected)
    out.warnings.push_back(name + ": byte offset " + std::to_string(expected) + ": " +
                           std::to_string(bytes.size() - expected) +
                           " bytes after the last of the " + std::to_string(count) +
                           " triangles the header declares were ignored");
  TriangleMesh& mesh = out.mesh;
  mesh.vertices.reserve(3 * std::size_t{count});
  mesh.faces.reserve(count);
  for (std::uint32_t f = 0; f < count; ++f) {
    const std::size_t offset = kBinaryHeaderBytes + kBinaryFacetBytes * std::size_t{f};
    const char* p = bytes.data() + offset;
    Eigen::Vector3d corner[4];  // stored normal, then the three vertices
    for (int k = 0; k < 4; ++k)
      for (int j = 0; j < 3; ++j) corner[k][j] = load_le<float>(p + 12 * k + 4 * j);
    for (int k = 1; k < 4; ++k)
      if (!corner[k].allFinite())
        throw InputError(name + ": byte offset " + std::to_string(offset) + ": triangle " +
                         std::to_string(f) + " has a non-finite vertex coordinate");
    const int first = static_cast<int>(mesh.vertices.size());
    for (int k = 1; k < 4; ++k) mesh.vertices.push_back(corner[k]);
    mesh.faces.push_back({first, first + 1, first + 2});
    if (normal_against_winding(corner[0], corner[1], corner[2], corner[3]))
      ++out.facet_normals_against_winding;
  }
  return out;
}

ParsedMesh parse_ascii(const std::string& bytes, const std::string& name) {
  ParsedMesh out;
  out.format = "ASCII STL";
  TriangleMesh& mesh = out.mesh;
  LineReader lines(bytes);
  std::string_view line;
  std::vector<std::string_view> fields;
  // Where we are in the grammar solid { facet normal / outer loop / vertex x3 / endloop /
  // endfacet } endsolid.
  bool in_solid = false, in_facet = false, in_loop = false;
  int facet_line = 0;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> loop;
  while (lines.next(line)) {
    split_fields(line, fields);
    if (fields.empty()) continue;
    const std::string where = name + ": line " + std::to_string(lines.line_number());
    const std::string keyword = lower(fields[0]);
    auto expect = [&](bool ok, const char* what) {
      if (!ok) throw InputError(where + ": '" + keyword + "' " + what + " in ASCII STL");
    };
    auto vector_at = [&](std::size_t first) {
      if (fields.size() < first + 3)
        throw InputError(where + ": '" + keyword + "' needs three coordinates");
      Eigen::Vector3d v;
      for (int k = 0; k < 3; ++k) {
        const auto x = parse_double(fields[first + k]);
        if (!x)
          throw InputError(where + ": '" + std::string(fields[first + k]) + "' is not a number");
        v[k] = *x;
      }
      return v;
    };
    if (keyword == "solid") {
      expect(!in_solid, "inside another solid");
      in_solid = true;
    } else if (keyword == "facet") {
      expect(in_solid && !in_facet, "outside a solid or inside another facet");
      in_facet = true;
      facet_line = lines.line_number();
      normal = fields.size() >= 2 && lower(fields[1]) == "normal" ? vector_at(2)
                                                                  : Eigen::Vector3d::Zero();
    } else if (keyword == "outer") {
      expect(in_facet && !in_loop, "outside a facet or inside another loop");
      in_loop = true;
      loop.clear();
    } else if (keyword == "vertex") {
      expect(in_loop, "outside an outer loop");
      const Eigen::Vector3d v = vector_at(1);
      if (!v.allFinite()) throw InputError(where + ": non-finite vertex coordinate");
      loop.push_back(v);
    } else if (keyword == "endloop") {
      expect(in_loop, "without an outer loop");
      if (loop.size() != 3)
        throw InputError(where + ": facet " + std::to_string(mesh.faces.size()) + " has " +
                         std::to_string(loop.size()) + " vertices, STL needs 3");
      in_loop = false;
    } else if (keyword == "endfacet") {
      expect(in_facet && !in_loop && loop.size() == 3, "before its loop is complete");
      const int first = static_cast<int>(mesh.vertices.size());
      for (const auto& v : loop) mesh.vertices.push_back(v);
      mesh.faces.push_back({first, first + 1, first + 2});
      if (normal_against_winding(normal, loop[0], loop[1], loop[2]))
        ++out.facet_normals_against_winding;
      in_facet = false;
      loop.clear();
    } else if (keyword == "endsolid") {
      expect(in_solid && !in_facet, "inside a facet");
      in_solid = false;
    } else {
      throw InputError(where + ": unexpected '" + std::string(fields[0]) + "' in ASCII STL");
    }
  }
  if (in_facet)
    throw InputError(name + ": line " + std::to_string(lines.line_number()) +
                     ": the file ends inside the facet that starts on line " +
                     std::to_string(facet_line) + " (truncated?)");
  if (in_solid)
    out.warnings.push_back(name + ": ASCII STL without 'endsolid' (truncated after line " +
                           std::to_string(lines.line_number()) + "?); " +
                           std::to_string(mesh.faces.size()) + " complete facets read");
  return out;
}

}  // namespace

ParsedMesh parse_stl(const std::string& bytes, const std::string& name) {
  // The size decides: many binary files start with "solid" too.
  std::uint32_t count = 0;
  bool binary_size_matches = false;
  if (bytes.size() >= kBinaryHeaderBytes) {
    count = load_le<std::uint32_t>(bytes.data() + 80);
    binary_size_matches =
        bytes.size() == kBinaryHeaderBytes + kBinaryFacetBytes * std::size_t{count};
  }
  if (binary_size_matches) return parse_binary(bytes, name, count);
  if (looks_like_text(bytes)) {
    if (starts_with_solid(bytes)) return parse_ascii(bytes, name);
    throw InputError(name +
                     ": not an STL file: text that does not begin with 'solid' (ASCII "
                     "STL) and a size that is not 84 + 50 n bytes (binary STL)");
  }
  if (bytes.size() < kBinaryHeaderBytes)
    throw InputError(name + ": byte offset " + std::to_string(bytes.size()) +
                     ": truncated binary STL (the 84-byte header is incomplete; the file has " +
                     std::to_string(bytes.size()) + " bytes)");
  const std::size_t expected = kBinaryHeaderBytes + kBinaryFacetBytes * std::size_t{count};
  if (bytes.size() < expected) {
    const std::size_t complete = (bytes.size() - kBinaryHeaderBytes) / kBinaryFacetBytes;
    throw InputError(name + ": byte offset " +
                     std::to_string(kBinaryHeaderBytes + kBinaryFacetBytes * complete) +
                     ": truncated binary STL (expected " + std::to_string(count) + " triangles, " +
                     std::to_string(expected) + " bytes; the file has " +
                     std::to_string(bytes.size()) + " bytes, " + std::to_string(complete) +
                     " complete triangles)");
  }
  return parse_binary(bytes, name, count);  // longer than declared: warned about
}

}  // namespace mesh_formats

std::string encode_stl(const TriangleMesh& mesh, bool binary) {
  auto normal_of = [&](const std::array<int, 3>& f) -> Eigen::Vector3d {
    const Eigen::Vector3d n = (mesh.vertices[f[1]] - mesh.vertices[f[0]])
                                  .cross(mesh.vertices[f[2]] - mesh.vertices[f[0]]);
    return n.norm() > 0 ? Eigen::Vector3d(n.normalized()) : Eigen::Vector3d::Zero();
  };
  if (binary) {
    std::string out = "tracemet mesh";
    out.resize(80, ' ');
    out.reserve(84 + 50 * mesh.faces.size());
    append_le(out, static_cast<std::uint32_t>(mesh.faces.size()));
    for (const auto& f : mesh.faces) {
      const Eigen::Vector3d n = normal_of(f);
      for (int k = 0; k < 3; ++k) append_le(out, static_cast<float>(n[k]));
      for (int v : f)
        for (int k = 0; k < 3; ++k) append_le(out, static_cast<float>(mesh.vertices[v][k]));
      append_le(out, std::uint16_t{0});  // attribute byte count
    }
    return out;
  }
  std::ostringstream os;
  os.precision(17);
  os << "solid tracemet\n";
  for (const auto& f : mesh.faces) {
    const Eigen::Vector3d n = normal_of(f);
    os << "  facet normal " << n.x() << ' ' << n.y() << ' ' << n.z() << "\n    outer loop\n";
    for (int v : f) {
      const Eigen::Vector3d& p = mesh.vertices[v];
      os << "      vertex " << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
    }
    os << "    endloop\n  endfacet\n";
  }
  os << "endsolid tracemet\n";
  return os.str();
}

}  // namespace tracemet
