// PCD (Point Cloud Library) reader and writer (io/cloud_io.h).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <sstream>

#include "core/error.h"
#include "io/byte_order.h"
#include "io/cloud_formats.h"
#include "io/cloud_io.h"
#include "io/text_scan.h"

namespace tracemet {
namespace cloud_formats {
namespace {

struct PcdField {
  std::string name;
  int size = 4;            // bytes per value
  char type = 'F';         // F float, I signed, U unsigned
  int count = 1;           // values per point
  int value_index = 0;     // first value of this field in an ASCII line
  std::size_t offset = 0;  // first byte of this field in a binary record
};

// A binary value of `field` at p, little-endian (PCL writes the host order, little-endian on
// every platform it supports).
double load_value(const PcdField& field, const char* p) {
  if (field.type == 'F') return field.size == 4 ? load_le<float>(p) : load_le<double>(p);
  if (field.type == 'I') {
    switch (field.size) {
      case 1:
        return load_le<std::int8_t>(p);
      case 2:
        return load_le<std::int16_t>(p);
      case 4:
        return load_le<std::int32_t>(p);
      default:
        return static_cast<double>(load_le<std::int64_t>(p));
    }
  }
  switch (field.size) {
    case 1:
      return load_le<std::uint8_t>(p);
    case 2:
      return load_le<std::uint16_t>(p);
    case 4:
      return load_le<std::uint32_t>(p);
    default:
      return static_cast<double>(load_le<std::uint64_t>(p));
  }
}

}  // namespace

ParsedCloud parse_pcd(const std::string& bytes, const std::string& name) {
  LineReader lines(bytes);
  std::string_view line;
  std::vector<std::string_view> fields;
  std::vector<PcdField> pcd;
  long long width = -1, height = 1, points = -1;
  std::string data;
  std::vector<double> viewpoint;
  bool have_size = false, have_type = false;
  ParsedCloud out;
  while (lines.next(line)) {
    split_fields(strip_comment(line), fields);
    if (fields.empty()) continue;
    const std::string where = name + ": line " + std::to_string(lines.line_number());
    const std::string key(fields[0]);
    const std::size_t n_values = fields.size() - 1;
    // Non-negative, and no larger than the file's size: every count here is of points or
    // bytes, so a larger one is corrupt (and would overflow the products below).
    auto integer_at = [&](std::size_t i) {
      const auto v = parse_integer(fields[i]);
      if (!v || *v < 0 || static_cast<unsigned long long>(*v) > bytes.size())
        throw InputError(where + ": " + key + " value '" + std::string(fields[i]) +
                         "' is not an integer between 0 and the file size");
      return *v;
    };
    auto per_field = [&]() {
      if (pcd.empty()) throw InputError(where + ": " + key + " before FIELDS");
      if (n_values != pcd.size())
        throw InputError(where + ": " + key + " has " + std::to_string(n_values) + " values for " +
                         std::to_string(pcd.size()) + " fields");
    };
    if (key == "VERSION") {
      continue;
    } else if (key == "FIELDS") {
      if (n_values == 0) throw InputError(where + ": FIELDS lists no field");
      pcd.assign(n_values, PcdField{});
      for (std::size_t i = 0; i < n_values; ++i) pcd[i].name = std::string(fields[1 + i]);
    } else if (key == "SIZE") {
      per_field();
      for (std::size_t i = 0; i < n_values; ++i) {
        const long long s = integer_at(1 + i);
        if (s != 1 && s != 2 && s != 4 && s != 8)
          throw InputError(where + ": SIZE " + std::to_string(s) + " of field " + pcd[i].name +
                           " is not 1, 2, 4 or 8");
        pcd[i].size = static_cast<int>(s);
      }
      have_size = true;
    } else if (key == "TYPE") {
      per_field();
      for (std::size_t i = 0; i < n_values; ++i) {
        const std::string_view t = fields[1 + i];
        if (t.size() != 1 || (t[0] != 'F' && t[0] != 'I' && t[0] != 'U'))
          throw InputError(where + ": TYPE '" + std::string(t) + "' of field " + pcd[i].name +
                           " is not F, I or U");
        pcd[i].type = t[0];
      }
      have_type = true;
    } else if (key == "COUNT") {
      per_field();
      for (std::size_t i = 0; i < n_values; ++i) {
        const long long c = integer_at(1 + i);
        if (c < 1 || c > 1000000)
          throw InputError(where + ": COUNT of field " + pcd[i].name + " must be >= 1");
        pcd[i].count = static_cast<int>(c);
      }
    } else if (key == "WIDTH") {
      if (n_values != 1) throw InputError(where + ": WIDTH takes one value");
      width = integer_at(1);
    } else if (key == "HEIGHT") {
      if (n_values != 1) throw InputError(where + ": HEIGHT takes one value");
      height = integer_at(1);
    } else if (key == "POINTS") {
      if (n_values != 1) throw InputError(where + ": POINTS takes one value");
      points = integer_at(1);
    } else if (key == "VIEWPOINT") {
      viewpoint.clear();
      for (std::size_t i = 1; i < fields.size(); ++i) {
        const auto v = parse_double(fields[i]);
        if (!v)
          throw InputError(where + ": VIEWPOINT value '" + std::string(fields[i]) +
                           "' is not a number");
        viewpoint.push_back(*v);
      }
      if (viewpoint.size() != 7)
        throw InputError(where + ": VIEWPOINT takes 7 values (tx ty tz qw qx qy qz)");
    } else if (key == "DATA") {
      if (n_values != 1) throw InputError(where + ": DATA takes one value");
      data = std::string(fields[1]);
      break;
    } else {
      throw InputError(where + ": unknown PCD header keyword '" + key + "'");
    }
  }
  if (data.empty()) throw InputError(name + ": PCD header has no DATA line (not a PCD file?)");
  const std::string header_end = name + ": line " + std::to_string(lines.line_number());
  if (pcd.empty()) throw InputError(header_end + ": PCD header has no FIELDS line");
  if (!have_size || !have_type) throw InputError(header_end + ": PCD header lacks SIZE or TYPE");
  for (const PcdField& f : pcd)
    if (f.type == 'F' && f.size != 4 && f.size != 8)
      throw InputError(header_end + ": field " + f.name + " is TYPE F with SIZE " +
                       std::to_string(f.size) + " (4 or 8)");
  if (width < 0) throw InputError(header_end + ": PCD header has no WIDTH");
  if (points < 0) points = width * height;  // POINTS is optional before v0.7
  if (width * height != points)
    out.warnings.push_back(name + ": WIDTH x HEIGHT = " + std::to_string(width * height) +
                           " but POINTS = " + std::to_string(points) + "; POINTS is used");
  if (!viewpoint.empty()) {
    const double identity[7] = {0, 0, 0, 1, 0, 0, 0};
    if (!std::equal(viewpoint.begin(), viewpoint.end(), identity))
      out.warnings.push_back(name +
                             ": the VIEWPOINT is not the identity; coordinates are read "
                             "as stored (not transformed by it)");
  }
  int ixyz[3] = {-1, -1, -1};
  int value_index = 0;
  std::size_t record_bytes = 0;
  for (std::size_t i = 0; i < pcd.size(); ++i) {
    pcd[i].value_index = value_index;
    pcd[i].offset = record_bytes;
    value_index += pcd[i].count;
    record_bytes += static_cast<std::size_t>(pcd[i].size) * pcd[i].count;
    for (int k = 0; k < 3; ++k)
      if (pcd[i].name == std::string(1, static_cast<char>('x' + k))) ixyz[k] = static_cast<int>(i);
  }
  for (int k = 0; k < 3; ++k) {
    if (ixyz[k] < 0)
      throw InputError(name + ": PCD has no field " + std::string(1, static_cast<char>('x' + k)) +
                       " (FIELDS must include x y z)");
    if (pcd[ixyz[k]].count != 1)
      throw InputError(name + ": PCD field " + pcd[ixyz[k]].name + " has COUNT " +
                       std::to_string(pcd[ixyz[k]].count) + ", expected 1");
  }
  // NaN marks a pixel without a return in organised clouds (PCL's convention).
  const bool organised = height > 1;
  auto add_point = [&](const Eigen::Vector3d& p, const std::string& where) {
    if (p.allFinite()) {
      out.cloud.xyz.push_back(p);
      return;
    }
    if (organised && !p.array().isInf().any()) {
      ++out.dropped_points;
      return;
    }
    throw InputError(where + ": non-finite coordinate");
  };

  const std::size_t data_offset = lines.offset();
  if (data == "ascii") {
    out.format = "ASCII PCD";
    out.cloud.xyz.reserve(
        std::min<std::size_t>(static_cast<std::size_t>(points), bytes.size() / 6 + 1));
    long long read = 0;
    while (read < points && lines.next(line)) {
      split_fields(line, fields);
      if (fields.empty()) continue;
      const std::string where = name + ": line " + std::to_string(lines.line_number());
      if (fields.size() != static_cast<std::size_t>(value_index))
        throw InputError(where + ": expected " + std::to_string(value_index) +
                         " values (FIELDS x COUNT), found " + std::to_string(fields.size()));
      Eigen::Vector3d p;
      for (int k = 0; k < 3; ++k) {
        const std::string_view token = fields[pcd[ixyz[k]].value_index];
        const auto v = parse_double(token);
        if (!v) throw InputError(where + ": '" + std::string(token) + "' is not a number");
        p[k] = *v;
      }
      add_point(p, where);
      ++read;
    }
    if (read < points)
      throw InputError(name + ": line " + std::to_string(lines.line_number()) +
                       ": the file ends after " + std::to_string(read) + " of " +
                       std::to_string(points) + " points (truncated?)");
    while (lines.next(line))
      if (strip_comment(line).find_first_not_of(" \t\r\f\v") != std::string_view::npos) {
        out.warnings.push_back(name + ": line " + std::to_string(lines.line_number()) +
                               ": data after the " + std::to_string(points) +
                               " points of POINTS ignored");
        break;
      }
  } else if (data == "binary") {
    out.format = "binary PCD";
    const std::size_t available = bytes.size() - std::min(bytes.size(), data_offset);
    if (record_bytes == 0 || static_cast<std::size_t>(points) > available / record_bytes) {
      const std::size_t complete = record_bytes ? available / record_bytes : 0;
      throw InputError(
          name + ": byte offset " + std::to_string(data_offset + complete * record_bytes) +
          ": truncated binary PCD (expected " + std::to_string(points) + " points of " +
          std::to_string(record_bytes) + " bytes from offset " + std::to_string(data_offset) +
          "; the file has " + std::to_string(bytes.size()) + " bytes, " + std::to_string(complete) +
          " complete points)");
    }
    out.cloud.xyz.reserve(static_cast<std::size_t>(points));
    for (long long i = 0; i < points; ++i) {
      const std::size_t record = data_offset + static_cast<std::size_t>(i) * record_bytes;
      Eigen::Vector3d p;
      for (int k = 0; k < 3; ++k)
        p[k] = load_value(pcd[ixyz[k]], bytes.data() + record + pcd[ixyz[k]].offset);
      add_point(p,
                name + ": byte offset " + std::to_string(record) + ": point " + std::to_string(i));
    }
    const std::size_t used = static_cast<std::size_t>(points) * record_bytes;
    if (available > used)
      out.warnings.push_back(name + ": " + std::to_string(available - used) + " bytes after the " +
                             std::to_string(points) + " points of POINTS ignored");
  } else if (data == "binary_compressed") {
    throw InputError(header_end +
                     ": DATA binary_compressed is not supported; convert the file "
                     "to binary with `pcl_convert_pcd_ascii_binary IN OUT 1`");
  } else {
    throw InputError(header_end + ": unknown PCD DATA '" + data +
                     "' (ascii, binary or binary_compressed)");
  }
  if (out.dropped_points > 0)
    out.warnings.push_back(name + ": " + std::to_string(out.dropped_points) +
                           " points without a return (NaN) in the organised cloud dropped");
  return out;
}

}  // namespace cloud_formats

std::string encode_pcd(const PointCloud& cloud, bool binary) {
  std::ostringstream os;
  os.precision(17);
  os << "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\n"
     << "TYPE F F F\nCOUNT 1 1 1\nWIDTH " << cloud.size() << "\nHEIGHT 1\n"
     << "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << cloud.size() << "\nDATA "
     << (binary ? "binary" : "ascii") << "\n";
  if (!binary) {
    for (const auto& p : cloud.xyz) os << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
    return os.str();
  }
  std::string out = os.str();
  out.reserve(out.size() + 24 * cloud.size());
  for (const auto& p : cloud.xyz)
    for (int k = 0; k < 3; ++k) append_le(out, p[k]);
  return out;
}

}  // namespace tracemet
