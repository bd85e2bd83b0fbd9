#include "uncertainty/monte_carlo.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>
#include <sstream>

#include "core/error.h"
#include "uncertainty/groups.h"
#include "uncertainty/sampling.h"

namespace tracemet::uncertainty {

double numerical_tolerance(double u, int significant_digits) {
  require(significant_digits >= 1, "numerical_tolerance", "significant digits must be >= 1");
  require(std::isfinite(u) && u >= 0.0, "numerical_tolerance",
          "standard uncertainty must be finite and >= 0");
  if (u == 0.0) return 0.0;
  // u = c·10^l with c an n_dig-digit integer (JCGM 101 7.9.2).
  int l = static_cast<int>(std::floor(std::log10(u))) - significant_digits + 1;
  if (std::round(u / std::pow(10.0, l)) >= std::pow(10.0, significant_digits)) ++l;
  return 0.5 * std::pow(10.0, l);
}

namespace {

constexpr double kTwoPi = 6.283185307179586476925;

// Gamma(shape, 1) by Marsaglia and Tsang (2000), with the shape < 1 boost
// Gamma(a) = Gamma(a + 1)·U^(1/a).
double gamma_deviate(Rng& rng, double shape) {
  if (shape < 1.0)
    return gamma_deviate(rng, shape + 1.0) * std::pow(1.0 - rng.uniform(), 1.0 / shape);
  const double d = shape - 1.0 / 3.0, c = 1.0 / std::sqrt(9.0 * d);
  for (;;) {
    double z, v;
    do {
      z = rng.normal();
      v = 1.0 + c * z;
    } while (v <= 0.0);
    v = v * v * v;
    const double w = 1.0 - rng.uniform();  // (0, 1]
    if (w < 1.0 - 0.0331 * z * z * z * z) return d * v;
    if (std::log(w) < 0.5 * z * z + d * (1.0 - v + std::log(v))) return d * v;
  }
}

// √(ν/χ²_ν): the factor that turns a standard normal into a t_ν deviate.
double t_scale(Rng& rng, double dof) {
  const double chi2 = 2.0 * gamma_deviate(rng, 0.5 * dof);
  return std::sqrt(dof / chi2);
}

double draw_scalar(Rng& rng, const InputQuantity& q) {
  const double a = q.half_width();
  switch (q.distribution.kind) {
    case DistributionKind::kNormal:
      return q.estimate + q.standard_uncertainty * rng.normal();
    case DistributionKind::kRectangular:
      return q.estimate + a * (2.0 * rng.uniform() - 1.0);
    case DistributionKind::kTriangular:
      return q.estimate + a * (rng.uniform() + rng.uniform() - 1.0);
    case DistributionKind::kArcsine:
      return q.estimate + a * std::sin(kTwoPi * rng.uniform());
    case DistributionKind::kTrapezoidal: {
      const double b = q.distribution.trapezoid_beta;
      return q.estimate + a * ((1.0 + b) * rng.uniform() + (1.0 - b) * rng.uniform() - 1.0);
    }
    case DistributionKind::kStudentT: {
      const double z = rng.normal();
      return q.estimate + q.standard_uncertainty * z * t_scale(rng, q.dof);
    }
  }
  return q.estimate;
}

}  // namespace

InputSampler::InputSampler(const InputSet& inputs, const std::vector<std::string>& names,
                           const CovarianceTolerance& tolerance) {
  inputs.validate(tolerance);
  const Eigen::MatrixXd cov = inputs.covariance(names);  // also checks the names
  const Eigen::VectorXd mean = inputs.estimates(names);
  size_ = static_cast<int>(names.size());
  std::vector<std::string> blocks;
  for (const auto& n : names) blocks.push_back(inputs.block_of(n));
  for (const auto& members : correlated_groups(cov, &blocks)) {
    Group g;
    g.members = members;
    if (members.size() == 1) {
      g.scalar = inputs.quantity(names[members[0]]);
      groups_.push_back(g);
      continue;
    }
    const InputQuantity& first = inputs.quantity(names[members[0]]);
    bool all_normal = true, same_t_block = true;
    for (int i : members) {
      const InputQuantity& q = inputs.quantity(names[i]);
      all_normal = all_normal && q.distribution.kind == DistributionKind::kNormal;
      same_t_block = same_t_block && q.distribution.kind == DistributionKind::kStudentT &&
                     q.dof == first.dof && !blocks[i].empty() && blocks[i] == blocks[members[0]];
    }
    if (!all_normal && !same_t_block) {
      for (int i : members) {
        const InputQuantity& q = inputs.quantity(names[i]);
        if (q.distribution.kind != DistributionKind::kNormal)
          throw InputError("Monte Carlo: input '" + q.name + "' is " +
                           to_string(q.distribution.kind) + " and correlated with other inputs (" +
                           names[members[0] == i ? members[1] : members[0]] +
                           ", ...); JCGM 101 6.4.8 samples correlated inputs only as a joint "
                           "normal (or a joint Type A block as a multivariate t): make them "
                           "normal or uncorrelated");
      }
    }
    const auto k = static_cast<Eigen::Index>(members.size());
    g.mean.resize(k);
    Eigen::MatrixXd gc(k, k);
    for (Eigen::Index a = 0; a < k; ++a) {
      g.mean(a) = mean(members[a]);
      for (Eigen::Index b = 0; b < k; ++b) gc(a, b) = cov(members[a], members[b]);
    }
    // V = Q Λ Qᵀ, factor Q √Λ: valid for rank-deficient V (Cholesky is not).
    try {
      g.factor = covariance_factor(gc);
    } catch (const NumericalError&) {
      throw NumericalError("Monte Carlo: eigen-decomposition of the covariance of '" +
                           names[members[0]] + "' and its correlated inputs failed");
    }
    g.student_t = !all_normal;
    g.dof = g.student_t ? first.dof : kInfiniteDof;
    groups_.push_back(g);
  }
}

void InputSampler::draw(Rng& rng, double* x) const {
  for (const Group& g : groups_) {
    if (g.members.size() == 1) {
      x[g.members[0]] = draw_scalar(rng, g.scalar);
      continue;
    }
    const auto k = g.factor.rows();
    Eigen::VectorXd z(k);
    for (Eigen::Index i = 0; i < k; ++i) z(i) = rng.normal();
    const double s = g.student_t ? t_scale(rng, g.dof) : 1.0;
    const Eigen::VectorXd sample = g.mean + s * (g.factor * z);
    for (Eigen::Index i = 0; i < k; ++i) x[g.members[i]] = sample(i);
  }
}

void MonteCarloOptions::validate() const {
  require(coverage_probability > 0.0 && coverage_probability < 1.0,
          "MonteCarloOptions.coverage_probability", "must be in (0, 1)");
  require(significant_digits >= 1 && significant_digits <= 6,
          "MonteCarloOptions.significant_digits", "must be in [1, 6]");
  const double min_trials = 1.0 / (1.0 - coverage_probability);
  if (!adaptive)
    require(static_cast<double>(trials) >= min_trials, "MonteCarloOptions.trials",
            "must be >= 1/(1 - coverage_probability) (JCGM 101 7.2.2), here " +
                std::to_string(static_cast<long long>(std::ceil(min_trials))));
  require(max_trials >= 1 && max_trials <= 1000000000LL, "MonteCarloOptions.max_trials",
          "must be in [1, 1e9]");
}

double CoverageRegion::distance_squared(const Eigen::VectorXd& eta) const {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(covariance);
  const double lmax = std::max(eig.eigenvalues().maxCoeff(), 0.0);
  const Eigen::VectorXd p = eig.eigenvectors().transpose() * (eta - center);
  double d2 = 0.0;
  for (Eigen::Index i = 0; i < p.size(); ++i)
    if (eig.eigenvalues()(i) > kRankTolerance * lmax && lmax > 0.0)
      d2 += p(i) * p(i) / eig.eigenvalues()(i);
  return d2;
}

namespace {

// Pseudo-inverse square root W (rank × m) with dᵀd = (η−c)ᵀ V⁺ (η−c) for d = W (η−c).
Eigen::MatrixXd whitening(const Eigen::MatrixXd& covariance, int* rank) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(covariance);
  const double lmax = std::max(eig.eigenvalues().maxCoeff(), 0.0);
  std::vector<Eigen::Index> keep;
  for (Eigen::Index i = 0; i < covariance.rows(); ++i)
    if (lmax > 0.0 && eig.eigenvalues()(i) > kRankTolerance * lmax) keep.push_back(i);
  Eigen::MatrixXd w(static_cast<Eigen::Index>(keep.size()), covariance.rows());
  for (std::size_t r = 0; r < keep.size(); ++r)
    w.row(static_cast<Eigen::Index>(r)) =
        eig.eigenvectors().col(keep[r]).transpose() / std::sqrt(eig.eigenvalues()(keep[r]));
  *rank = static_cast<int>(keep.size());
  return w;
}

struct BlockStats {
  double mean, sd, low, high;
};

BlockStats block_stats(const double* values, long long m, double p) {
  double mean = 0.0;
  for (long long i = 0; i < m; ++i) mean += values[i];
  mean /= static_cast<double>(m);
  double ss = 0.0;
  for (long long i = 0; i < m; ++i) ss += (values[i] - mean) * (values[i] - mean);
  std::vector<double> copy(values, values + m);
  const auto [lo, hi] = symmetric_indices(p, m);
  std::nth_element(copy.begin(), copy.begin() + lo, copy.end());
  const double low = copy[lo];
  std::nth_element(copy.begin(), copy.begin() + hi, copy.end());
  return {mean, std::sqrt(ss / static_cast<double>(m - 1)), low, copy[hi]};
}

// Standard deviation of the average of h values (JCGM 101 7.9.4 f).
double sd_of_average(const std::vector<double>& v) {
  const double h = static_cast<double>(v.size());
  double mean = 0.0;
  for (double x : v) mean += x;
  mean /= h;
  double ss = 0.0;
  for (double x : v) ss += (x - mean) * (x - mean);
  return std::sqrt(ss / (h * (h - 1.0)));
}

}  // namespace

MonteCarloResult run_monte_carlo(const Model& model, const InputSet& inputs,
                                 const MonteCarloOptions& options) {
  options.validate();
  MonteCarloResult result;
  result.options = options;
  result.output_names = model.output_names();
  const InputSampler sampler(inputs, model.input_names(), options.covariance_tolerance);
  const int n = model.num_inputs(), m = model.num_outputs();
  const double p = options.coverage_probability;
  for (const auto& name : model.input_names()) {
    const InputQuantity& q = inputs.quantity(name);
    if (q.distribution.kind == DistributionKind::kStudentT && q.dof <= 2.0 &&
        q.standard_uncertainty > 0.0)
      result.summary.warnings.push_back("input '" + name +
                                        "' is student_t with dof <= 2: its "
                                        "variance is infinite, so u(y) does not converge");
  }

  const long long block =
      options.adaptive
          ? std::max(static_cast<long long>(std::ceil(100.0 / (1.0 - p) - 1e-9)), 10000LL)
          : options.trials;
  result.summary.block_trials = block;
  std::vector<std::vector<double>> values(m);
  std::vector<std::vector<BlockStats>> stats(m);
  Rng rng(options.seed);
  std::vector<double> x(n), y(m);
  std::vector<double> shift(m, 0.0), sum(m, 0.0), sum_sq(m, 0.0);
  long long total = 0;
  for (;;) {
    if (options.adaptive && total + block > options.max_trials) {
      result.summary.converged = false;
      result.summary.termination =
          "max_trials reached before the results stabilised to the "
          "numerical tolerance (increase max_trials or reduce "
          "significant_digits)";
      break;
    }
    for (auto& v : values) v.reserve(static_cast<std::size_t>(total + block));
    for (long long t = 0; t < block; ++t) {
      sampler.draw(rng, x.data());
      const bool ok = model.evaluate_raw(x.data(), y.data());
      for (int k = 0; k < m && ok; ++k)
        if (!std::isfinite(y[k])) {
          std::ostringstream s;
          s << "Monte Carlo trial " << total + t << ": model output '" << result.output_names[k]
            << "' is " << (std::isnan(y[k]) ? "NaN" : "inf") << " for inputs";
          for (int i = 0; i < n; ++i) s << " " << model.input_names()[i] << "=" << x[i];
          s << "; the input distributions reach outside the model's domain";
          throw NumericalError(s.str());
        }
      if (!ok)
        throw NumericalError("Monte Carlo trial " + std::to_string(total + t) +
                             ": the model could not be evaluated (functor returned false)");
      for (int k = 0; k < m; ++k) values[k].push_back(y[k]);
    }
    total += block;
    ++result.summary.blocks;
    if (!options.adaptive) {
      result.summary.converged = true;
      result.summary.termination = "fixed number of trials";
      break;
    }
    for (int k = 0; k < m; ++k) {
      const double* begin = values[k].data() + (total - block);
      stats[k].push_back(block_stats(begin, block, p));
      if (result.summary.blocks == 1) shift[k] = stats[k][0].mean;
      for (long long t = 0; t < block; ++t) {
        const double d = begin[t] - shift[k];
        sum[k] += d;
        sum_sq[k] += d * d;
      }
    }
    if (result.summary.blocks < 2) continue;
    bool stable = true;
    for (int k = 0; k < m && stable; ++k) {
      // δ of u(y) from all trials so far (7.9.4 g, h), from running sums shifted by the first
      // block's mean (no cancellation, O(M) per block).
      const double nt = static_cast<double>(total);
      const double var = std::max((sum_sq[k] - sum[k] * sum[k] / nt) / (nt - 1.0), 0.0);
      if (!std::isfinite(var))
        throw NumericalError("Monte Carlo: the variance of the trials of output '" +
                             model.output_names()[static_cast<std::size_t>(k)] +
                             "' is not finite (the values overflow the double range)");
      const double delta = numerical_tolerance(std::sqrt(var), options.significant_digits);
      std::vector<double> means, sds, lows, highs;
      for (const auto& s : stats[k]) {
        means.push_back(s.mean);
        sds.push_back(s.sd);
        lows.push_back(s.low);
        highs.push_back(s.high);
      }
      stable = 2.0 * sd_of_average(means) <= delta && 2.0 * sd_of_average(sds) <= delta &&
               2.0 * sd_of_average(lows) <= delta && 2.0 * sd_of_average(highs) <= delta;
    }
    if (stable) {
      result.summary.converged = true;
      result.summary.termination = "adaptive: results stabilised to the numerical tolerance";
      break;
    }
  }
  if (total == 0)
    throw InputError("MonteCarloOptions.max_trials: smaller than one block of " +
                     std::to_string(block) + " trials");
  result.summary.trials = total;
  if (!result.summary.converged) result.summary.warnings.push_back(result.summary.termination);

  // Mean and covariance (pairs of outputs, so before the per-output sorting).
  const double mt = static_cast<double>(total);
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(m);
  for (int k = 0; k < m; ++k) {
    for (double a : values[k]) mean(k) += a;
    mean(k) /= mt;
  }
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(m, m);
  for (int a = 0; a < m; ++a)
    for (int b = a; b < m; ++b) {
      double s = 0.0;
      for (long long t = 0; t < total; ++t)
        s += (values[a][t] - mean(a)) * (values[b][t] - mean(b));
      cov(a, b) = cov(b, a) = s / (mt - 1.0);
    }
  result.output_covariance = cov;
  result.output_correlation = Eigen::MatrixXd::Identity(m, m);
  for (int a = 0; a < m; ++a)
    for (int b = 0; b < m; ++b)
      if (a != b) {
        const double s = std::sqrt(cov(a, a) * cov(b, b));
        result.output_correlation(a, b) = s > 0.0 ? cov(a, b) / s : 0.0;
      }
  if (m > 1) {
    CoverageRegion& region = result.region;
    region.center = mean;
    region.covariance = cov;
    region.coverage_probability = p;
    const Eigen::MatrixXd w = whitening(cov, &region.rank);
    std::vector<double> d2(static_cast<std::size_t>(total));
    Eigen::VectorXd e(m);
    for (long long t = 0; t < total; ++t) {
      for (int k = 0; k < m; ++k) e(k) = values[k][t] - mean(k);
      d2[t] = (w * e).squaredNorm();
    }
    const long long q = std::max(coverage_count(p, total), 1LL);
    std::nth_element(d2.begin(), d2.begin() + (q - 1), d2.end());
    region.k_p = std::sqrt(d2[q - 1]);
  }

  for (int k = 0; k < m; ++k) {
    auto& v = values[k];
    std::sort(v.begin(), v.end());
    MonteCarloOutput out;
    out.output = result.output_names[k];
    out.estimate = mean(k);
    out.standard_uncertainty = std::sqrt(cov(k, k));
    const auto [lo, hi] = symmetric_indices(p, total);
    out.symmetric = {v[lo], v[hi]};
    if (options.shortest_interval) {
      const long long q = std::min(coverage_count(p, total), total - 1);
      long long best = 0;
      for (long long r = 1; r + q < total; ++r)
        if (v[r + q] - v[r] < v[best + q] - v[best]) best = r;
      out.shortest = {v[best], v[best + q]};
    }
    out.numerical_tolerance =
        numerical_tolerance(out.standard_uncertainty, options.significant_digits);
    result.outputs.push_back(out);
  }
  result.summary.run = true;
  return result;
}

std::vector<GumValidation> validate_gum(const GumResult& gum, const MonteCarloResult& mc,
                                        int significant_digits) {
  require(significant_digits >= 1, "validate_gum", "significant digits must be >= 1");
  require(gum.output_names == mc.output_names, "validate_gum",
          "the GUM and Monte Carlo results are for different outputs");
  require(std::abs(gum.options.coverage_probability - mc.options.coverage_probability) < 1e-12,
          "validate_gum", "the GUM and Monte Carlo results have different coverage probabilities");
  std::vector<GumValidation> out;
  for (std::size_t k = 0; k < gum.budgets.size(); ++k) {
    const OutputBudget& b = gum.budgets[k];
    GumValidation v;
    v.output = b.output;
    v.significant_digits = significant_digits;
    v.numerical_tolerance = numerical_tolerance(b.standard_uncertainty, significant_digits);
    v.d_low = std::abs(b.estimate - b.expanded_uncertainty - mc.outputs[k].symmetric.low);
    v.d_high = std::abs(b.estimate + b.expanded_uncertainty - mc.outputs[k].symmetric.high);
    v.passed = v.d_low <= v.numerical_tolerance && v.d_high <= v.numerical_tolerance;
    out.push_back(v);
  }
  return out;
}

CoverageRegion gum_coverage_region(const GumResult& gum, double coverage_probability) {
  require(coverage_probability > 0.0 && coverage_probability < 1.0, "gum_coverage_region",
          "coverage probability must be in (0, 1)");
  CoverageRegion region;
  region.center = gum.output_estimates;
  region.covariance = gum.output_covariance;
  region.coverage_probability = coverage_probability;
  (void)whitening(region.covariance, &region.rank);
  region.k_p =
      region.rank > 0
          ? std::sqrt(boost::math::quantile(boost::math::chi_squared_distribution<>(region.rank),
                                            coverage_probability))
          : 0.0;
  return region;
}

}  // namespace tracemet::uncertainty
