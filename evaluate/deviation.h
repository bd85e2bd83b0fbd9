// Deviation analysis of an aligned scan against its CAD model (seed 004 section 3.6.2): the
// signed distance of every point to the design surface (+ outside the material, see
// evaluate/mesh_distance.h), statistics overall and per named region, a histogram, and the
// conformance of the extreme deviations to a profile tolerance (evaluate/decision.h).
//
// Uncertainty of one point's deviation d_i = n_i·(q_i − s_i): u²(d_i) = n_iᵀ Σ_i n_i (the
// point's own covariance, rotated into the CAD frame) + g_iᵀ Σ_pose g_i with
// g_i = ((q_i − c') × n_i, n_i) (the alignment's pose covariance, evaluate/align.h). The
// verdict takes the largest and the smallest deviation, each with its own U = k·u: the part
// conforms to ±tolerance when both lie inside the tolerance zone by their U (ISO 14253-1). The
// extremes of noisy points are biased outward (as a peak-to-valley is); the statistics
// (percentiles, fraction within tolerance) are the robust view and are reported beside them.
//
// Units: mm. Failure modes: InputError for invalid options, a point count that does not match
// the covariances or the regions, a face-region table that does not cover the mesh's faces;
// NumericalError when no point is within max_distance_mm of the surface.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "core/json_reader.h"
#include "evaluate/decision.h"
#include "evaluate/mesh_distance.h"

namespace tracemet {

struct DeviationOptions {
  // Profile tolerance zone of the deviations, mm (e.g. ±0.05). Without one, no verdict and no
  // fraction within tolerance are reported.
  std::optional<ToleranceZone> tolerance;
  DecisionRule decision_rule = DecisionRule::kGuardBanded;
  double coverage_factor = 2.0;  // k of U = k·u for the verdicts
  // Points farther than this from the surface are not matched (reported as such), mm.
  double max_distance_mm = std::numeric_limits<double>::infinity();
  int histogram_bins = 40;
  // Histogram range ±range_mm; <= 0: the larger of |p0.5| and |p99.5| of the deviations.
  double histogram_range_mm = 0.0;
  void validate() const;  // InputError "deviation options: <field> ..."
};

struct DeviationStatistics {
  std::size_t points = 0;
  double mean_mm = 0.0, std_mm = 0.0, rms_mm = 0.0;
  double min_mm = 0.0, max_mm = 0.0;
  double p5_mm = 0.0, p50_mm = 0.0, p95_mm = 0.0;
  double median_abs_mm = 0.0;
  // Fraction of the points within the tolerance zone (−1 without a tolerance).
  double fraction_within_tolerance = -1.0;
  // Uncertainty of the extreme deviations (k = DeviationOptions::coverage_factor).
  double u_min_mm = 0.0, u_max_mm = 0.0;
  std::size_t index_min = 0, index_max = 0;  // the points of min_mm and max_mm
  std::optional<ConformanceDecision> min_decision, max_decision;
  std::optional<Verdict> verdict;  // combined (min and max), with a tolerance
};

struct DeviationHistogram {
  double lower_mm = 0.0, upper_mm = 0.0;  // bins are equal in [lower, upper)
  std::vector<std::size_t> counts;
  std::size_t below = 0, above = 0;  // points outside the range
};

struct RegionDeviation {
  std::string name;
  std::size_t points = 0;  // matched points whose closest surface point lies in the region
  // The region's statistics; nullopt when no matched point lies nearest to it (zeros would read
  // as a perfect region), and then `no_statistics_reason` says why.
  std::optional<DeviationStatistics> statistics;
  std::string no_statistics_reason;
};

struct DeviationResult {
  // Per input point: the signed deviation (NaN if unmatched) and its standard uncertainty.
  std::vector<double> deviation_mm, u_deviation_mm;
  std::vector<int> region;  // per point, index into `regions` (−1 if unmatched)
  std::size_t unmatched = 0;
  DeviationStatistics overall;
  std::vector<RegionDeviation> regions;  // empty when the CAD has no named regions
  // (a region without points is warned about in `warnings`)
  DeviationHistogram histogram;
  std::vector<std::string> warnings;
  DeviationOptions options;
};

// Named regions of a CAD model: a name per region and the region of every face.
struct CadRegions {
  std::vector<std::string> names;
  std::vector<int> face_region;  // size = mesh faces, values in [0, names.size())
};

// Deviations of `points_in_cad` (mm, already aligned to the CAD frame). `covariances_in_cad`
// (mm², per point, in the CAD frame) may be empty (then only the pose term is used);
// `pose_covariance` (6×6 about `pose_centre_mm`, evaluate/align.h) may be zero.
[[nodiscard]] DeviationResult analyse_deviations(
    const std::vector<Eigen::Vector3d>& points_in_cad,
    const std::vector<Eigen::Matrix3d>& covariances_in_cad, const MeshDistance& cad,
    const Eigen::Matrix<double, 6, 6>& pose_covariance, const Eigen::Vector3d& pose_centre_mm,
    const CadRegions* regions, const DeviationOptions& options = {});

[[nodiscard]] Json to_json(const DeviationStatistics& statistics);
// Everything but the per-point arrays (they go into the PLY of the deviations).
[[nodiscard]] Json to_json(const DeviationResult& result);

}  // namespace tracemet
