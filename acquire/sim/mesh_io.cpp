#include "acquire/sim/mesh_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <sstream>

#include "core/error.h"
#include "core/file_util.h"

namespace tracemet::sim {
namespace {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

void check_mesh(const TriangleMesh& mesh, const std::string& name) {
  if (mesh.faces.empty()) throw InputError(name + ": the mesh has no triangles");
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    if (!mesh.vertices[i].allFinite())
      throw InputError(name + ": vertex " + std::to_string(i) + " has a non-finite coordinate");
  }
  const int n = static_cast<int>(mesh.vertices.size());
  for (std::size_t i = 0; i < mesh.faces.size(); ++i) {
    for (int k : mesh.faces[i]) {
      if (k < 0 || k >= n)
        throw InputError(name + ": face " + std::to_string(i) + " refers to vertex " +
                         std::to_string(k) + " of " + std::to_string(n));
    }
  }
}

float read_f32_le(const char* p) {
  std::uint32_t u = 0;
  for (int i = 3; i >= 0; --i) u = (u << 8) | static_cast<unsigned char>(p[i]);
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

void append_f32_le(std::string& out, float f) {
  std::uint32_t u;
  std::memcpy(&u, &f, 4);
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((u >> (8 * i)) & 0xff));
}

void append_u32_le(std::string& out, std::uint32_t u) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((u >> (8 * i)) & 0xff));
}

TriangleMesh parse_stl_binary(const std::string& bytes, const std::string& name) {
  std::uint32_t count = 0;
  for (int i = 3; i >= 0; --i) count = (count << 8) | static_cast<unsigned char>(bytes[80 + i]);
  TriangleMesh mesh;
  mesh.vertices.reserve(3 * count);
  mesh.faces.reserve(count);
  for (std::uint32_t f = 0; f < count; ++f) {
    const char* p = bytes.data() + 84 + 50 * static_cast<std::size_t>(f) + 12;  // skip normal
    std::array<int, 3> face{};
    for (int v = 0; v < 3; ++v) {
      face[v] = static_cast<int>(mesh.vertices.size());
      mesh.vertices.emplace_back(read_f32_le(p + 12 * v), read_f32_le(p + 12 * v + 4),
                                 read_f32_le(p + 12 * v + 8));
    }
    mesh.faces.push_back(face);
  }
  check_mesh(mesh, name);
  return mesh;
}

TriangleMesh parse_stl_ascii(const std::string& bytes, const std::string& name) {
  std::istringstream in(bytes);
  std::string token;
  TriangleMesh mesh;
  std::vector<Eigen::Vector3d> loop;
  int line_hint = 0;
  while (in >> token) {
    token = lower(token);
    if (token == "vertex") {
      double x, y, z;
      if (!(in >> x >> y >> z))
        throw InputError(name + ": malformed 'vertex' line in ASCII STL (facet " +
                         std::to_string(mesh.faces.size()) + ")");
      loop.emplace_back(x, y, z);
    } else if (token == "endloop") {
      if (loop.size() != 3)
        throw InputError(name + ": facet " + std::to_string(mesh.faces.size()) + " has " +
                         std::to_string(loop.size()) + " vertices, expected 3");
      std::array<int, 3> face{};
      for (int v = 0; v < 3; ++v) {
        face[v] = static_cast<int>(mesh.vertices.size());
        mesh.vertices.push_back(loop[v]);
      }
      mesh.faces.push_back(face);
      loop.clear();
    }
    ++line_hint;
  }
  check_mesh(mesh, name);
  return mesh;
}

// ---- PLY ----
enum class PlyType { kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64 };

PlyType ply_type(const std::string& s, const std::string& name) {
  static const std::map<std::string, PlyType> types = {
      {"char", PlyType::kI8},    {"int8", PlyType::kI8},     {"uchar", PlyType::kU8},
      {"uint8", PlyType::kU8},   {"short", PlyType::kI16},   {"int16", PlyType::kI16},
      {"ushort", PlyType::kU16}, {"uint16", PlyType::kU16},  {"int", PlyType::kI32},
      {"int32", PlyType::kI32},  {"uint", PlyType::kU32},    {"uint32", PlyType::kU32},
      {"float", PlyType::kF32},  {"float32", PlyType::kF32}, {"double", PlyType::kF64},
      {"float64", PlyType::kF64}};
  auto it = types.find(s);
  if (it == types.end()) throw InputError(name + ": unknown PLY property type '" + s + "'");
  return it->second;
}

int ply_size(PlyType t) {
  switch (t) {
    case PlyType::kI8:
    case PlyType::kU8:
      return 1;
    case PlyType::kI16:
    case PlyType::kU16:
      return 2;
    case PlyType::kI32:
    case PlyType::kU32:
    case PlyType::kF32:
      return 4;
    case PlyType::kF64:
      return 8;
  }
  return 1;
}

struct PlyProperty {
  std::string name;
  bool is_list = false;
  PlyType count_type = PlyType::kU8;
  PlyType type = PlyType::kF32;
};

struct PlyElement {
  std::string name;
  long long count = 0;
  std::vector<PlyProperty> properties;
};

// Reads values one at a time from ASCII tokens or little-endian binary.
class PlyValueReader {
 public:
  PlyValueReader(const std::string& bytes, std::size_t pos, bool binary, std::string name)
      : bytes_(bytes), pos_(pos), binary_(binary), name_(std::move(name)) {}

  double read(PlyType t) {
    if (!binary_) {
      while (pos_ < bytes_.size() && std::isspace(static_cast<unsigned char>(bytes_[pos_]))) ++pos_;
      const std::size_t start = pos_;
      while (pos_ < bytes_.size() && !std::isspace(static_cast<unsigned char>(bytes_[pos_])))
        ++pos_;
      if (start == pos_) throw InputError(name_ + ": PLY data ends early");
      const std::string tok = bytes_.substr(start, pos_ - start);
      char* end = nullptr;
      const double v = std::strtod(tok.c_str(), &end);
      if (end == tok.c_str() || *end != '\0')
        throw InputError(name_ + ": PLY value '" + tok + "' is not a number");
      return v;
    }
    const int n = ply_size(t);
    if (pos_ + n > bytes_.size()) throw InputError(name_ + ": PLY binary data is truncated");
    std::uint64_t u = 0;
    for (int i = n - 1; i >= 0; --i) u = (u << 8) | static_cast<unsigned char>(bytes_[pos_ + i]);
    pos_ += n;
    switch (t) {
      case PlyType::kI8:
        return static_cast<double>(static_cast<std::int8_t>(u));
      case PlyType::kU8:
        return static_cast<double>(static_cast<std::uint8_t>(u));
      case PlyType::kI16:
        return static_cast<double>(static_cast<std::int16_t>(u));
      case PlyType::kU16:
        return static_cast<double>(static_cast<std::uint16_t>(u));
      case PlyType::kI32:
        return static_cast<double>(static_cast<std::int32_t>(u));
      case PlyType::kU32:
        return static_cast<double>(static_cast<std::uint32_t>(u));
      case PlyType::kF32: {
        const std::uint32_t u32 = static_cast<std::uint32_t>(u);
        float f;
        std::memcpy(&f, &u32, 4);
        return f;
      }
      case PlyType::kF64: {
        double d;
        std::memcpy(&d, &u, 8);
        return d;
      }
    }
    return 0.0;
  }

 private:
  const std::string& bytes_;
  std::size_t pos_;
  bool binary_;
  std::string name_;
};

}  // namespace

TriangleMesh parse_stl(const std::string& bytes, const std::string& name) {
  // Binary STL: 80-byte header, uint32 count, 50 bytes per triangle. Many binary files start
  // with "solid" too, so the size decides.
  if (bytes.size() >= 84) {
    std::uint32_t count = 0;
    for (int i = 3; i >= 0; --i) count = (count << 8) | static_cast<unsigned char>(bytes[80 + i]);
    if (bytes.size() == 84 + 50 * static_cast<std::size_t>(count))
      return parse_stl_binary(bytes, name);
  }
  const std::string head = lower(bytes.substr(0, std::min<std::size_t>(bytes.size(), 256)));
  if (head.find("solid") == std::string::npos)
    throw InputError(name +
                     ": neither a binary STL (size does not match the triangle count) "
                     "nor an ASCII STL (no 'solid' keyword)");
  return parse_stl_ascii(bytes, name);
}

TriangleMesh parse_ply_mesh(const std::string& bytes, const std::string& name) {
  std::size_t pos = 0;
  int line_no = 0;
  auto next_line = [&]() -> std::string {
    if (pos >= bytes.size())
      throw InputError(name + ": header line " + std::to_string(line_no + 1) +
                       ": file ends before end_header");
    std::size_t end = bytes.find('\n', pos);
    if (end == std::string::npos) end = bytes.size();
    std::string line = bytes.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    return line;
  };
  if (next_line() != "ply") throw InputError(name + ": header line 1: expected 'ply'");
  bool binary = false;
  std::vector<PlyElement> elements;
  for (;;) {
    const std::string line = next_line();
    std::istringstream ls(line);
    std::string kw;
    ls >> kw;
    const std::string where = name + ": header line " + std::to_string(line_no);
    if (kw == "end_header") break;
    if (kw.empty() || kw == "comment" || kw == "obj_info") continue;
    if (kw == "format") {
      std::string fmt;
      ls >> fmt;
      if (fmt == "ascii") {
        binary = false;
      } else if (fmt == "binary_little_endian") {
        binary = true;
      } else {
        throw InputError(where + ": unsupported format '" + fmt +
                         "' (ascii and binary_little_endian are read)");
      }
    } else if (kw == "element") {
      PlyElement e;
      if (!(ls >> e.name >> e.count) || e.count < 0)
        throw InputError(where + ": malformed element line");
      elements.push_back(e);
    } else if (kw == "property") {
      if (elements.empty()) throw InputError(where + ": property before any element");
      PlyProperty p;
      std::string t;
      ls >> t;
      if (t == "list") {
        std::string ct, it;
        ls >> ct >> it >> p.name;
        p.is_list = true;
        p.count_type = ply_type(ct, where);
        p.type = ply_type(it, where);
      } else {
        p.type = ply_type(t, where);
        ls >> p.name;
      }
      if (p.name.empty()) throw InputError(where + ": property without a name");
      elements.back().properties.push_back(p);
    } else {
      throw InputError(where + ": unknown header keyword '" + kw + "'");
    }
  }
  TriangleMesh mesh;
  PlyValueReader reader(bytes, pos, binary, name);
  for (const PlyElement& e : elements) {
    const bool is_vertex = e.name == "vertex";
    const bool is_face = e.name == "face";
    int ix = -1, iy = -1, iz = -1, iidx = -1;
    for (std::size_t k = 0; k < e.properties.size(); ++k) {
      const std::string& n = e.properties[k].name;
      if (is_vertex && n == "x") ix = static_cast<int>(k);
      if (is_vertex && n == "y") iy = static_cast<int>(k);
      if (is_vertex && n == "z") iz = static_cast<int>(k);
      if (is_face && e.properties[k].is_list && (n == "vertex_indices" || n == "vertex_index"))
        iidx = static_cast<int>(k);
    }
    if (is_vertex && (ix < 0 || iy < 0 || iz < 0))
      throw InputError(name + ": PLY vertex element lacks x, y or z");
    if (is_face && iidx < 0)
      throw InputError(name + ": PLY face element lacks a vertex_indices list");
    for (long long i = 0; i < e.count; ++i) {
      Eigen::Vector3d v = Eigen::Vector3d::Zero();
      std::vector<int> poly;
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        const PlyProperty& p = e.properties[k];
        if (p.is_list) {
          const double c = reader.read(p.count_type);
          if (c < 0 || c > 1e6) throw InputError(name + ": PLY list with bad length");
          for (int j = 0; j < static_cast<int>(c); ++j) {
            const double x = reader.read(p.type);
            if (static_cast<int>(k) == iidx) poly.push_back(static_cast<int>(x));
          }
        } else {
          const double x = reader.read(p.type);
          if (static_cast<int>(k) == ix) v.x() = x;
          if (static_cast<int>(k) == iy) v.y() = x;
          if (static_cast<int>(k) == iz) v.z() = x;
        }
      }
      if (is_vertex) mesh.vertices.push_back(v);
      if (is_face) {
        if (poly.size() < 3)
          throw InputError(name + ": PLY face " + std::to_string(i) + " has fewer than 3 vertices");
        for (std::size_t j = 1; j + 1 < poly.size(); ++j)
          mesh.faces.push_back({poly[0], poly[j], poly[j + 1]});
      }
    }
  }
  check_mesh(mesh, name);
  return mesh;
}

TriangleMesh read_mesh(const std::string& path) {
  const std::string ext = lower(path.size() >= 4 ? path.substr(path.size() - 4) : path);
  if (ext == ".stl") return parse_stl(read_file(path), path);
  if (ext == ".ply") return parse_ply_mesh(read_file(path), path);
  throw InputError(path + ": unknown mesh format (expected a .stl or .ply file)");
}

std::string encode_stl(const TriangleMesh& mesh, bool binary) {
  std::string out;
  auto normal_of = [&](const std::array<int, 3>& f) -> Eigen::Vector3d {
    const Eigen::Vector3d n = (mesh.vertices[f[1]] - mesh.vertices[f[0]])
                                  .cross(mesh.vertices[f[2]] - mesh.vertices[f[0]]);
    return n.norm() > 0 ? Eigen::Vector3d(n.normalized()) : Eigen::Vector3d::Zero();
  };
  if (binary) {
    std::string header = "tracemet virtual scanner mesh";
    header.resize(80, ' ');
    out = header;
    append_u32_le(out, static_cast<std::uint32_t>(mesh.faces.size()));
    for (const auto& f : mesh.faces) {
      const Eigen::Vector3d n = normal_of(f);
      for (int k = 0; k < 3; ++k) append_f32_le(out, static_cast<float>(n[k]));
      for (int v : f)
        for (int k = 0; k < 3; ++k) append_f32_le(out, static_cast<float>(mesh.vertices[v][k]));
      out.push_back('\0');
      out.push_back('\0');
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

std::string encode_ply_mesh(const TriangleMesh& mesh, bool binary) {
  std::ostringstream os;
  os.precision(17);
  os << "ply\nformat " << (binary ? "binary_little_endian" : "ascii") << " 1.0\n"
     << "comment tracemet virtual scanner mesh\n"
     << "element vertex " << mesh.vertices.size() << "\n"
     << "property double x\nproperty double y\nproperty double z\n"
     << "element face " << mesh.faces.size() << "\n"
     << "property list uchar int vertex_indices\nend_header\n";
  std::string out = os.str();
  if (!binary) {
    std::ostringstream body;
    body.precision(17);
    for (const auto& v : mesh.vertices) body << v.x() << ' ' << v.y() << ' ' << v.z() << '\n';
    for (const auto& f : mesh.faces) body << "3 " << f[0] << ' ' << f[1] << ' ' << f[2] << '\n';
    return out + body.str();
  }
  for (const auto& v : mesh.vertices) {
    for (int k = 0; k < 3; ++k) {
      std::uint64_t u;
      const double d = v[k];
      std::memcpy(&u, &d, 8);
      for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((u >> (8 * i)) & 0xff));
    }
  }
  for (const auto& f : mesh.faces) {
    out.push_back(3);
    for (int idx : f) append_u32_le(out, static_cast<std::uint32_t>(idx));
  }
  return out;
}

TriangleMesh make_box_mesh(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  TriangleMesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(),
                            (i & 4) ? hi.z() : lo.z());
  // Quads (outward CCW), each split into two triangles.
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.faces.push_back({q[0], q[1], q[2]});
    m.faces.push_back({q[0], q[2], q[3]});
  }
  return m;
}

TriangleMesh make_icosphere_mesh(const Eigen::Vector3d& centre, double radius, int subdivisions) {
  const double p = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v = {{-1, p, 0}, {1, p, 0}, {-1, -p, 0}, {1, -p, 0},
                                    {0, -1, p}, {0, 1, p}, {0, -1, -p}, {0, 1, -p},
                                    {p, 0, -1}, {p, 0, 1}, {-p, 0, -1}, {-p, 0, 1}};
  for (auto& x : v) x.normalize();
  std::vector<std::array<int, 3>> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                       {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                       {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                       {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      const int idx = static_cast<int>(v.size()) - 1;
      mid.emplace(key, idx);
      return idx;
    };
    std::vector<std::array<int, 3>> next;
    for (const auto& t : f) {
      const int a = midpoint(t[0], t[1]), b = midpoint(t[1], t[2]), c = midpoint(t[2], t[0]);
      next.push_back({t[0], a, c});
      next.push_back({t[1], b, a});
      next.push_back({t[2], c, b});
      next.push_back({a, b, c});
    }
    f.swap(next);
  }
  TriangleMesh m;
  for (const auto& x : v) m.vertices.push_back(centre + radius * x);
  m.faces = f;
  return m;
}

}  // namespace tracemet::sim
