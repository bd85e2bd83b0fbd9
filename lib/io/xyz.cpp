// XYZ text clouds (io/cloud_io.h).
#include <sstream>

#include "core/error.h"
#include "io/cloud_formats.h"
#include "io/cloud_io.h"
#include "io/text_scan.h"

namespace tracemet {
namespace cloud_formats {

ParsedCloud parse_xyz(const std::string& bytes, const std::string& name) {
  ParsedCloud out;
  out.format = "XYZ";
  LineReader lines(bytes);
  std::string_view line;
  std::vector<std::string_view> fields;
  while (lines.next(line)) {
    split_fields(strip_comment(line), fields, " \t\r\f\v,;");
    if (fields.empty()) continue;
    const std::string where = name + ": line " + std::to_string(lines.line_number());
    if (fields.size() < 3)
      throw InputError(where + ": expected x y z, found " + std::to_string(fields.size()) +
                       " value(s)");
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k) {
      const auto v = parse_double(fields[k]);
      if (!v)
        throw InputError(where + ": '" + std::string(fields[k]) +
                         "' is not a number (x y z expected; comment lines start with #)");
      p[k] = *v;
    }
    if (!p.allFinite()) throw InputError(where + ": non-finite coordinate");
    out.cloud.xyz.push_back(p);  // further columns (intensity, normals, colour) are ignored
  }
  return out;
}

}  // namespace cloud_formats

std::string encode_xyz(const PointCloud& cloud) {
  std::ostringstream os;
  os.precision(17);
  os << "# x y z (mm), " << cloud.size() << " points, written by tracemet\n";
  for (const auto& p : cloud.xyz) os << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
  return os.str();
}

}  // namespace tracemet
