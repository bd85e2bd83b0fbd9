#include "evaluate/flatness.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/error.h"
#include "core/random.h"
#include "evaluate/flatness_internal.h"
#include "uncertainty/sampling.h"

namespace tracemet {

namespace {

using Points = std::vector<Eigen::Vector3d>;

// A covariance eigenvalue below −kPsdTolerance·λ_max is an error; above it is clamped to 0
// (the PLY stores covariances as float).
constexpr double kPsdTolerance = 1e-6;
// A zone normal further than this from the LS normal means the points are not a flat patch.
constexpr double kZoneTiltWarningRad = 1.0 * M_PI / 180.0;

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

void check_points(const Points& points) {
  if (points.size() < kMinFlatnessPoints)
    throw InputError("flatness: fewer than " + std::to_string(kMinFlatnessPoints) +
                     " points (got " + std::to_string(points.size()) + ")");
  static const char* axis[3] = {"x", "y", "z"};
  for (std::size_t i = 0; i < points.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      const double x = points[i][k];
      const std::string where = "flatness: point " + std::to_string(i) + " has ";
      if (!std::isfinite(x))
        throw InputError(where + "a non-finite " + axis[k] + " coordinate (" + fmt(x) + ")");
      if (std::abs(x) > kMaxFlatnessCoordinateMm)
        throw InputError(where + axis[k] + " = " + fmt(x) + " mm, beyond ±" +
                         fmt(kMaxFlatnessCoordinateMm) + " mm (coordinates are in mm)");
      if (x != 0.0 && std::abs(x) < kMinNonzeroFlatnessCoordinateMm)
        throw InputError(where + axis[k] + " = " + fmt(x) + " mm: nonzero magnitudes below " +
                         fmt(kMinNonzeroFlatnessCoordinateMm) +
                         " mm are rejected (they make the exact arithmetic's integers over a "
                         "thousand bits long); set it to 0");
    }
}

// ---- least-squares plane -----------------------------------------------------------------

// InputError "flatness: <what>"; after the outlier removal (outlier_k given) NumericalError:
// the input was valid, the removal made it degenerate.
[[noreturn]] void throw_not_a_plane(const std::string& what, const double* outlier_k) {
  if (outlier_k)
    throw NumericalError("flatness: after the outlier removal (k = " + fmt(*outlier_k) +
                         "): " + what + "; increase outlier_k");
  throw InputError("flatness: " + what);
}

// LS plane of points[idx] (fit_plane), or InputError (NumericalError after the outlier
// removal, outlier_k given) when the points do not define one: coincident, or (nearly)
// collinear in the sense of kMinInPlaneExtentRatio.
PlaneFit fit_ls(const Points& points, const std::vector<std::size_t>& idx,
                const double* outlier_k) {
  PlaneFit f;
  try {
    f = fit_plane(points, idx);
  } catch (const NumericalError&) {
    // fit_plane's own limit (in-plane extent ratio <= 1e-6), below ours.
    const bool coincide = std::all_of(idx.begin(), idx.end(),
                                      [&](std::size_t i) { return points[i] == points[idx[0]]; });
    throw_not_a_plane(coincide ? "all " + std::to_string(idx.size()) + " points coincide"
                               : "points are (nearly) collinear: in-plane extent below 1e-6 of "
                                 "the major extent; no plane is defined",
                      outlier_k);
  }
  const Eigen::Vector3d& s = f.scatter_singular_values;
  const double n = static_cast<double>(f.count);
  const double major = std::sqrt(s(0) / n), minor = std::sqrt(s(1) / n);
  if (minor < kMinInPlaneExtentRatio * major)
    throw_not_a_plane("points are (nearly) collinear: in-plane extent " + fmt(minor) +
                          " mm (RMS) of " + fmt(major) + " mm (ratio " + fmt(minor / major) +
                          " < " + fmt(kMinInPlaneExtentRatio) +
                          "): no plane is defined (a single profile is not a surface)",
                      outlier_k);
  return f;
}

// ---- minimum zone ---------------------------------------------------------------------------

// Minimum zone of `points` (the input doubles themselves: exact arithmetic needs no frame);
// `up` orients the normal (the LS normal). One exact coplanarity test, then the hull vertices
// and Width_3 on them without testing again.
MinimumZone minimum_zone_of(const Points& points, const Eigen::Vector3d& up) {
  MinimumZone z;
  if (all_points_coplanar(points)) {
    // Width exactly 0: the plane through three non-collinear points.
    const Eigen::Vector3d& a = points[0];
    std::size_t ib = 1;
    for (std::size_t i = 1; i < points.size(); ++i)
      if ((points[i] - a).squaredNorm() > (points[ib] - a).squaredNorm()) ib = i;
    std::size_t ic = 0;
    double best = -1;
    for (std::size_t i = 0; i < points.size(); ++i) {
      const double d = (points[ib] - a).cross(points[i] - a).squaredNorm();
      if (d > best) best = d, ic = i;
    }
    Eigen::Vector3d n = (points[ib] - a).cross(points[ic] - a).normalized();
    if (n.dot(up) < 0) n = -n;
    z.width_mm = 0.0;
    z.normal = n;
    z.lower_offset_mm = z.upper_offset_mm = n.dot(a);
    z.kind = "coplanar";
    z.critical_points = {0, ib, ic};
    return z;
  }
  // The width of a set is that of its hull vertices; Width_3's exact arithmetic is only
  // affordable on those.
  const std::vector<std::size_t> hull = flatness_internal::hull_vertices_not_coplanar(points);
  Points hv;
  hv.reserve(hull.size());
  for (std::size_t i : hull) hv.push_back(points[i]);
  const ExactWidth w = flatness_internal::width_not_coplanar(hv);
  const Eigen::Vector3d n = w.normal.dot(up) < 0 ? Eigen::Vector3d(-w.normal) : w.normal;
  const Eigen::Matrix<long double, 3, 1> nl = n.cast<long double>();
  long double lo = INFINITY, hi = -INFINITY;
  for (const auto& v : hv) {
    const long double s = nl.dot(v.cast<long double>());
    lo = std::min(lo, s);
    hi = std::max(hi, s);
  }
  z.width_mm = w.width_mm;
  z.normal = n;
  z.lower_offset_mm = static_cast<double>(lo);
  z.upper_offset_mm = static_cast<double>(hi);
  // Width_3 names its planes in no particular order: the one through the lower support first.
  int first = 0;
  if (!w.on_plane[0].empty() && !w.on_plane[1].empty() &&
      n.dot(hv[w.on_plane[0].front()]) > n.dot(hv[w.on_plane[1].front()]))
    first = 1;
  for (int k : {first, 1 - first})
    for (std::size_t i : w.on_plane[k]) z.critical_points.push_back(hull[i]);
  // Only extreme points are hull vertices, so 3 of them on one plane span a facet.
  z.kind = std::max(w.on_plane[0].size(), w.on_plane[1].size()) >= 3 ? "face-vertex" : "edge-edge";
  z.hull_vertices = hv.size();
  return z;
}

std::vector<std::size_t> iota(std::size_t n) {
  std::vector<std::size_t> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = i;
  return v;
}

// ---- Monte Carlo ----------------------------------------------------------------------------

// kLargestFraction: the indices of `used` kept after removing the ⌊fraction·n⌋ with the largest
// |residual| from `fit` (into *removed when given), and the refit of the kept ones.
std::vector<std::size_t> remove_largest_fraction(const Points& points,
                                                 const std::vector<std::size_t>& used,
                                                 const PlaneFit& fit, double fraction,
                                                 std::vector<std::size_t>* removed) {
  const std::size_t n = used.size();
  const std::size_t drop = largest_fraction_count(fraction, n);
  if (drop == 0) return used;
  if (n - drop < kMinFlatnessPoints)
    throw NumericalError("flatness: removing the largest " + fmt(100.0 * fraction) + " % (" +
                         std::to_string(drop) + " points) leaves " + std::to_string(n - drop) +
                         " of " + std::to_string(n) + " points (fewer than " +
                         std::to_string(kMinFlatnessPoints) + "); lower outlier_fraction");
  std::vector<std::pair<double, std::size_t>> r(n);
  for (std::size_t k = 0; k < n; ++k)
    r[k] = {std::abs(fit.plane.signed_distance(points[used[k]])), used[k]};
  return keep_all_but_largest(std::move(r), drop, removed);
}

struct TrialValues {
  double mz = 0.0, pv = 0.0, rms = 0.0;
};

}  // namespace

std::string to_string(FlatnessOutlierRule rule) {
  switch (rule) {
    case FlatnessOutlierRule::kSigma:
      return "k_sigma";
    case FlatnessOutlierRule::kLargestFraction:
      return "largest_fraction";
    case FlatnessOutlierRule::kNone:
      break;
  }
  return "none";
}

FlatnessOutlierRule parse_flatness_outlier_rule(const std::string& name,
                                                const std::string& where) {
  if (name == "none") return FlatnessOutlierRule::kNone;
  if (name == "k_sigma") return FlatnessOutlierRule::kSigma;
  if (name == "largest_fraction") return FlatnessOutlierRule::kLargestFraction;
  throw InputError(where + ": unknown outlier rule \"" + name +
                   "\" (known: none, k_sigma, largest_fraction)");
}

void FlatnessOptions::validate() const {
  const std::string w = "flatness options";
  require(std::isfinite(outlier_k) && outlier_k >= 2.0, w, "outlier_k must be >= 2");
  require(outlier_max_iterations >= 1, w, "outlier_max_iterations must be >= 1");
  require(std::isfinite(outlier_fraction) && outlier_fraction >= 0.0 && outlier_fraction < 0.5, w,
          "outlier_fraction must be in [0, 0.5)");
  require(coverage_probability > 0.0 && coverage_probability < 1.0, w,
          "coverage_probability must be in (0, 1)");
  require(monte_carlo_trials >= 0, w, "monte_carlo_trials must be >= 0");
  if (monte_carlo_trials > 0)
    require(monte_carlo_trials >= std::ceil(1.0 / (1.0 - coverage_probability) - 1e-9), w,
            "monte_carlo_trials must be 0 or >= 1/(1 - coverage_probability) (JCGM 101 7.2.2)");
  require(threads >= 0, w, "threads must be >= 0");
}

MinimumZone minimum_zone(const std::vector<Eigen::Vector3d>& points) {
  check_points(points);
  const PlaneFit f = fit_ls(points, iota(points.size()), nullptr);  // rejects collinear sets
  return minimum_zone_of(points, f.plane.normal);
}

FlatnessResult evaluate_flatness(const std::vector<Eigen::Vector3d>& points,
                                 const std::vector<Eigen::Matrix3d>& covariances,
                                 const FlatnessOptions& options) {
  options.validate();
  check_points(points);
  if (!covariances.empty() && covariances.size() != points.size())
    throw InputError("flatness: " + std::to_string(covariances.size()) + " covariances for " +
                     std::to_string(points.size()) + " points");
  const bool no_covariance = covariances.empty();
  if (options.monte_carlo_trials > 0 && no_covariance &&
      !options.skip_uncertainty_without_covariance)
    throw InputError(
        "flatness: the points have no per-point covariance (PLY properties cxx..czz), so the "
        "Monte Carlo uncertainty cannot be evaluated; set monte_carlo_trials = 0 to evaluate "
        "flatness without uncertainty");

  FlatnessResult r;
  r.options = options;
  r.points_given = points.size();
  r.outlier_rule = options.outlier_rule;
  r.outlier_k = options.outlier_rule == FlatnessOutlierRule::kSigma ? options.outlier_k : 0.0;

  // Outlier removal (iterated k·σ on the LS residuals) and the final LS fit.
  std::vector<std::size_t> used = iota(points.size());
  PlaneFit f = fit_ls(points, used, nullptr);
  if (options.outlier_rule == FlatnessOutlierRule::kSigma) {
    bool settled = false;
    for (int it = 0; it < options.outlier_max_iterations; ++it) {
      ++r.outlier_iterations;
      const double limit = options.outlier_k * f.rms_mm;
      r.outlier_sigma_mm = f.rms_mm;
      std::vector<std::size_t> keep;
      keep.reserve(used.size());
      for (std::size_t i : used) {
        if (std::abs(f.plane.signed_distance(points[i])) > limit)
          r.removed_points.push_back(i);
        else
          keep.push_back(i);
      }
      if (keep.size() == used.size()) {
        settled = true;
        break;
      }
      // Unreachable for outlier_k >= 2 (flatness.h); a guard.
      if (keep.size() < kMinFlatnessPoints)
        throw NumericalError("flatness: outlier removal (k = " + fmt(options.outlier_k) +
                             ") left " + std::to_string(keep.size()) + " of " +
                             std::to_string(points.size()) + " points (fewer than " +
                             std::to_string(kMinFlatnessPoints) + "); increase outlier_k");
      used.swap(keep);
      f = fit_ls(points, used, &options.outlier_k);
    }
    if (!settled) {
      r.outlier_sigma_mm = f.rms_mm;
      r.warnings.push_back("outlier removal still removing points after " +
                           std::to_string(options.outlier_max_iterations) +
                           " iterations (outlier_max_iterations)");
    }
    std::sort(r.removed_points.begin(), r.removed_points.end());
  } else if (options.outlier_rule == FlatnessOutlierRule::kLargestFraction) {
    r.outlier_iterations = 1;
    std::vector<std::size_t> keep =
        remove_largest_fraction(points, used, f, options.outlier_fraction, &r.removed_points);
    if (keep.size() != used.size()) {
      used.swap(keep);
      f = fit_ls(points, used, nullptr);
    }
    r.outlier_sigma_mm = f.rms_mm;
    std::sort(r.removed_points.begin(), r.removed_points.end());
  }
  r.points_used = used.size();
  r.points_removed = r.removed_points.size();

  r.ls_point = f.centroid;
  r.ls_plane = f.plane;
  r.ls_peak_to_valley_mm = f.residual_max_mm - f.residual_min_mm;
  r.ls_rms_mm = f.rms_mm;
  r.ls_residual_min_mm = f.residual_min_mm;
  r.ls_residual_max_mm = f.residual_max_mm;
  const Eigen::Vector3d& sv = f.scatter_singular_values;
  if (sv(2) > kPoorNormalEigenRatio * sv(1))
    r.warnings.push_back(
        "the least-squares normal is poorly defined: the RMS thickness of the points along it (" +
        fmt(std::sqrt(sv(2) / f.count)) + " mm) is " + fmt(std::sqrt(sv(2) / sv(1))) +
        " of their minor in-plane RMS extent (" + fmt(std::sqrt(sv(1) / f.count)) +
        " mm), above " + fmt(std::sqrt(kPoorNormalEigenRatio)) +
        ": the points are not one flat surface patch, so the flatness refers to an arbitrary "
        "direction");

  Points kept;
  kept.reserve(used.size());
  for (std::size_t i : used) kept.push_back(points[i]);
  r.minimum_zone = minimum_zone_of(kept, r.ls_plane.normal);
  for (std::size_t& c : r.minimum_zone.critical_points) c = used[c];
  if (r.minimum_zone.kind == "coplanar")
    r.warnings.push_back("all " + std::to_string(kept.size()) +
                         " points are exactly coplanar (minimum zone 0): measured points are "
                         "not; check that the cloud was not projected onto a plane, synthesised "
                         "or taken from a single laser plane");
  r.zone_tilt_rad =
      std::acos(std::min(1.0, std::abs(r.minimum_zone.normal.dot(r.ls_plane.normal))));
  if (r.zone_tilt_rad > kZoneTiltWarningRad)
    r.warnings.push_back("the minimum-zone normal is " + fmt(r.zone_tilt_rad * 180.0 / M_PI) +
                         " deg from the least-squares normal: the points do not look like one "
                         "flat surface patch");

  // Monte Carlo.
  FlatnessMonteCarlo& mc = r.uncertainty;
  mc.seed = options.seed;
  mc.coverage_probability = options.coverage_probability;
  if (options.monte_carlo_trials == 0 || no_covariance) {
    mc.trials = 0;
    mc.status = options.monte_carlo_trials == 0 ? "not evaluated: monte_carlo_trials = 0"
                                                : "not evaluated: cloud has no per-point covariance";
    r.warnings.push_back(
        "the uncertainty was not evaluated (" +
        std::string(options.monte_carlo_trials == 0
                        ? "monte_carlo_trials = 0"
                        : "the cloud has no per-point covariance, PLY properties cxx..czz, so "
                          "the Monte Carlo has nothing to sample") +
        "): the flatness values carry no uncertainty");
  } else {
    // The points each trial perturbs: the used ones, or with kLargestFraction all given points
    // (the removal is repeated per trial).
    const bool trim_per_trial = options.outlier_rule == FlatnessOutlierRule::kLargestFraction;
    const Points& sampled = trim_per_trial ? points : kept;
    std::vector<Eigen::Matrix3d> factor(sampled.size());
    for (std::size_t k = 0; k < sampled.size(); ++k) {
      const std::size_t i = trim_per_trial ? k : used[k];
      factor[k] = uncertainty::point_covariance_factor(
          covariances[i], "flatness: point " + std::to_string(i), kPsdTolerance);
    }
    const int m = options.monte_carlo_trials;
    const std::vector<std::size_t> all = iota(sampled.size());
    std::vector<TrialValues> trial(m);
    // Each trial has its own random stream and slot (range_monte_carlo.h).
    run_trials(m, options.threads, [&](int begin, int end) {
      Points q(sampled.size());
      for (int t = begin; t != end; ++t) {
        Rng rng(trial_seed(options.seed, t));
        for (std::size_t k = 0; k < sampled.size(); ++k) {
          const double z0 = rng.normal(), z1 = rng.normal(), z2 = rng.normal();
          q[k] = sampled[k] + factor[k] * Eigen::Vector3d(z0, z1, z2);
        }
        PlaneFit ft = fit_plane(q);
        const Points* zone_points = &q;
        Points q_kept;
        if (trim_per_trial) {
          const std::vector<std::size_t> keep =
              remove_largest_fraction(q, all, ft, options.outlier_fraction, nullptr);
          if (keep.size() != q.size()) {
            ft = fit_plane(q, keep);
            if (options.monte_carlo_minimum_zone) {
              q_kept.reserve(keep.size());
              for (std::size_t i : keep) q_kept.push_back(q[i]);
              zone_points = &q_kept;
            }
          }
        }
        trial[t].pv = ft.residual_max_mm - ft.residual_min_mm;
        trial[t].rms = ft.rms_mm;
        if (options.monte_carlo_minimum_zone)
          trial[t].mz = minimum_zone_of(*zone_points, ft.plane.normal).width_mm;
      }
    });
    std::vector<double> mz(m), pv(m), rms(m);
    for (int t = 0; t < m; ++t) mz[t] = trial[t].mz, pv[t] = trial[t].pv, rms[t] = trial[t].rms;
    const double p = options.coverage_probability;
    mc.minimum_zone_sampled = options.monte_carlo_minimum_zone;
    if (mc.minimum_zone_sampled) mc.minimum_zone = summarise_trials(r.minimum_zone.width_mm, std::move(mz), p);
    mc.ls_peak_to_valley = summarise_trials(r.ls_peak_to_valley_mm, std::move(pv), p);
    mc.ls_rms = summarise_trials(r.ls_rms_mm, std::move(rms), p);
    mc.trials = m;
    mc.evaluated = true;
    mc.status = "ok";
  }
  r.status = "ok";
  return r;
}

FlatnessResult evaluate_flatness(const PointCloud& cloud, const FlatnessOptions& options) {
  std::vector<Eigen::Matrix3d> cov;
  if (cloud.has_covariance()) {
    cov.reserve(cloud.size());
    for (const auto& c : cloud.covariance_mm2) cov.push_back(unpack_covariance(c));
  }
  return evaluate_flatness(cloud.xyz, cov, options);
}

Json to_json(const FlatnessOptions& o) {
  return {{"outlier_rule", to_string(o.outlier_rule)},
          {"outlier_k", o.outlier_k},
          {"outlier_max_iterations", o.outlier_max_iterations},
          {"outlier_fraction", o.outlier_fraction},
          {"monte_carlo_trials", o.monte_carlo_trials},
          {"monte_carlo_minimum_zone", o.monte_carlo_minimum_zone},
          {"skip_uncertainty_without_covariance", o.skip_uncertainty_without_covariance},
          {"coverage_probability", o.coverage_probability},
          {"seed", o.seed},
          {"threads", o.threads}};
}

namespace {
Json uncertainty_json(const FlatnessUncertainty& u) {
  return {{"value_mm", u.value_mm},
          {"value_um", u.value_mm * 1e3},
          {"mc_mean_mm", u.mc_mean_mm},
          {"u_mm", u.u_mm},
          {"u_um", u.u_mm * 1e3},
          {"expanded_uncertainty_k2_mm", u.expanded_mm},
          {"coverage_interval_mm", Json::array({u.interval_low_mm, u.interval_high_mm})},
          {"noise_bias_mm", u.noise_bias_mm},
          {"noise_bias_um", u.noise_bias_mm * 1e3}};
}
}  // namespace

Json to_json(const FlatnessResult& r) {
  const MinimumZone& z = r.minimum_zone;
  Json mz = {{"width_mm", z.width_mm},
             {"width_um", z.width_mm * 1e3},
             {"normal", to_json(z.normal)},
             {"lower_offset_mm", z.lower_offset_mm},
             {"upper_offset_mm", z.upper_offset_mm},
             {"kind", z.kind},
             {"critical_points", z.critical_points},
             {"tilt_from_least_squares_rad", r.zone_tilt_rad},
             {"hull_vertices", z.hull_vertices},
             {"method",
              "hull vertices of the input points (CGAL::extreme_points_3, exact predicates), "
              "then CGAL::Width_3 on them in exact integer arithmetic"}};
  Json ls = {{"normal", to_json(r.ls_plane.normal)},
             {"d_mm", r.ls_plane.d},
             {"point_mm", to_json(r.ls_point)},
             {"peak_to_valley_mm", r.ls_peak_to_valley_mm},
             {"peak_to_valley_um", r.ls_peak_to_valley_mm * 1e3},
             {"rms_mm", r.ls_rms_mm},
             {"rms_um", r.ls_rms_mm * 1e3},
             {"residual_min_mm", r.ls_residual_min_mm},
             {"residual_max_mm", r.ls_residual_max_mm}};
  Json outliers = {{"rule", to_string(r.outlier_rule)},
                   {"k", r.outlier_k},
                   {"fraction", r.outlier_rule == FlatnessOutlierRule::kLargestFraction
                                    ? r.options.outlier_fraction
                                    : 0.0},
                   {"iterations", r.outlier_iterations},
                   {"sigma_mm", r.outlier_sigma_mm},
                   {"removed", r.points_removed},
                   {"removed_indices", r.removed_points}};
  const FlatnessMonteCarlo& mc = r.uncertainty;
  Json unc = {{"evaluated", mc.evaluated},
              {"status", mc.status},
              {"method",
               "Monte Carlo (JCGM 101): independent normal deviates with each point's covariance "
               "(covariance_mm2), LS and minimum-zone flatness re-evaluated per trial (with the "
               "largest_fraction rule on all points, the removal repeated per trial); the noise "
               "bias E[F_MC] - F is reported, not subtracted"},
              {"trials", mc.trials},
              {"minimum_zone_sampled", mc.minimum_zone_sampled},
              {"seed", mc.seed},
              {"coverage_probability", mc.coverage_probability}};
  if (mc.evaluated) {
    if (mc.minimum_zone_sampled) unc["minimum_zone"] = uncertainty_json(mc.minimum_zone);
    unc["ls_peak_to_valley"] = uncertainty_json(mc.ls_peak_to_valley);
    unc["ls_rms"] = uncertainty_json(mc.ls_rms);
  }
  return {{"schema", kFlatnessSchema},
          {"software", std::string("tracemet ") + TRACEMET_VERSION},
          {"status", r.status},
          {"points",
           {{"given", r.points_given}, {"used", r.points_used}, {"removed", r.points_removed}}},
          {"outliers", outliers},
          {"least_squares", ls},
          {"minimum_zone", mz},
          {"uncertainty", unc},
          {"warnings", r.warnings},
          {"options", to_json(r.options)}};
}

}  // namespace tracemet
