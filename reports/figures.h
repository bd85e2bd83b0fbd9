// The figures of the HTML report that need the measured data, not only the report JSON: the
// step profile (the cloud's points across the steps with the fitted level planes and the
// evaluation bands) and the depth map (the cloud seen along its "up" direction, coloured by
// height). Both are made from the cloud the report's results name (its hash was checked by
// build_report).
//
// Units: mm in, µm on the axes. Failure modes: IoError / InputError from reading the cloud;
// a report without the data a figure needs gives an empty figure (the HTML then says so).
#pragma once

#include <string>
#include <vector>

#include "core/json_reader.h"

namespace tracemet::reports {

struct DepthMap {
  std::string png;                   // PNG bytes; empty when there is no cloud
  double lo_um = 0.0, hi_um = 0.0;   // colour range: heights above the reference (or LS) plane
  std::vector<std::string> stops;    // the colour map from lo to hi, "#rrggbb"
  std::string cloud;                 // which cloud
  double pixel_mm = 0.0;             // cell size of one map pixel before scaling
};

struct ReportFigures {
  std::string step_profile_svg;  // empty without a step result
  DepthMap depth_map;
  std::string deviation_map_png;  // the alignment's PNG bytes, empty without one
};

struct FigureOptions {
  int max_profile_points = 3000;    // points drawn in the step profile (every n-th point)
  int depth_map_width_px = 900;     // largest displayed width (height at most 2/3 of it)
  void validate() const;            // InputError for values < 100
};

// Reads the clouds named by the report and draws the figures.
[[nodiscard]] ReportFigures make_figures(const Json& report, const FigureOptions& options = {});

}  // namespace tracemet::reports
