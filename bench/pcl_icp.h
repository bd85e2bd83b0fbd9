// The PCL baseline of bench_align: pcl::IterativeClosestPointWithNormals (point-to-plane, linear
// least squares, k-d tree nearest neighbours on the mesh *vertices* with their normals). Behind
// plain std types so that only pcl_icp.cpp includes PCL (PITFALLS.md: PCL 1.13 and C++17
// over-alignment).
#pragma once

#include <array>
#include <vector>

namespace tracemet::bench {

struct PclIcpSettings {
  int max_iterations = 60;
  double transformation_epsilon = 1e-12;  // PCL's squared-change criterion
  double max_correspondence_mm = 5.0;
};

struct PclIcpRun {
  std::array<double, 16> cad_from_scan{};  // column-major 4×4
  int iterations = 0;
  bool converged = false;
  double seconds_setup = 0.0;  // k-d tree of the target (thread CPU time)
  double seconds_align = 0.0;
};

// target: mesh vertices (x, y, z, nx, ny, nz) in mm; source: scan points in mm; init: 4×4
// column-major cad_from_scan. Subtracts the target centroid internally (PITFALLS.md).
PclIcpRun run_pcl_icp(const std::vector<std::array<double, 6>>& target,
                      const std::vector<std::array<double, 3>>& source,
                      const std::array<double, 16>& init, const PclIcpSettings& settings);

}  // namespace tracemet::bench
