// Flatness of a point cloud (ISO 12781-1 / ISO 1101 flatness tolerance): least-squares and
// minimum-zone flatness, optional outlier removal, and the Monte Carlo uncertainty of both from
// the per-point covariances (JCGM 101: first-order propagation is unreliable for a max − min).
//
// Least-squares (LS) flatness: the total-least-squares plane (fit_plane, lib/geometry/plane.h)
// through the centroid c with unit normal n (smallest singular vector of the scatter matrix,
// oriented n·z > 0; for a vertical plane, |n·z| <= 1e-9, the first of n's z, y, x above 1e-9 in
// magnitude is positive);
// residuals r_i = n·p_i + d; LS peak-to-valley PV = max r − min r, RMS = sqrt(mean r²).
//
// Degenerate point sets. With σ0 >= σ1 >= σ2 the scatter's singular values (σk/N the squared
// RMS extent along its k-th axis):
//   - sqrt(σ1/σ0) < kMinInPlaneExtentRatio (1e-3): InputError "points are (nearly) collinear".
//     A single sheet-of-light profile is such a set: points on one laser plane, spread along the
//     line and by the form and noise (µm) across it; without this limit the laser plane itself
//     would be taken as the fitted plane and its flatness reported as ~0. 1e-3 rejects a strip
//     whose RMS width is below 0.1 % of its RMS length (0.03 mm across a 100 mm profile) and
//     accepts any real flatness patch (a 2 mm land on a 100 mm part is 0.02).
//   - σ2 > kPoorNormalEigenRatio (0.1)·σ1: the normal is poorly defined (the thickness is more
//     than 0.32 of the minor in-plane extent): a warning in the result.
//   - all points exactly coplanar (exact predicate): width 0, kind "coplanar", and a warning
//     (measured points are not; the cloud was projected, synthesised or is one laser plane).
//
// Minimum-zone (MZ) flatness: the minimum distance between two parallel planes enclosing all
// points = the width of the point set, min over unit u of (max u·p − min u·p). The minimum is
// attained normal to a facet of the convex hull with its antipodal vertex (face–vertex pair) or
// normal to two hull edges (edge–edge pair) (Houle & Toussaint 1988). Algorithm, on the input
// doubles themselves:
//   1. the hull vertices, CGAL::extreme_points_3 with exact predicates (a flatness cloud of
//      1e5–1e6 points has a few hundred);
//   2. CGAL::Width_3 on the hull vertices only, in exact integer arithmetic on the exact values
//      of the doubles: every antipodal pair is enumerated and compared exactly, so degenerate
//      hulls (coplanar facets, parallel or nearly parallel edges on the two planes) cannot give
//      a wrong pair. A floating-point caliper walk over the pairs was ~4x faster in this step
//      (17–33 ms instead of 70–150 ms on 239–336 hull vertices) but gave widths down to 0.3 %
//      of the truth on nearly parallel edges and did not terminate on exactly parallel faces
//      (FlatnessMinimumZone.NearlyParallelHullEdgesOnBothPlanes);
//   3. the critical points: the hull vertices exactly on the two planes.
// Precision: the exact width of the given doubles, rounded once (sqrt of the double nearest the
// exact squared width: ≤ 1 ulp). Tests (tests/evaluate/flatness_test.cpp): equal to
// CGAL::Width_3 on all points; on constructed sets of known width 1 µm … 5 mm, randomly rotated
// and offset by ~1e3 mm, within 1e-9 relative (observed ≤ 1.4e-10 at 1 µm, all of it the
// half-ulp rounding, ≤ 5.7e-14 mm, of the stored 1e3 mm coordinates).
//
// Outlier removal (FlatnessOptions::outlier_rule = kSigma): iterated k·σ rejection on the LS
// residuals: fit, σ = RMS of the residuals of the points kept, drop every point with
// |r| > k·σ, refit, until nothing is dropped (or outlier_max_iterations). Removed points are
// reported by index. Note that k·σ clipping of Gaussian noise also drops genuine points (for
// k = 4 about 6e-5 of them) and caps PV near 2kσ; the default is no removal.
// FlatnessOptions::outlier_rule = kLargestFraction (VDI/VDE 2634-2's rule for its quality
// parameters: up to 0.3 % of the points may be left out): one round: LS fit of all points, the
// ⌊outlier_fraction·N⌋ points with the largest |residual| are removed, refit. The peak-to-valley
// is then a trimmed range (for Gaussian noise of σ about 2·2.97σ at 0.3 % instead of the
// ~2·4.3σ of the full range of 5e4 points), a quantile statistic far less driven by the single
// extreme points.
//
// Uncertainty (Monte Carlo, seeded): each trial adds to every used point an independent
// normal deviate with its own 3×3 covariance (PointCloud::covariance_mm2, the per-point random
// part; the calibration part, common to all points of a scan, is not sampled: its effect on
// flatness is a scale change of the form, not noise), and re-evaluates LS PV, LS RMS and the
// minimum zone (with kNone and kSigma the outlier removal is not repeated: the used points are
// fixed; with kLargestFraction every given point is perturbed and the removal is repeated in
// each trial, since a trimmed range of the kept points alone would be the untrimmed range of
// fresh noise; monte_carlo_minimum_zone = false leaves the minimum zone out of the trials, the
// costly part of each, e.g. for a trimmed-range evaluation that needs the LS PV only). Reported per
// quantity: the measured value F, the MC mean, its standard deviation u, the probabilistically
// symmetric coverage interval (JCGM 101 §7.7.1) and the noise bias E[F_MC] − F.
// "Noise bias of peak-to-valley": a max − min of noisy points is biased upward (E[F] > the
// noise-free flatness). The MC bias estimates this bias; it is REPORTED, never subtracted.
// It is exact to first order only when the form dominates the noise; for a nearly perfect plane
// (noise ≫ form) the measured points already carry one dose of noise, so E[F_MC] − F ≈
// (√2 − 1)·E[F] underestimates the true bias E[F] − 0 (tests state and check this), and u is
// that of a cloud with √2× the noise.
//
// Units: mm everywhere (the JSON also gives µm for the flatness values, *_um).
// Input checks (InputError naming the point index and the value): fewer than kMinFlatnessPoints
// points; a non-finite coordinate; |coordinate| > kMaxFlatnessCoordinateMm (1e6 mm = 1 km: a
// unit or data error; it also keeps the scatter matrix far from overflow); a nonzero
// |coordinate| < kMinNonzeroFlatnessCoordinateMm (1e-200 mm; exact 0 is fine). The exact
// arithmetic writes every coordinate as an integer multiple of 2^e with e the smallest binary
// exponent over all coordinates, so its cost grows with the exponent range of the coordinates:
// with the bounds above the integers have at most ~740 bits (typically 60–120 for a scan at
// ~1e3 mm), where one tiny nonzero value such as 1e-300 would make them ~1060 bits for every
// point. Also InputError: invalid options, non-finite covariances or covariances that are not
// positive semi-definite (naming the point), a missing covariance when Monte Carlo trials are
// requested (unless FlatnessOptions::skip_uncertainty_without_covariance), and (nearly) collinear
// or coincident points (above).
// NumericalError if the outlier removal leaves fewer than kMinFlatnessPoints points (cannot
// happen for k >= 2: one round removes fewer than N/k² points, since each has r² > k²σ² and
// Σr² = Nσ²; kept as a guard) or a (nearly) collinear set.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/json_reader.h"
#include "evaluate/range_monte_carlo.h"
#include "geometry/plane.h"
#include "geometry/point_cloud.h"

namespace tracemet {

inline constexpr std::size_t kMinFlatnessPoints = 4;
inline constexpr double kMaxFlatnessCoordinateMm = 1e6;
inline constexpr double kMinNonzeroFlatnessCoordinateMm = 1e-200;
inline constexpr double kMinInPlaneExtentRatio = 1e-3;  // minor / major in-plane RMS extent
inline constexpr double kPoorNormalEigenRatio = 0.1;    // σ2 / σ1 above which a warning is given
inline constexpr const char* kFlatnessSchema = "tracemet.flatness/1";

// VDI/VDE 2634-2: up to 0.3 % of the measured points may be left out of its quality parameters.
inline constexpr double kVdi2634OutlierFraction = 0.003;

enum class FlatnessOutlierRule { kNone, kSigma, kLargestFraction };
// "none", "k_sigma", "largest_fraction"
[[nodiscard]] std::string to_string(FlatnessOutlierRule rule);
// InputError "<where>: unknown outlier rule ..." for other names.
[[nodiscard]] FlatnessOutlierRule parse_flatness_outlier_rule(const std::string& name,
                                                              const std::string& where);

struct FlatnessOptions {
  FlatnessOutlierRule outlier_rule = FlatnessOutlierRule::kNone;
  double outlier_k = 4.0;           // k of the k·σ rule, >= 2 (in units of the residual RMS)
  int outlier_max_iterations = 20;  // fit/reject rounds, >= 1
  // kLargestFraction: the fraction of the points (those with the largest |LS residual|) removed,
  // in [0, 0.5); default VDI/VDE 2634-2's 0.3 %.
  double outlier_fraction = kVdi2634OutlierFraction;
  // Monte Carlo trials, 0 (no uncertainty) or >= 1/(1 − coverage_probability) (JCGM 101 7.2.2).
  // Each trial costs one full evaluation (≈ the minimum-zone time in bench/README.md).
  int monte_carlo_trials = 1000;
  // Points without covariances and monte_carlo_trials > 0: false = InputError; true = evaluate
  // without uncertainty, with uncertainty.status "not evaluated: cloud has no per-point
  // covariance" and a warning. The CLI sets it when --mc-trials is not given.
  bool skip_uncertainty_without_covariance = false;
  // false: the trials evaluate the LS values only (uncertainty.minimum_zone not evaluated).
  bool monte_carlo_minimum_zone = true;
  double coverage_probability = 0.95;  // p of the coverage interval, in (0, 1)
  std::uint64_t seed = 1;              // trial t uses its own stream from (seed, t)
  // Threads for the trials (a tbb::task_arena of that many, at most TBB's default concurrency);
  // 0 = TBB's default (every core the process may use). The results do not depend on it (each
  // trial has its own random stream and slot).
  int threads = 0;
  void validate() const;  // InputError "flatness options: <field> ..."
};

// Two parallel planes n·p = lower_offset_mm and n·p = upper_offset_mm enclosing all points.
struct MinimumZone {
  // The MZ flatness: the exact width of the given doubles, rounded once. upper_offset_mm −
  // lower_offset_mm is computed with the rounded normal and rounded offsets, so it differs from
  // width_mm by a few ulps of the offsets (~1e-13 mm for coordinates of ~1e3 mm).
  double width_mm = 0.0;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit, same side as the LS normal
  double lower_offset_mm = 0.0, upper_offset_mm = 0.0;
  // "face-vertex" (≥ 3 hull vertices on one plane: a facet, and its antipode), "edge-edge"
  // (2 + 2) or "coplanar" (all points exactly coplanar: width 0).
  std::string kind = "not run";
  // Indices into the points given: the hull vertices exactly on the lower plane, then those on
  // the upper plane (4 in general position; more when hull faces lie in the planes).
  std::vector<std::size_t> critical_points;
  std::size_t hull_vertices = 0;
};

// Monte Carlo distribution of one flatness value (value_mm: of the measured points; for the
// minimum zone and LS PV noise_bias_mm is the "noise bias of peak-to-valley" of the header
// comment; for the LS RMS the same estimate for the RMS).
using FlatnessUncertainty = TrialSummary;

struct FlatnessMonteCarlo {
  bool evaluated = false;
  std::string status = "not run";  // "ok", or why it was not run ("not evaluated: ...")
  int trials = 0;                  // trials run (0 when not evaluated)
  bool minimum_zone_sampled = false;  // minimum_zone below is filled (monte_carlo_minimum_zone)
  std::uint64_t seed = 0;
  double coverage_probability = 0.0;
  FlatnessUncertainty minimum_zone, ls_peak_to_valley, ls_rms;
};

struct FlatnessResult {
  std::string status = "not run";  // "ok" when returned by evaluate_flatness
  Plane ls_plane;                  // n·p + d = 0, oriented as fit_plane (n·(0,0,1) > 0)
  Eigen::Vector3d ls_point = Eigen::Vector3d::Zero();  // centroid of the used points (on it)
  double ls_peak_to_valley_mm = 0.0, ls_rms_mm = 0.0;
  double ls_residual_min_mm = 0.0, ls_residual_max_mm = 0.0;
  MinimumZone minimum_zone;
  // Angle between the MZ and LS normals, rad (≈ flatness / extent for a real surface patch).
  double zone_tilt_rad = 0.0;
  std::size_t points_given = 0, points_used = 0, points_removed = 0;
  FlatnessOutlierRule outlier_rule = FlatnessOutlierRule::kNone;
  double outlier_k = 0.0;
  int outlier_iterations = 0;          // rounds run (0 with no removal)
  double outlier_sigma_mm = 0.0;       // σ of the last round (RMS of the kept residuals)
  std::vector<std::size_t> removed_points;  // indices, ascending
  FlatnessMonteCarlo uncertainty;
  // Poorly defined normal, exactly coplanar points, zone tilt > 1°, uncertainty not evaluated,
  // outlier removal not settled.
  std::vector<std::string> warnings;
  FlatnessOptions options;  // the options that produced it
};

// Flatness of `points` (mm) with per-point covariances (mm², any frame that is the points';
// empty is allowed with monte_carlo_trials = 0 or skip_uncertainty_without_covariance).
[[nodiscard]] FlatnessResult evaluate_flatness(const std::vector<Eigen::Vector3d>& points,
                                               const std::vector<Eigen::Matrix3d>& covariances,
                                               const FlatnessOptions& options = {});
// Same, from a cloud: its xyz and covariance_mm2 (cxx..czz of the PLY).
[[nodiscard]] FlatnessResult evaluate_flatness(const PointCloud& cloud,
                                               const FlatnessOptions& options = {});

// The minimum zone alone (no outlier removal, no uncertainty). Same input checks.
[[nodiscard]] MinimumZone minimum_zone(const std::vector<Eigen::Vector3d>& points);

// --- lower level, exposed for the tests and the benchmark ---------------------------------

// The functions below check only what they need (count, coplanarity; cgal_width_3 also
// finiteness), not the coordinate bounds of evaluate_flatness.
//
// Extreme points (convex hull vertices) by CGAL::extreme_points_3 with exact predicates, as
// indices into `points` (the first of duplicates, +0.0 and −0.0 being equal). Requires ≥ 4
// points not all coplanar (NumericalError otherwise).
[[nodiscard]] std::vector<std::size_t> convex_hull_vertices(
    const std::vector<Eigen::Vector3d>& points);
// Exact test (CGAL orientation predicate) that all points lie on one plane; true for fewer
// than 4 points and for collinear or coincident points.
[[nodiscard]] bool all_points_coplanar(const std::vector<Eigen::Vector3d>& points);

// CGAL::Width_3 with CGAL::Homogeneous<Exact_integer> on the exact values of the doubles: its
// own hull in big-integer arithmetic + exact antipodal enumeration, 0.3–0.45 ms per hull vertex
// (bench/README.md: 2.1 s on all 1e5 points of a scan, 0.07 s on their 239 hull vertices).
// Width as double (from the exact squared width), the unit normal of its planes (sign
// arbitrary) and the indices of the points exactly on each plane. Needs ≥ 4 non-coplanar points
// (NumericalError otherwise).
struct ExactWidth {
  double width_mm = 0.0;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  std::array<std::vector<std::size_t>, 2> on_plane;
};
[[nodiscard]] ExactWidth cgal_width_3(const std::vector<Eigen::Vector3d>& points);

[[nodiscard]] Json to_json(const FlatnessOptions& options);
// {"schema": "tracemet.flatness/1", "status", "points", "outliers", "least_squares",
//  "minimum_zone", "uncertainty", "warnings", "options"}; see docs/formats.md.
[[nodiscard]] Json to_json(const FlatnessResult& result);

}  // namespace tracemet
