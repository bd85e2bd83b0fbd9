#include "evaluate/parallel_planes.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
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

HeightInfluence ParallelPlanesFit::height_influence(int a, int b, int j, std::size_t t,
                                                    const Eigen::Vector3d& p) const {
  const Eigen::Index nl = static_cast<Eigen::Index>(levels.size());
  Eigen::VectorXd l = Eigen::VectorXd::Zero(2 + nl);
  l.head<2>() = tangent_basis.transpose() * (levels[a].centroid - levels[b].centroid);
  l(2 + a) += 1.0;
  l(2 + b) -= 1.0;
  const Eigen::VectorXd beta = sensitivity_inverse * l;
  const Eigen::Vector3d d = p - levels[j].centroid;
  const Eigen::Vector2d beta_alpha = beta.head<2>();
  HeightInfluence out;
  out.normal_coefficient = beta(2 + j) - beta_alpha.dot(tangent_basis.transpose() * d);
  out.tangential = -weights[j][t] * normal.dot(d) * (tangent_basis * beta_alpha);
  return out;
}

Eigen::Vector3d ParallelPlanesFit::point_height_gradient(int a, int b, int j, std::size_t t,
                                                         const Eigen::Vector3d& p) const {
  const HeightInfluence f = height_influence(a, b, j, t, p);
  return slopes[j][t] * f.normal_coefficient * normal + f.tangential;
}

Eigen::Vector3d ParallelPlanesFit::random_height_gradient(int a, int b, int j, std::size_t t,
                                                          const Eigen::Vector3d& p,
                                                          double sigma_n_mm) const {
  const HeightInfluence f = height_influence(a, b, j, t, p);
  return random_weight(j, t, sigma_n_mm) * f.normal_coefficient * normal + f.tangential;
}

double ParallelPlanesFit::random_weight(int j, std::size_t t, double sigma_n_mm) const {
  const double threshold = levels[j].loss_threshold_mm;
  if (loss == RobustLoss::kNone || !(sigma_n_mm > 0)) return weights[j][t];
  // x = C/σ; M_k = E[z^k; |z| < x] for z ~ N(0, 1): M_0 = erf(x/√2), M_k = (k−1)M_{k−2} −
  // 2x^{k−1}φ(x) (k even).
  const double x = threshold / sigma_n_mm;
  const double phi = std::exp(-0.5 * x * x) / std::sqrt(2.0 * M_PI);
  double m[11];
  m[0] = std::erf(x / std::sqrt(2.0));
  for (int k = 2; k <= 10; k += 2) m[k] = (k - 1) * m[k - 2] - 2.0 * std::pow(x, k - 1) * phi;
  double e_psi2 = 0.0;  // E[ψ(σz)²]/σ²
  if (loss == RobustLoss::kHuber) {
    e_psi2 = m[2] + x * x * (1.0 - m[0]);
  } else {
    // z²(1 − z²/x²)⁴ = z² − 4z⁴/x² + 6z⁶/x⁴ − 4z⁸/x⁶ + z¹⁰/x⁸
    const double x2 = x * x;
    e_psi2 = m[2] - 4 * m[4] / x2 + 6 * m[6] / (x2 * x2) - 4 * m[8] / (x2 * x2 * x2) +
             m[10] / (x2 * x2 * x2 * x2);
  }
  return std::sqrt(std::max(e_psi2, 0.0));
}

namespace {

// H of the header for the fit's weights, slopes, centroids and normal; stores H⁻¹.
void set_sensitivity(ParallelPlanesFit& fit, const std::vector<Eigen::Vector3d>& points,
                     const std::vector<std::vector<std::size_t>>& levels) {
  const Eigen::Index nl = static_cast<Eigen::Index>(levels.size());
  Eigen::MatrixXd h = Eigen::MatrixXd::Zero(2 + nl, 2 + nl);
  double psi_r = 0.0;
  for (std::size_t j = 0; j < levels.size(); ++j) {
    const Eigen::Index dj = 2 + static_cast<Eigen::Index>(j);
    for (std::size_t t = 0; t < levels[j].size(); ++t) {
      const Eigen::Vector3d d = points[levels[j][t]] - fit.levels[j].centroid;
      const Eigen::Vector2d tc = fit.tangent_basis.transpose() * d;
      const double r = fit.normal.dot(d);
      const double slope = fit.slopes[j][t];
      h.topLeftCorner<2, 2>() += slope * tc * tc.transpose();
      h.block<2, 1>(0, dj) -= slope * tc;
      h(dj, dj) += slope;
      psi_r += fit.weights[j][t] * r * r;
    }
    h.block<1, 2>(dj, 0) = h.block<2, 1>(0, dj).transpose();
  }
  h.topLeftCorner<2, 2>() -= psi_r * Eigen::Matrix2d::Identity();
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(h);
  for (Eigen::Index j = 0; j < nl; ++j)
    if (!(h(2 + j, 2 + j) > 0) || !lu.isInvertible())
      throw NumericalError(
          "parallel planes: the sensitivity matrix of the fit is singular (level " +
          std::to_string(j) + ": Σψ' = " + std::to_string(h(2 + j, 2 + j)) +
          "; most points in the robust loss's descending part)");
  fit.sensitivity_inverse = lu.inverse();
}

}  // namespace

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
  fit.tangent_basis.col(0) = eig.eigenvectors().col(1);
  fit.tangent_basis.col(1) = eig.eigenvectors().col(2);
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
  fit.slopes = weights;  // fixed weights: ψ = w·r, ψ' = w
  fit.loss = RobustLoss::kNone;
  set_sensitivity(fit, points, levels);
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
  // ψ' of the loss at the final residuals and scales (the weights are the last iteration's, of
  // residuals within convergence_mm of these): the M-estimator's sensitivity.
  for (std::size_t j = 0; j < levels.size(); ++j) {
    fit.levels[j].robust_scale_mm = scales[j];
    const double c = options.tuning_constant * std::max(scales[j], options.min_scale_mm);
    fit.levels[j].loss_threshold_mm = c;
    for (std::size_t t = 0; t < levels[j].size(); ++t) {
      const double a = std::abs(fit.normal.dot(points[levels[j][t]]) - fit.levels[j].offset_mm);
      if (options.loss == RobustLoss::kTukey) {
        const double u = (a / c) * (a / c);
        fit.slopes[j][t] = u < 1.0 ? (1 - u) * (1 - 5 * u) : 0.0;
      } else {
        fit.slopes[j][t] = a <= c ? 1.0 : 0.0;
      }
    }
  }
  fit.loss = options.loss;
  set_sensitivity(fit, points, levels);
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
