// PLY point clouds. Written as binary little-endian with
//   double x, y, z (mm); int frame; float u, v, sigma_px  (extras when the cloud has them)
//   float cxx, cxy, cxz, cyy, cyz, czz (mm², the per-point random covariance, if present)
//   float cxx_total, ..., czz_total     (mm², the total covariance, if present)
// and comment lines naming the producer. Clouds without the covariance terms (older files)
// read as before; the terms are read when all six of a group are present. The reader accepts ASCII and binary little-endian
// files with vertex x, y, z of any PLY scalar type and skips other elements
// and properties it does not know (e.g. range_grid of the Stanford scans), tolerating CRLF.
#pragma once

#include <string>
#include <vector>

#include "geometry/point_cloud.h"

namespace tracemet {

// Serialises to PLY bytes. `comments` become "comment ..." header lines.
[[nodiscard]] std::string encode_ply(const PointCloud& cloud,
                                     const std::vector<std::string>& comments = {});
// Atomic write of encode_ply.
void write_ply(const std::string& path, const PointCloud& cloud,
               const std::vector<std::string>& comments = {});
// InputError "<path>: header line N: ..." for malformed files.
[[nodiscard]] PointCloud read_ply(const std::string& path);

}  // namespace tracemet
