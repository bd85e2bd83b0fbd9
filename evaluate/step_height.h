// Step heights of a staircase artefact (step master) from a point cloud, without any prior
// knowledge of where the steps are: the levels are found as clusters of heights above a
// robust reference plane, and each level's top is fitted by a plane away from its edges
// (seed 000 §5.2: "measured data for steps are utilized to fit planes").
//
// This is the first, statistics-only evaluation: u_statistical_mm is the type-A standard
// uncertainty from the plane-fit residuals. The full GUM budget (calibration, artefact
// certificate) is added by the uncertainty layer.
#pragma once

#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

#include "core/json_reader.h"
#include "geometry/plane.h"

namespace tracemet {

struct StepHeightOptions {
  double level_bin_mm = 0.002;       // histogram bin for finding levels
  double min_level_gap_mm = 0.006;   // levels closer than this merge into one
  double min_level_fraction = 0.02;  // a level needs this share of the points
  double edge_margin_mm = 0.05;      // trimmed from each end of a level along the step axis
  double outlier_k = 4.0;            // iterate the level plane fit, dropping |r| > k·rms
  int ransac_iterations = 400;       // reference plane search
  double ransac_threshold_mm = 0.002;
  std::uint64_t seed = 1;            // RANSAC sampling is seeded: same cloud, same result
  void validate() const;             // InputError naming the option
};

struct StepLevel {
  Plane plane;                       // fitted top, normal towards increasing height
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double height_mm = 0.0;            // mean height above the reference plane
  double rms_mm = 0.0;               // residual RMS of the top's plane fit
  std::size_t points_used = 0;
};

struct StepJump {
  int lower = 0, upper = 0;          // indices into levels (sorted by height)
  double height_mm = 0.0;            // symmetric plane-to-plane distance
  double u_statistical_mm = 0.0;     // 1σ, from the residuals of both fits
};

struct StepHeightSummary {
  std::string status = "not run";    // "ok" when returned by measure_step_heights
  std::vector<StepLevel> levels;     // sorted by height, lowest first
  std::vector<StepJump> jumps;       // between consecutive levels
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();  // unit normal of the reference plane
};

// The level finding of measure_step_heights, exposed for evaluate/step_evaluation.h: a RANSAC
// reference plane (the most populated level), a histogram of heights above it, levels = runs of
// populated bins, and the in-plane step axis across the edges (Fisher discriminant of the levels).
struct StepLevelSegmentation {
  Plane reference;  // refined on its inliers; normal = up
  // Unit normal of the reference plane, oriented so that most points lie above it (so "up" may
  // point away from the sensor when the reference is the top level; callers that need the
  // physical orientation re-orient it).
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();  // unit, ⟂ up, across the edges (sign arbitrary)
  // Indices into the points of each level, levels sorted by height along `up`, lowest first;
  // points between levels (risers, strays) belong to none.
  std::vector<std::vector<std::size_t>> level_points;
};

// Throws what measure_step_heights throws for the same reasons (options, < 100 points, no
// reference plane, fewer than two levels, unbinnable height range).
[[nodiscard]] StepLevelSegmentation segment_step_levels(const std::vector<Eigen::Vector3d>& points,
                                                        const StepHeightOptions& options = {});

// Extent [s_min, s_max] of the points `indices` along `axis` (mm), from the 0.5 % and 99.5 %
// quantiles of axis·p so that a few stray points do not widen it. NumericalError if empty.
[[nodiscard]] std::pair<double, double> level_extent_along(
    const std::vector<Eigen::Vector3d>& points, const std::vector<std::size_t>& indices,
    const Eigen::Vector3d& axis);

// Throws InputError for invalid options and NumericalError (with the reason) when the cloud has
// fewer than 100 points, no reference plane is found, fewer than two levels are found, a level
// has fewer than 10 points away from its edges, or the height range cannot be binned.
[[nodiscard]] StepHeightSummary measure_step_heights(const std::vector<Eigen::Vector3d>& points,
                                                     const StepHeightOptions& options = {});

[[nodiscard]] Json to_json(const StepHeightSummary& summary);

}  // namespace tracemet
