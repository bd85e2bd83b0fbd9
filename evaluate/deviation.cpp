#include "evaluate/deviation.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace tracemet {

using Eigen::Vector3d;

void DeviationOptions::validate() const {
  const std::string c = "deviation options";
  if (tolerance) {
    require(std::isfinite(tolerance->lower) && std::isfinite(tolerance->upper) &&
                tolerance->lower < tolerance->upper,
            c, "tolerance must be finite with lower < upper");
  }
  require(coverage_factor > 0.0 && std::isfinite(coverage_factor), c,
          "coverage_factor must be finite and > 0");
  require(max_distance_mm > 0.0, c, "max_distance_mm must be > 0");
  require(histogram_bins >= 1 && histogram_bins <= 10000, c,
          "histogram_bins must be in [1, 10000]");
  require(std::isfinite(histogram_range_mm), c, "histogram_range_mm must be finite");
}

namespace {

// Quantile with linear interpolation between order statistics (Hyndman & Fan type 7, the
// default of R and NumPy) of a sorted vector.
double quantile(const std::vector<double>& sorted, double p) {
  const double h = (static_cast<double>(sorted.size()) - 1.0) * p;
  const auto lo = static_cast<std::size_t>(std::floor(h));
  const std::size_t hi = std::min(lo + 1, sorted.size() - 1);
  return sorted[lo] + (h - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
}

DeviationStatistics statistics_of(const std::vector<double>& d, const std::vector<double>& u,
                                  const std::vector<std::size_t>& members,
                                  const DeviationOptions& o) {
  DeviationStatistics s;
  s.points = members.size();
  if (members.empty()) return s;
  std::vector<double> sorted;
  sorted.reserve(members.size());
  double sum = 0.0, sum2 = 0.0;
  std::size_t inside = 0;
  s.index_min = s.index_max = members.front();
  for (std::size_t i : members) {
    sorted.push_back(d[i]);
    sum += d[i];
    sum2 += d[i] * d[i];
    if (d[i] < d[s.index_min]) s.index_min = i;
    if (d[i] > d[s.index_max]) s.index_max = i;
    if (o.tolerance && d[i] >= o.tolerance->lower && d[i] <= o.tolerance->upper) ++inside;
  }
  const double n = static_cast<double>(members.size());
  s.mean_mm = sum / n;
  double ss = 0.0;
  for (std::size_t i : members) ss += (d[i] - s.mean_mm) * (d[i] - s.mean_mm);
  s.std_mm = members.size() > 1 ? std::sqrt(ss / (n - 1.0)) : 0.0;
  s.rms_mm = std::sqrt(sum2 / n);
  std::sort(sorted.begin(), sorted.end());
  s.min_mm = sorted.front();
  s.max_mm = sorted.back();
  s.p5_mm = quantile(sorted, 0.05);
  s.p50_mm = quantile(sorted, 0.50);
  s.p95_mm = quantile(sorted, 0.95);
  for (double& v : sorted) v = std::abs(v);
  std::sort(sorted.begin(), sorted.end());
  s.median_abs_mm = quantile(sorted, 0.5);
  s.u_min_mm = u[s.index_min];
  s.u_max_mm = u[s.index_max];
  if (o.tolerance) {
    s.fraction_within_tolerance = static_cast<double>(inside) / n;
    s.min_decision = decide_conformance(s.min_mm, o.coverage_factor * s.u_min_mm, *o.tolerance,
                                        o.decision_rule);
    s.max_decision = decide_conformance(s.max_mm, o.coverage_factor * s.u_max_mm, *o.tolerance,
                                        o.decision_rule);
    s.verdict = combine_verdicts(s.min_decision->verdict, s.max_decision->verdict);
  }
  return s;
}

}  // namespace

DeviationResult analyse_deviations(const std::vector<Vector3d>& points_in_cad,
                                   const std::vector<Eigen::Matrix3d>& covariances_in_cad,
                                   const MeshDistance& cad,
                                   const Eigen::Matrix<double, 6, 6>& pose_covariance,
                                   const Vector3d& pose_centre_mm, const CadRegions* regions,
                                   const DeviationOptions& options) {
  options.validate();
  const std::size_t n = points_in_cad.size();
  if (!covariances_in_cad.empty() && covariances_in_cad.size() != n)
    throw InputError("deviation: " + std::to_string(covariances_in_cad.size()) +
                     " covariances for " + std::to_string(n) + " points");
  if (regions) {
    if (regions->face_region.size() != cad.mesh().faces.size())
      throw InputError("deviation: the region table has " +
                       std::to_string(regions->face_region.size()) + " faces, the mesh " +
                       std::to_string(cad.mesh().faces.size()));
    for (std::size_t f = 0; f < regions->face_region.size(); ++f) {
      const int r = regions->face_region[f];
      if (r < 0 || r >= static_cast<int>(regions->names.size()))
        throw InputError("deviation: face " + std::to_string(f) + " has region " +
                         std::to_string(r) + " of " + std::to_string(regions->names.size()));
    }
  }
  if (!pose_covariance.allFinite())
    throw InputError("deviation: the pose covariance is not finite (the alignment left a "
                     "direction undetermined); deviations would have no uncertainty");
  DeviationResult out;
  out.options = options;
  out.deviation_mm.assign(n, std::numeric_limits<double>::quiet_NaN());
  out.u_deviation_mm.assign(n, std::numeric_limits<double>::quiet_NaN());
  out.region.assign(n, -1);
  std::vector<std::size_t> matched;
  std::vector<std::vector<std::size_t>> by_region(regions ? regions->names.size() : 0);
  for (std::size_t i = 0; i < n; ++i) {
    const Vector3d& q = points_in_cad[i];
    const SurfacePoint s = cad.closest(q);
    if (!(s.distance_mm <= options.max_distance_mm)) {  // also NaN points
      ++out.unmatched;
      continue;
    }
    const Vector3d& nrm = s.normal;
    out.deviation_mm[i] = s.signed_distance_mm;
    Eigen::Matrix<double, 6, 1> g;
    g.head<3>() = (q - pose_centre_mm).cross(nrm);
    g.tail<3>() = nrm;
    double var = g.dot(pose_covariance * g);
    if (!covariances_in_cad.empty()) var += nrm.dot(covariances_in_cad[i] * nrm);
    out.u_deviation_mm[i] = std::sqrt(std::max(var, 0.0));
    matched.push_back(i);
    if (regions) {
      out.region[i] = regions->face_region[s.face];
      by_region[out.region[i]].push_back(i);
    }
  }
  if (matched.empty())
    throw NumericalError("deviation: none of the " + std::to_string(n) +
                         " points is within max_distance_mm of the CAD surface");
  if (out.unmatched > 0)
    out.warnings.push_back(std::to_string(out.unmatched) + " of " + std::to_string(n) +
                           " points are farther than max_distance_mm from the CAD surface (or "
                           "not finite) and are not in the statistics");
  if (covariances_in_cad.empty())
    out.warnings.push_back("the cloud has no per-point covariance: the deviation uncertainties "
                           "hold only the alignment term");
  out.overall = statistics_of(out.deviation_mm, out.u_deviation_mm, matched, options);
  if (regions) {
    for (std::size_t r = 0; r < by_region.size(); ++r) {
      RegionDeviation region;
      region.name = regions->names[r];
      region.points = by_region[r].size();
      if (by_region[r].empty()) {
        region.no_statistics_reason =
            "no matched scan point has its closest CAD surface point in this region (not "
            "scanned, or farther than max_distance_mm)";
        out.warnings.push_back("region '" + region.name + "': " + region.no_statistics_reason +
                               ": it has no deviation statistics");
      } else {
        region.statistics =
            statistics_of(out.deviation_mm, out.u_deviation_mm, by_region[r], options);
      }
      out.regions.push_back(region);
    }
  }
  // Histogram.
  double range = options.histogram_range_mm;
  if (range <= 0.0) {
    std::vector<double> sorted;
    for (std::size_t i : matched) sorted.push_back(out.deviation_mm[i]);
    std::sort(sorted.begin(), sorted.end());
    range = std::max(std::abs(quantile(sorted, 0.005)), std::abs(quantile(sorted, 0.995)));
    if (!(range > 0.0)) range = 1e-6;
  }
  DeviationHistogram& h = out.histogram;
  h.lower_mm = -range;
  h.upper_mm = range;
  h.counts.assign(static_cast<std::size_t>(options.histogram_bins), 0);
  const double bin = 2.0 * range / options.histogram_bins;
  for (std::size_t i : matched) {
    const double d = out.deviation_mm[i];
    if (d < h.lower_mm) {
      ++h.below;
    } else if (d >= h.upper_mm) {
      ++h.above;
    } else {
      const auto k = std::min(static_cast<std::size_t>((d - h.lower_mm) / bin),
                              h.counts.size() - 1);
      ++h.counts[k];
    }
  }
  return out;
}

Json to_json(const DeviationStatistics& s) {
  Json j = {{"points", s.points},
            {"mean_mm", s.mean_mm},
            {"std_mm", s.std_mm},
            {"rms_mm", s.rms_mm},
            {"min_mm", s.min_mm},
            {"max_mm", s.max_mm},
            {"p5_mm", s.p5_mm},
            {"p50_mm", s.p50_mm},
            {"p95_mm", s.p95_mm},
            {"median_abs_mm", s.median_abs_mm},
            {"u_min_mm", s.u_min_mm},
            {"u_max_mm", s.u_max_mm},
            {"index_min", s.index_min},
            {"index_max", s.index_max}};
  j["fraction_within_tolerance"] =
      s.fraction_within_tolerance >= 0.0 ? Json(s.fraction_within_tolerance) : Json(nullptr);
  j["min_decision"] = s.min_decision ? to_json(*s.min_decision) : Json(nullptr);
  j["max_decision"] = s.max_decision ? to_json(*s.max_decision) : Json(nullptr);
  j["verdict"] = s.verdict ? Json(to_string(*s.verdict)) : Json(nullptr);
  return j;
}

Json to_json(const DeviationResult& r) {
  Json regions = Json::array();
  for (const RegionDeviation& g : r.regions)
    regions.push_back(
        {{"name", g.name},
         {"points", g.points},
         {"statistics", g.statistics ? to_json(*g.statistics) : Json(nullptr)},
         {"no_statistics_reason",
          g.statistics ? Json(nullptr) : Json(g.no_statistics_reason)}});
  const DeviationOptions& o = r.options;
  Json tolerance = nullptr;
  if (o.tolerance) tolerance = {{"lower_mm", o.tolerance->lower}, {"upper_mm", o.tolerance->upper}};
  return {{"overall", to_json(r.overall)},
          {"regions", regions},
          {"unmatched_points", r.unmatched},
          {"histogram",
           {{"lower_mm", r.histogram.lower_mm},
            {"upper_mm", r.histogram.upper_mm},
            {"counts", r.histogram.counts},
            {"below", r.histogram.below},
            {"above", r.histogram.above}}},
          {"options",
           {{"tolerance", tolerance},
            {"decision_rule", to_string(o.decision_rule)},
            {"coverage_factor", o.coverage_factor},
            {"max_distance_mm",
             std::isfinite(o.max_distance_mm) ? Json(o.max_distance_mm) : Json(nullptr)},
            {"histogram_bins", o.histogram_bins}}},
          {"sign_convention", "positive outside the material (along the outward CAD normal)"},
          {"warnings", r.warnings}};
}

}  // namespace tracemet
