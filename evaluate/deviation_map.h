// The deviation colour map of an inspection (for people; the numbers are in the JSON): the
// aligned points seen orthographically along a view direction, each drawn as a disc coloured by
// its signed deviation on a diverging map (blue − · white 0 · red +, ColorBrewer RdBu), clipped
// at ±range, with a colour bar labelled in mm. Unmatched (NaN) points are grey.
//
// Units: mm. Failure modes: InputError for points/deviations of different lengths, no finite
// point, or invalid options; IoError if the PNG cannot be written (nothing is left behind).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

namespace tracemet {

struct DeviationMapOptions {
  int width_px = 1200;  // of the plot area; the legend adds a strip on the right
  int max_height_px = 1200;
  // Colour range ±range_mm; <= 0: the 99th percentile of |deviation| (the caller passes the
  // tolerance when there is one, so that the colours read against it).
  double range_mm = 0.0;
  // Direction the viewer looks along (need not be unit); default: against the axis of least
  // spread of the points (a scanned face is seen face-on).
  std::optional<Eigen::Vector3d> view_direction;
  int point_radius_px = 0;  // <= 0: from the point density (discs touch)
  std::string title;        // printed at the top left
  void validate() const;
};

// PNG bytes of the map.
[[nodiscard]] std::string render_deviation_map_png(const std::vector<Eigen::Vector3d>& points,
                                                   const std::vector<double>& deviation_mm,
                                                   const DeviationMapOptions& options = {});
// Atomic write of render_deviation_map_png.
void write_deviation_map(const std::string& path, const std::vector<Eigen::Vector3d>& points,
                         const std::vector<double>& deviation_mm,
                         const DeviationMapOptions& options = {});

// The colour (B, G, R) of a deviation t in [−1, 1] (clamped) on the diverging map.
[[nodiscard]] Eigen::Vector3i deviation_colour_bgr(double t);

}  // namespace tracemet
