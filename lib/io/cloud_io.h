// Point-cloud files, read into geometry/point_cloud.h's PointCloud in mm:
//   .ply  the PLY reader of io/ply.h (ASCII with CRLF, binary little/big-endian; faces and other
//         elements skipped; tracemet's per-point extras and covariances kept, covariances
//         scaled with the unit²).
//   .pcd  Point Cloud Library format, DATA ascii or binary; fields x, y, z (COUNT 1, any TYPE
//         and SIZE, any order), other fields skipped. DATA binary_compressed is refused (convert
//         with `pcl_convert_pcd_ascii_binary IN OUT 1`). In an organised cloud (HEIGHT > 1) a
//         point with a NaN coordinate is PCL's "no return": dropped and counted.
//   .xyz  one point per line, x y z separated by blanks, commas or semicolons; extra columns
//         ignored; '#' starts a comment; blank lines skipped.
// Extensions are case-insensitive. The unit is declared in CloudReadOptions (mm by default).
//
// Errors: IoError when the file cannot be read; InputError naming the file and the place
// ("<path>: line N: ...", "<path>: byte offset B: ..."): malformed or truncated data, a NaN or
// infinite coordinate (outside organised PCD), a cloud with no points. Warnings (an extent
// implausible for the declared unit, a PCD viewpoint that is not the identity, trailing data)
// go to CloudSummary. core/length_unit.h's scale_mismatch_warning compares a cloud with a mesh.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "core/json_reader.h"
#include "core/length_unit.h"
#include "geometry/point_cloud.h"

namespace tracemet {

enum class CloudFormat { kPly, kPcd, kXyz };

struct CloudReadOptions {
  // The file's unit (converted to mm) and the plausible extent (warned about outside it).
  DeclaredUnits units;
  void validate() const;  // InputError "cloud read options: ..." naming the option
};

struct CloudSummary {
  std::string status = "not run";  // "ok" once the cloud was read
  std::string source;              // the path (or name) read
  std::string format;              // "binary little-endian PLY", "ASCII PCD", "XYZ", ...
  LengthUnit units = LengthUnit::kMillimetre;           // declared unit of the file
  std::size_t points = 0;                               // in the returned cloud
  std::size_t dropped_points = 0;                       // NaN points of an organised PCD
  Eigen::Vector3d extent_mm = Eigen::Vector3d::Zero();  // bounding-box sides, mm
  std::vector<std::string> warnings;                    // each "<source>: ..."
};

// {"status", "source", "format", "units", "points", "dropped_points", "extent_mm", "warnings"}
[[nodiscard]] Json to_json(const CloudSummary& summary);

// The format of `path` by its extension. InputError naming the path and the accepted ones.
[[nodiscard]] CloudFormat cloud_format_from_path(const std::string& path);

// Reads, converts to mm, checks. `summary` (may be null) receives what happened.
[[nodiscard]] PointCloud read_cloud(const std::string& path, const CloudReadOptions& options = {},
                                    CloudSummary* summary = nullptr);
// The same from bytes in memory; `name` names them in messages.
[[nodiscard]] PointCloud parse_cloud(const std::string& bytes, const std::string& name,
                                     CloudFormat format, const CloudReadOptions& options = {},
                                     CloudSummary* summary = nullptr);

// Writers of x, y, z only (double, 17 significant digits in text), for tests and tools; PLY
// clouds are written by io/ply.h.
[[nodiscard]] std::string encode_pcd(const PointCloud& cloud, bool binary);
[[nodiscard]] std::string encode_xyz(const PointCloud& cloud);

}  // namespace tracemet
