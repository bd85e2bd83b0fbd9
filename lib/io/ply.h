// PLY point clouds. Written as binary little-endian with
//   double x, y, z (mm); int frame; float u, v, sigma_px  (extras when the cloud has them)
//   float cxx, cxy, cxz, cyy, cyz, czz (mm², the per-point random covariance, if present)
//   float cxx_total, ..., czz_total     (mm², the total covariance, if present)
// and comment lines naming the producer. Clouds without the covariance terms (older files)
// read as before; the terms are read when all six of a group are present.
//
// The reader (the PLY container of io/ply_format.h, shared with the mesh reader) accepts
// ASCII (CRLF tolerated), binary little- and big-endian files with vertex x, y, z of any PLY
// scalar type, and skips elements and properties it does not use (faces, the range_grid of the
// Stanford scans, colours). Coordinates are taken as mm; io/cloud_io.h's read_cloud converts
// other declared units.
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
// The cloud in PLY `bytes`; `name` (usually the path) names the file in messages. InputError
// "<name>: header line N: ...", "<name>: line N: vertex I: ..." (ASCII) or "<name>: byte offset
// B: vertex I: ..." (binary) for malformed or truncated files, non-finite coordinates, invalid
// covariance terms; "<name>: PLY has no vertex element".
[[nodiscard]] PointCloud parse_ply_cloud(const std::string& bytes, const std::string& name);
// parse_ply_cloud of the file; IoError if it cannot be read.
[[nodiscard]] PointCloud read_ply(const std::string& path);
// Only the vertex positions (x, y, z), for figures and other readers that need no more: binary
// files of fixed-size records are read at the three properties' offsets (~20x faster than
// parse_ply_cloud on a reconstructed cloud with covariances); other files go through
// parse_ply_cloud. Same errors for the positions (non-finite, truncated, no vertex element).
[[nodiscard]] std::vector<Eigen::Vector3d> parse_ply_positions(const std::string& bytes,
                                                               const std::string& name);
[[nodiscard]] std::vector<Eigen::Vector3d> read_ply_positions(const std::string& path);

}  // namespace tracemet
