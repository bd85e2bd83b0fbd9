#include "evaluate/parallel_planes.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace tracemet {

std::string to_string(RobustLoss loss) {
  switch (loss) {
    case RobustLoss::kNone: return "none";
    case RobustLoss::kHuber: return "huber";
    case RobustLoss::kTukey: return "tukey";
  }
  return "none";
}

RobustLoss parse_robust_loss(const std::string& name, const std::string& where) {
  for (RobustLoss l : {RobustLoss::kNone, RobustLoss::kHuber, RobustLoss::kTukey})
    if (to_string(l) == name) return l;
  throw InputError(where + ": unknown robust loss '" + name + "' (known: none, huber, tukey)");
}

void ParallelPlanesOptions::validate() const {
  const std::string w = "parallel planes options";
  require(std::isfinite(tuning_constant) && tuning_constant > 0, w, "tuning_constant must be > 0");
  require(max_iterations >= 1, w, "max_iterations must be >= 1");
  require(std::isfinite(convergence_mm) && convergence_mm > 0, w, "convergence_mm must be > 0");
  require(std::isfinite(min_scale_mm) && min_scale_mm > 0, w, "min_scale_mm must be > 0");
}

Eigen::Vector3d ParallelPlanesFit::height_gradient(int a, int b, int j, double w,
                                                   const Eigen::Vector3d& p) const {
  const Eigen::Vector3d q = tangent_inverse * (levels[a].centroid - levels[b].centroid);
  const double r = normal.dot(p) - levels[j].offset_mm;
  double direct = 0.0;
  if (j == a) direct += 1.0 / levels[a].weight_sum;
  if (j == b) direct -= 1.0 / levels[b].weight_sum;
  return w * (-r * q + (direct - q.dot(p - levels[j].centroid)) * normal);
}

ParallelPlanesFit fit_parallel_planes_weighted(const std::vector<Eigen::Vector3d>& points,
                                               const std::vector<std::vector<std::size_t>>& levels,
                                               const std::vector<std::vector<double>>& weights,
                                               const Eigen::Vector3d& normal_hint) {
  if (levels.empty()) throw NumericalError("parallel planes: no levels");
  if (weights.size() != levels.size())
    throw InputError("parallel planes: one weight vector per level is needed");
  ParallelPlanesFit fit;
  fit.levels.resize(levels.size());
  fit.weights = weights;
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (std::size_t j = 0; j < levels.size(); ++j) {
    const auto& idx = levels[j];
    const auto& w = weights[j];
    if (w.size() != idx.size())
      throw InputError("parallel planes: level " + std::to_string(j) + ": weight count mismatch");
    if (idx.size() < 3)
      throw NumericalError("parallel planes: level " + std::to_string(j) + " has " +
                           std::to_string(idx.size()) + " points, a plane needs at least 3");
    ParallelPlaneLevel& level = fit.levels[j];
    level.points = idx.size();
    // Centroid about the first point, for rounding.
    const Eigen::Vector3d origin = points[idx[0]];
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (std::size_t t = 0; t < idx.size(); ++t) {
      sum += w[t] * (points[idx[t]] - origin);
      level.weight_sum += w[t];
    }
    if (!(level.weight_sum > 0))
      throw NumericalError("parallel planes: level " + std::to_string(j) +
                           " has zero total weight (every point rejected)");
    level.centroid = origin + sum / level.weight_sum;
    for (std::size_t t = 0; t < idx.size(); ++t) {
      const Eigen::Vector3d d = points[idx[t]] - level.centroid;
      scatter += w[t] * d * d.transpose();
    }
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  const Eigen::Vector3d lambda = eig.eigenvalues();
  fit.eigenvalues = lambda;
  if (!(lambda(1) > 1e-12 * lambda(2)))
    throw NumericalError("parallel planes: the points are collinear, no plane orientation");
  if (!(lambda(1) > 4.0 * lambda(0)))
    throw NumericalError(
        "parallel planes: the common normal is not determined by the data (scatter eigenvalues " +
        std::to_string(lambda(0)) + ", " + std::to_string(lambda(1)) +
        " mm²: the patches are too narrow for their scatter)");
  fit.normal = eig.eigenvectors().col(0).normalized();
  if (fit.normal.dot(normal_hint) < 0) fit.normal = -fit.normal;
  fit.tangent_inverse.setZero();
  for (int e = 1; e < 3; ++e)
    fit.tangent_inverse += eig.eigenvectors().col(e) * eig.eigenvectors().col(e).transpose() /
                           (lambda(e) - lambda(0));
  for (std::size_t j = 0; j < levels.size(); ++j) {
    ParallelPlaneLevel& level = fit.levels[j];
    level.offset_mm = fit.normal.dot(level.centroid);
    double sum_sq = 0, lo = 0, hi = 0;
    for (std::size_t t = 0; t < levels[j].size(); ++t) {
      const double r = fit.normal.dot(points[levels[j][t]]) - level.offset_mm;
      sum_sq += r * r;
      lo = t == 0 ? r : std::min(lo, r);
      hi = t == 0 ? r : std::max(hi, r);
      level.down_weighted += weights[j][t] < 0.5;
      level.rejected += weights[j][t] == 0.0;
    }
    level.rms_mm = std::sqrt(sum_sq / static_cast<double>(levels[j].size()));
    level.pv_mm = hi - lo;
  }
  fit.converged = true;
  fit.termination = "closed form (fixed weights)";
  return fit;
}

namespace {

double median_of(std::vector<double>& v) {
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  double m = v[mid];
  if (v.size() % 2 == 0) m = 0.5 * (m + *std::max_element(v.begin(), v.begin() + mid));
  return m;
}

}  // namespace

ParallelPlanesFit fit_parallel_planes(const std::vector<Eigen::Vector3d>& points,
                                      const std::vector<std::vector<std::size_t>>& levels,
                                      const Eigen::Vector3d& normal_hint,
                                      const ParallelPlanesOptions& options) {
  options.validate();
  std::vector<std::vector<double>> weights(levels.size());
  for (std::size_t j = 0; j < levels.size(); ++j) weights[j].assign(levels[j].size(), 1.0);
  ParallelPlanesFit fit = fit_parallel_planes_weighted(points, levels, weights, normal_hint);
  if (options.loss == RobustLoss::kNone) {
    fit.termination = "least squares (no robust loss)";
    return fit;
  }
  std::vector<double> scales(levels.size(), 0.0);
  fit.converged = false;
  int iter = 0;
  for (iter = 1; iter <= options.max_iterations; ++iter) {
    for (std::size_t j = 0; j < levels.size(); ++j) {
      const auto& idx = levels[j];
      std::vector<double> r(idx.size());
      for (std::size_t t = 0; t < idx.size(); ++t)
        r[t] = fit.normal.dot(points[idx[t]]) - fit.levels[j].offset_mm;
      std::vector<double> tmp = r;
      const double med = median_of(tmp);
      for (double& x : tmp) x = std::abs(x - med);
      scales[j] = 1.4826 * median_of(tmp);
      const double c = options.tuning_constant * std::max(scales[j], options.min_scale_mm);
      for (std::size_t t = 0; t < idx.size(); ++t) {
        const double a = std::abs(r[t]);
        if (options.loss == RobustLoss::kTukey) {
          const double z = a / c;
          weights[j][t] = z < 1.0 ? (1 - z * z) * (1 - z * z) : 0.0;
        } else {
          weights[j][t] = a <= c ? 1.0 : c / a;
        }
      }
    }
    ParallelPlanesFit next = fit_parallel_planes_weighted(points, levels, weights, normal_hint);
    double change = (next.normal - fit.normal).norm();
    for (std::size_t j = 0; j < levels.size(); ++j)
      change = std::max(change, std::abs(next.levels[j].offset_mm - fit.levels[j].offset_mm));
    fit = std::move(next);
    if (change < options.convergence_mm) {
      fit.converged = true;
      break;
    }
  }
  fit.iterations = std::min(iter, options.max_iterations);
  for (std::size_t j = 0; j < levels.size(); ++j) fit.levels[j].robust_scale_mm = scales[j];
  fit.termination = fit.converged
                        ? "converged"
                        : "no convergence after max_iterations = " +
                              std::to_string(options.max_iterations);
  return fit;
}

Json to_json(const ParallelPlanesOptions& o) {
  return {{"loss", to_string(o.loss)},
          {"tuning_constant", o.tuning_constant},
          {"max_iterations", o.max_iterations},
          {"convergence_mm", o.convergence_mm},
          {"min_scale_mm", o.min_scale_mm}};
}

}  // namespace tracemet
