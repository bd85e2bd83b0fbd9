// Internal to lib/io: the PCD and XYZ parsers behind io/cloud_io.h's parse_cloud. Each returns
// the cloud in the file's units, coordinates finite (checked with the file position).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "geometry/point_cloud.h"

namespace tracemet::cloud_formats {

struct ParsedCloud {
  PointCloud cloud;
  std::string format;                 // for CloudSummary::format
  std::vector<std::string> warnings;  // "<name>: ..."
  std::size_t dropped_points = 0;
};

[[nodiscard]] ParsedCloud parse_pcd(const std::string& bytes, const std::string& name);
[[nodiscard]] ParsedCloud parse_xyz(const std::string& bytes, const std::string& name);

}  // namespace tracemet::cloud_formats
