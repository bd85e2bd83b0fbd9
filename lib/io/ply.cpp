#include "io/ply.h"

#include <cmath>
#include <cstring>
#include <sstream>

#include "core/error.h"
#include "core/file_util.h"

namespace tracemet {
namespace {

template <typename T>
void append_le(std::string& out, T value) {
  // x86-64 and aarch64 are little-endian; PLY binary_little_endian matches memory order.
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out.append(bytes, sizeof(T));
}

struct Property {
  std::string name;
  std::string type;      // scalar type, or the item type of a list
  std::string count_type;  // non-empty for list properties
};

struct Element {
  std::string name;
  std::size_t count = 0;
  std::vector<Property> properties;
};

int type_size(const std::string& t, const std::string& where) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" ||
      t == "float32")
    return 4;
  if (t == "double" || t == "float64") return 8;
  throw InputError(where + ": unknown PLY type '" + t + "'");
}

double read_binary_scalar(const char* p, const std::string& t) {
  if (t == "char" || t == "int8") return static_cast<double>(*reinterpret_cast<const std::int8_t*>(p));
  if (t == "uchar" || t == "uint8") return static_cast<double>(*reinterpret_cast<const std::uint8_t*>(p));
  auto get = [p](auto v) {
    std::memcpy(&v, p, sizeof v);
    return static_cast<double>(v);
  };
  if (t == "short" || t == "int16") return get(std::int16_t{});
  if (t == "ushort" || t == "uint16") return get(std::uint16_t{});
  if (t == "int" || t == "int32") return get(std::int32_t{});
  if (t == "uint" || t == "uint32") return get(std::uint32_t{});
  if (t == "float" || t == "float32") return get(float{});
  return get(double{});
}

const char* const kCovarianceNames[6] = {"cxx", "cxy", "cxz", "cyy", "cyz", "czz"};

}  // namespace

std::string encode_ply(const PointCloud& cloud, const std::vector<std::string>& comments) {
  const bool extras = cloud.has_image_extras() && cloud.u.size() == cloud.size() &&
                      cloud.v.size() == cloud.size() && cloud.sigma_px.size() == cloud.size();
  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\n";
  for (const auto& c : comments) header << "comment " << c << "\n";
  header << "element vertex " << cloud.size() << "\n"
         << "property double x\nproperty double y\nproperty double z\n";
  if (extras)
    header << "property int frame\nproperty float u\nproperty float v\nproperty float sigma_px\n";
  const bool covariance = cloud.has_covariance();
  const bool total = cloud.has_total_covariance();
  if (covariance)
    for (const char* n : kCovarianceNames) header << "property float " << n << "\n";
  if (total)
    for (const char* n : kCovarianceNames) header << "property float " << n << "_total\n";
  header << "end_header\n";
  std::string out = header.str();
  out.reserve(out.size() + cloud.size() * (24 + (extras ? 16 : 0) + (covariance ? 24 : 0) +
                                           (total ? 24 : 0)));
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    append_le(out, cloud.xyz[i].x());
    append_le(out, cloud.xyz[i].y());
    append_le(out, cloud.xyz[i].z());
    if (extras) {
      append_le(out, cloud.frame[i]);
      append_le(out, cloud.u[i]);
      append_le(out, cloud.v[i]);
      append_le(out, cloud.sigma_px[i]);
    }
    if (covariance)
      for (float c : cloud.covariance_mm2[i]) append_le(out, c);
    if (total)
      for (float c : cloud.total_covariance_mm2[i]) append_le(out, c);
  }
  return out;
}

void write_ply(const std::string& path, const PointCloud& cloud,
               const std::vector<std::string>& comments) {
  write_file_atomic(path, encode_ply(cloud, comments));
}

PointCloud read_ply(const std::string& path) {
  const std::string bytes = read_file(path);
  std::size_t pos = 0;
  int line_number = 0;
  auto next_line = [&](std::string& line) {
    if (pos >= bytes.size()) return false;
    std::size_t end = bytes.find('\n', pos);
    if (end == std::string::npos) end = bytes.size();
    line = bytes.substr(pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos = end + 1;
    ++line_number;
    return true;
  };
  std::string line;
  if (!next_line(line) || line != "ply") throw InputError(path + ": not a PLY file (no 'ply' magic)");
  std::string format;
  std::vector<Element> elements;
  bool end_seen = false;
  while (next_line(line)) {
    const std::string where = path + ": header line " + std::to_string(line_number);
    std::istringstream is(line);
    std::string word;
    is >> word;
    if (word.empty() || word == "comment" || word == "obj_info") continue;
    if (word == "format") {
      is >> format;
    } else if (word == "element") {
      Element e;
      long long count = -1;
      is >> e.name >> count;
      if (e.name.empty() || count < 0) throw InputError(where + ": malformed element line");
      e.count = static_cast<std::size_t>(count);
      elements.push_back(e);
    } else if (word == "property") {
      if (elements.empty()) throw InputError(where + ": property before any element");
      Property p;
      std::string type;
      is >> type;
      if (type == "list") {
        is >> p.count_type >> p.type >> p.name;
        type_size(p.count_type, where);
      } else {
        p.type = type;
        is >> p.name;
      }
      if (p.name.empty()) throw InputError(where + ": malformed property line");
      type_size(p.type, where);
      elements.back().properties.push_back(p);
    } else if (word == "end_header") {
      end_seen = true;
      break;
    } else {
      throw InputError(where + ": unexpected '" + word + "'");
    }
  }
  if (!end_seen) throw InputError(path + ": PLY header has no end_header");
  const bool ascii = format == "ascii";
  if (!ascii && format != "binary_little_endian")
    throw InputError(path + ": PLY format '" + format +
                     "' is not supported (ascii or binary_little_endian)");

  PointCloud cloud;
  bool have_vertex = false;
  std::istringstream ascii_stream(ascii ? bytes.substr(pos) : std::string());
  for (const Element& e : elements) {
    const bool is_vertex = e.name == "vertex";
    int ix = -1, iy = -1, iz = -1, iframe = -1, iu = -1, iv = -1, isig = -1;
    int icov[6] = {-1, -1, -1, -1, -1, -1}, itotal[6] = {-1, -1, -1, -1, -1, -1};
    for (int k = 0; k < static_cast<int>(e.properties.size()); ++k) {
      const auto& n = e.properties[k].name;
      if (n == "x") ix = k;
      if (n == "y") iy = k;
      if (n == "z") iz = k;
      if (n == "frame") iframe = k;
      if (n == "u") iu = k;
      if (n == "v") iv = k;
      if (n == "sigma_px") isig = k;
      for (int t = 0; t < 6; ++t) {
        if (n == kCovarianceNames[t]) icov[t] = k;
        if (n == std::string(kCovarianceNames[t]) + "_total") itotal[t] = k;
      }
    }
    // Never trust a header count: each record needs at least its fixed-size bytes (binary) or
    // two characters per property (ASCII), so a count the file cannot hold is an error before
    // any allocation.
    {
      std::size_t min_record = 0;
      for (const auto& p : e.properties)
        min_record += ascii ? 2 : static_cast<std::size_t>(type_size(
                                      p.count_type.empty() ? p.type : p.count_type, path));
      const std::size_t remaining = bytes.size() - std::min(bytes.size(), pos);
      if (min_record > 0 && e.count > remaining / min_record)
        throw InputError(path + ": element " + e.name + " declares " + std::to_string(e.count) +
                         " records but the file is too short to hold them (truncated?)");
    }
    if (is_vertex) {
      if (ix < 0 || iy < 0 || iz < 0) throw InputError(path + ": vertex element lacks x, y, z");
      have_vertex = true;
      cloud.xyz.resize(e.count);
      const bool extras = iframe >= 0 && iu >= 0 && iv >= 0 && isig >= 0;
      if (extras) {
        cloud.frame.resize(e.count);
        cloud.u.resize(e.count);
        cloud.v.resize(e.count);
        cloud.sigma_px.resize(e.count);
      }
      auto all_present = [](const int* idx) {
        for (int t = 0; t < 6; ++t)
          if (idx[t] < 0) return false;
        return true;
      };
      if (all_present(icov)) cloud.covariance_mm2.resize(e.count);
      if (all_present(itotal)) cloud.total_covariance_mm2.resize(e.count);
    }
    std::vector<double> values(e.properties.size());
    for (std::size_t i = 0; i < e.count; ++i) {
      const std::string where = path + ": element " + e.name + " " + std::to_string(i);
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        const Property& p = e.properties[k];
        if (ascii) {
          if (!p.count_type.empty()) {
            double n = 0;
            if (!(ascii_stream >> n) || n < 0 || n > static_cast<double>(bytes.size()))
              throw InputError(where + ": truncated list or invalid list length");
            for (long long j = 0; j < static_cast<long long>(n); ++j) {
              double dummy;
              if (!(ascii_stream >> dummy)) throw InputError(where + ": truncated list");
            }
            values[k] = n;
          } else if (!(ascii_stream >> values[k])) {
            throw InputError(where + ": truncated or non-numeric data");
          }
        } else {
          if (!p.count_type.empty()) {
            const int cs = type_size(p.count_type, where);
            if (pos + cs > bytes.size()) throw InputError(where + ": file is truncated");
            const double n = read_binary_scalar(bytes.data() + pos, p.count_type);
            pos += cs;
            if (n < 0 || n > static_cast<double>(bytes.size()))
              throw InputError(where + ": invalid list length " + std::to_string(n));
            const std::size_t skip = static_cast<std::size_t>(n) * type_size(p.type, where);
            if (pos + skip > bytes.size()) throw InputError(where + ": file is truncated");
            pos += skip;
            values[k] = n;
          } else {
            const int s = type_size(p.type, where);
            if (pos + s > bytes.size()) throw InputError(where + ": file is truncated");
            values[k] = read_binary_scalar(bytes.data() + pos, p.type);
            pos += s;
          }
        }
      }
      if (is_vertex) {
        cloud.xyz[i] = Eigen::Vector3d(values[ix], values[iy], values[iz]);
        if (!cloud.xyz[i].allFinite()) throw InputError(where + ": non-finite coordinate");
        if (!cloud.frame.empty()) {
          if (!(values[iframe] >= 0 && values[iframe] <= 2147483647.0))
            throw InputError(where + ": frame index out of range");
          cloud.frame[i] = static_cast<std::int32_t>(values[iframe]);
          cloud.u[i] = static_cast<float>(values[iu]);
          cloud.v[i] = static_cast<float>(values[iv]);
          cloud.sigma_px[i] = static_cast<float>(values[isig]);
        }
        // Covariance terms: finite, variances (xx, yy, zz = terms 0, 3, 5) non-negative.
        auto read_covariance = [&](const int* idx, std::array<float, 6>& out, const char* which) {
          for (int t = 0; t < 6; ++t) {
            out[t] = static_cast<float>(values[idx[t]]);
            if (!std::isfinite(out[t]) || ((t == 0 || t == 3 || t == 5) && out[t] < 0))
              throw InputError(where + ": " + which + " term " + kCovarianceNames[t] +
                               " is not finite or a negative variance");
          }
        };
        if (!cloud.covariance_mm2.empty())
          read_covariance(icov, cloud.covariance_mm2[i], "covariance");
        if (!cloud.total_covariance_mm2.empty())
          read_covariance(itotal, cloud.total_covariance_mm2[i], "total covariance");
      }
    }
  }
  if (!have_vertex) throw InputError(path + ": PLY has no vertex element");
  return cloud;
}

}  // namespace tracemet
