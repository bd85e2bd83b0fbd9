#include "evaluate/step_height.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/random.h"

namespace tracemet {

void StepHeightOptions::validate() const {
  const std::string w = "step height options";
  require(level_bin_mm > 0, w, "level_bin_mm must be > 0");
  require(min_level_gap_mm >= level_bin_mm, w, "min_level_gap_mm must be >= level_bin_mm");
  require(min_level_fraction > 0 && min_level_fraction < 0.5, w,
          "min_level_fraction must be in (0, 0.5)");
  require(edge_margin_mm >= 0, w, "edge_margin_mm must be >= 0");
  require(outlier_k >= 2, w, "outlier_k must be >= 2");
  require(ransac_iterations > 0, w, "ransac_iterations must be > 0");
  require(ransac_threshold_mm > 0, w, "ransac_threshold_mm must be > 0");
}

namespace {

// Largest plane by RANSAC (the most populated level), refined by least squares on inliers.
Plane reference_plane(const std::vector<Eigen::Vector3d>& pts, const StepHeightOptions& o) {
  Rng rng(o.seed);
  std::size_t best_count = 0;
  Plane best;
  const std::size_t n = pts.size();
  for (int it = 0; it < o.ransac_iterations; ++it) {
    const auto& a = pts[rng.next_u64() % n];
    const auto& b = pts[rng.next_u64() % n];
    const auto& c = pts[rng.next_u64() % n];
    Eigen::Vector3d normal = (b - a).cross(c - a);
    if (normal.norm() < 1e-12) continue;
    normal.normalize();
    const double d = -normal.dot(a);
    std::size_t count = 0;
    for (const auto& p : pts) count += std::abs(normal.dot(p) + d) < o.ransac_threshold_mm;
    if (count > best_count) {
      best_count = count;
      best.normal = normal;
      best.d = d;
    }
  }
  if (best_count < 3) throw NumericalError("step heights: no reference plane found");
  std::vector<Eigen::Vector3d> inliers;
  for (const auto& p : pts)
    if (std::abs(best.signed_distance(p)) < o.ransac_threshold_mm) inliers.push_back(p);
  return fit_plane(inliers, best.normal).plane;
}

// Plane fit that drops points beyond k·rms until stable.
PlaneFit robust_fit(std::vector<Eigen::Vector3d> pts, const Eigen::Vector3d& up, double k) {
  PlaneFit fit = fit_plane(pts, up);
  for (int iter = 0; iter < 10; ++iter) {
    std::vector<Eigen::Vector3d> kept;
    for (const auto& p : pts)
      if (std::abs(fit.plane.signed_distance(p)) <= k * fit.rms_mm) kept.push_back(p);
    if (kept.size() == pts.size() || kept.size() < 3) break;
    pts.swap(kept);
    fit = fit_plane(pts, up);
  }
  return fit;
}

}  // namespace

std::pair<double, double> level_extent_along(const std::vector<Eigen::Vector3d>& points,
                                             const std::vector<std::size_t>& indices,
                                             const Eigen::Vector3d& axis) {
  if (indices.empty()) throw NumericalError("step levels: a level without points has no extent");
  // Extent along the axis from the 0.5 % and 99.5 % quantiles, so that a few stray points
  // (edge artefacts binned into this level) do not move the trimmed interior.
  std::vector<double> s_along(indices.size());
  for (std::size_t i = 0; i < indices.size(); ++i) s_along[i] = axis.dot(points[indices[i]]);
  std::sort(s_along.begin(), s_along.end());
  return {s_along[static_cast<std::size_t>(0.005 * (s_along.size() - 1))],
          s_along[static_cast<std::size_t>(0.995 * (s_along.size() - 1))]};
}

StepLevelSegmentation segment_step_levels(const std::vector<Eigen::Vector3d>& points,
                                          const StepHeightOptions& options) {
  options.validate();
  if (points.size() < 100)
    throw NumericalError("step heights: only " + std::to_string(points.size()) +
                         " points, need at least 100");
  StepLevelSegmentation seg;
  Plane ref = reference_plane(points, options);
  // Orient "up" so that most points lie above the reference (a staircase rises from its base
  // or falls from its top; either way the heights are differences).
  std::vector<double> h(points.size());
  double mean_h = 0;
  for (std::size_t i = 0; i < points.size(); ++i) mean_h += (h[i] = ref.signed_distance(points[i]));
  if (mean_h < 0) {
    ref.normal = -ref.normal;
    ref.d = -ref.d;
    for (double& x : h) x = -x;
  }
  seg.up = ref.normal;

  // Histogram of heights; levels are runs of populated bins separated by gaps.
  const double lo = *std::min_element(h.begin(), h.end());
  const double hi = *std::max_element(h.begin(), h.end());
  const double bin_count = std::ceil((hi - lo) / options.level_bin_mm) + 1;
  if (!(bin_count <= 10'000'000))
    throw NumericalError("step heights: the height range " + std::to_string(hi - lo) +
                         " mm is too large to bin (far outliers in the cloud?)");
  const int bins = static_cast<int>(bin_count);
  std::vector<std::size_t> hist(bins, 0);
  for (double x : h) ++hist[static_cast<int>((x - lo) / options.level_bin_mm)];
  const std::size_t min_count =
      static_cast<std::size_t>(options.min_level_fraction * static_cast<double>(points.size()));
  // A bin is "populated" if it holds a noticeable share; bins in the gaps hold stray points
  // from edges and risers only.
  const std::size_t populated = std::max<std::size_t>(3, min_count / 20);
  const int gap_bins = static_cast<int>(std::ceil(options.min_level_gap_mm / options.level_bin_mm));
  struct Range { int first, last; std::size_t count; };
  std::vector<Range> ranges;
  int empty_run = gap_bins;
  for (int b = 0; b < bins; ++b) {
    if (hist[b] >= populated) {
      if (empty_run >= gap_bins || ranges.empty()) ranges.push_back({b, b, 0});
      ranges.back().last = b;
      ranges.back().count += hist[b];
      empty_run = 0;
    } else {
      ++empty_run;
    }
  }
  std::vector<Range> levels_found;
  for (const auto& r : ranges)
    if (r.count >= min_count) levels_found.push_back(r);
  if (levels_found.size() < 2)
    throw NumericalError("step heights: found " + std::to_string(levels_found.size()) +
                         " level(s), need at least 2 (is this a step artefact?)");

  // Points of each level, then the step axis from the level centroids.
  seg.level_points.resize(levels_found.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const int b = static_cast<int>((h[i] - lo) / options.level_bin_mm);
    for (std::size_t k = 0; k < levels_found.size(); ++k)
      if (b >= levels_found[k].first - 1 && b <= levels_found[k].last + 1) {
        seg.level_points[k].push_back(i);
        break;
      }
  }
  std::vector<Eigen::Vector3d> centroids;
  for (const auto& lp : seg.level_points) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const std::size_t i : lp) c += points[i];
    centroids.push_back(c / static_cast<double>(lp.size()));
  }
  // The step axis (in-plane direction across the edges) by Fisher's discriminant of the
  // levels: the within-level scatter is large along the edges and small across them, so
  // S_w⁻¹·Σ(μ_{k+1} − μ_k) points across the edges even when the levels were scanned at an
  // angle (their centroids then drift along the edges, and the centroid line is not the axis).
  const Eigen::Vector3d e1 = ref.normal.unitOrthogonal();
  const Eigen::Vector3d e2 = ref.normal.cross(e1);
  Eigen::Matrix2d within = Eigen::Matrix2d::Zero();
  Eigen::Vector2d mean_step = Eigen::Vector2d::Zero();
  for (std::size_t k = 0; k < seg.level_points.size(); ++k) {
    const Eigen::Vector2d c(e1.dot(centroids[k]), e2.dot(centroids[k]));
    for (const std::size_t i : seg.level_points[k]) {
      const Eigen::Vector2d q = Eigen::Vector2d(e1.dot(points[i]), e2.dot(points[i])) - c;
      within += q * q.transpose();
    }
    if (k + 1 < seg.level_points.size())
      mean_step += Eigen::Vector2d(e1.dot(centroids[k + 1] - centroids[k]),
                                   e2.dot(centroids[k + 1] - centroids[k]));
  }
  Eigen::Vector2d w = within.ldlt().solve(mean_step);
  if (!w.allFinite() || w.norm() < 1e-300) w = mean_step;
  Eigen::Vector3d axis = w.x() * e1 + w.y() * e2;
  if (axis.norm() < 1e-12) axis = e1;
  axis.normalize();
  seg.axis = axis;
  seg.reference = ref;
  return seg;
}

StepHeightSummary measure_step_heights(const std::vector<Eigen::Vector3d>& points,
                                       const StepHeightOptions& options) {
  const StepLevelSegmentation seg = segment_step_levels(points, options);
  StepHeightSummary summary;
  summary.up = seg.up;
  const Plane& ref = seg.reference;
  const Eigen::Vector3d& axis = seg.axis;

  for (std::size_t k = 0; k < seg.level_points.size(); ++k) {
    const auto& lp = seg.level_points[k];
    const auto [smin, smax] = level_extent_along(points, lp, axis);
    std::vector<Eigen::Vector3d> inner;
    for (const std::size_t i : lp) {
      const Eigen::Vector3d& p = points[i];
      const double s = axis.dot(p);
      if (s > smin + options.edge_margin_mm && s < smax - options.edge_margin_mm) inner.push_back(p);
    }
    if (inner.size() < 10)
      throw NumericalError("step heights: level " + std::to_string(k) + " has only " +
                           std::to_string(inner.size()) + " points away from its edges");
    const PlaneFit fit = robust_fit(inner, ref.normal, options.outlier_k);
    StepLevel level;
    level.plane = fit.plane;
    level.centroid = fit.centroid;
    level.height_mm = ref.signed_distance(fit.centroid);
    level.rms_mm = fit.rms_mm;
    level.points_used = fit.count;
    summary.levels.push_back(level);
  }
  for (std::size_t k = 0; k + 1 < summary.levels.size(); ++k) {
    const StepLevel& a = summary.levels[k];
    const StepLevel& b = summary.levels[k + 1];
    StepJump jump;
    jump.lower = static_cast<int>(k);
    jump.upper = static_cast<int>(k + 1);
    // Symmetric: upper centroid above the lower plane, and lower centroid below the upper
    // plane; averaging cancels the first-order effect of a small tilt between the two tops.
    jump.height_mm = 0.5 * (a.plane.signed_distance(b.centroid) - b.plane.signed_distance(a.centroid));
    jump.u_statistical_mm = std::sqrt(a.rms_mm * a.rms_mm / static_cast<double>(a.points_used) +
                                      b.rms_mm * b.rms_mm / static_cast<double>(b.points_used));
    summary.jumps.push_back(jump);
  }
  summary.status = "ok";
  return summary;
}

Json to_json(const StepHeightSummary& s) {
  Json levels = Json::array(), jumps = Json::array();
  for (const auto& l : s.levels)
    levels.push_back({{"height_mm", l.height_mm}, {"rms_mm", l.rms_mm},
                      {"points_used", l.points_used}, {"centroid_mm", to_json(l.centroid)}});
  for (const auto& j : s.jumps)
    jumps.push_back({{"lower", j.lower}, {"upper", j.upper}, {"height_mm", j.height_mm},
                     {"u_statistical_mm", j.u_statistical_mm}});
  return {{"status", s.status}, {"up", to_json(s.up)}, {"levels", levels}, {"jumps", jumps}};
}

}  // namespace tracemet
