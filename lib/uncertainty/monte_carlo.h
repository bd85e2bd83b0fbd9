// The Monte Carlo method of JCGM 101:2008 (GUM Supplement 1) and, for vector outputs,
// JCGM 102:2011 (Supplement 2).
//
// Sampling (JCGM 101 §6.4, C.3-C.6): every input from its distribution (input_quantity.h).
// Inputs connected by a covariance or by a joint block are sampled jointly as a multivariate
// normal (6.4.8) or, for a joint Type A block, a multivariate t sharing one χ² draw (6.4.9), as
// x = μ + Q·√Λ·z with V = Q·Λ·Qᵀ the eigen-decomposition of the group's covariance: this works
// for singular (rank-deficient) covariances, where a Cholesky factor does not exist; eigenvalues
// within the PSD tolerance below zero are set to 0. Correlated inputs of another shape
// (rectangular, …) throw InputError: JCGM 101 gives no joint distribution for them.
// Randomness: tracemet::Rng (mt19937_64 + polar normals) and a Marsaglia–Tsang gamma sampler for
// the χ² of t inputs; single-threaded, so the same seed gives identical results.
//
// Results (JCGM 101 §7.6, §7.7): estimate = sample mean, u = sample standard deviation
// (divisor M − 1), the probabilistically symmetric 100p % interval [y_(r), y_(r+q)] with
// q = pM (or ⌊pM + ½⌋), r = (M − q)/2 (or (M − q + 1)/2), 1-based, and the shortest one
// (the r* minimising y_(r+q) − y_(r)).
//
// Adaptive procedure (§7.9.4): blocks of M = max(⌈100/(1−p)⌉, 10⁴) trials until, for every
// output, twice the standard deviation of the block averages of y, u(y), y_low and y_high
// (symmetric interval) is ≤ δ, with δ the numerical tolerance of u(y) from all trials so far
// (§7.9.2: u(y) = c·10^l with c an n_dig-digit integer, δ = ½·10^l). At most max_trials trials;
// the summary then says it did not converge (results still given, flagged).
//
// Validation of the GUM result (§8): d_low = |y − U_p − y_low|, d_high = |y + U_p − y_high|
// against δ of the GUM's u_c(y), with the MC symmetric interval; passed if both ≤ δ.
//
// Coverage region of a vector output (JCGM 102 §6.5.2, §7.7.2): the ellipsoid
// (η − c)ᵀ V⁺ (η − c) ≤ k_p². GUM (S2 first order, Gaussian): c = y, V = V(y),
// k_p² = χ²_{r}(p) with r = rank V(y). MC: c = sample mean, V = sample covariance, k_p = the
// ⌊pM + ½⌋-th smallest Mahalanobis distance of the trials. V⁺ is the pseudo-inverse on the
// eigenvalues above kRankTolerance·λ_max, so singular output covariances work.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "core/random.h"
#include "uncertainty/gum.h"
#include "uncertainty/input_set.h"
#include "uncertainty/model.h"

namespace tracemet::uncertainty {

// Relative eigenvalue threshold for the rank of an output covariance (coverage regions).
inline constexpr double kRankTolerance = 1e-10;

// δ of §7.9.2 for a standard uncertainty u ≥ 0 and n_dig ≥ 1 significant digits (0 for u = 0).
[[nodiscard]] double numerical_tolerance(double standard_uncertainty, int significant_digits);

// Draws input vectors (in the order of `names`) from an InputSet; see the header comment.
class InputSampler {
 public:
  // Throws InputError for names not matching the set, an invalid covariance, or correlated
  // inputs that are not (multivariate) normal or t.
  InputSampler(const InputSet& inputs, const std::vector<std::string>& names,
               const CovarianceTolerance& tolerance = {});
  [[nodiscard]] int size() const { return size_; }
  // Writes size() values to x.
  void draw(Rng& rng, double* x) const;

 private:
  struct Group {
    std::vector<int> members;  // indices into x
    Eigen::VectorXd mean;
    Eigen::MatrixXd factor;  // Q·√Λ (members × members); empty for scalar shapes
    bool student_t = false;  // multivariate t with dof (shared χ²)
    double dof = kInfiniteDof;
    InputQuantity scalar;  // for a single uncorrelated input
  };
  int size_ = 0;
  std::vector<Group> groups_;
};

struct MonteCarloOptions {
  std::uint64_t seed = 1;              // same seed → identical results
  double coverage_probability = 0.95;  // p in (0, 1)
  // Adaptive procedure of §7.9 (default) or a fixed number of trials.
  bool adaptive = true;
  long long trials = 1000000;       // M when !adaptive; ≥ 1/(1−p) (JCGM 101 7.2.2)
  int significant_digits = 2;       // n_dig of §7.9.2, ≥ 1
  long long max_trials = 10000000;  // adaptive cap (memory: 8 bytes × outputs × trials)
  bool shortest_interval = true;    // also compute the shortest interval (§7.7.2)
  CovarianceTolerance covariance_tolerance;

  // Throws InputError "MonteCarloOptions.<field>: ..." for an out-of-range value.
  void validate() const;
};

struct CoverageInterval {
  double low = 0.0, high = 0.0;
};

struct MonteCarloOutput {
  std::string output;
  double estimate = 0.0;              // mean of the trials
  double standard_uncertainty = 0.0;  // standard deviation of the trials
  CoverageInterval symmetric;         // probabilistically symmetric (§7.7.1)
  CoverageInterval shortest;          // shortest (§7.7.2), if requested
  double numerical_tolerance = 0.0;   // δ of u (n_dig of the options)
};

struct CoverageRegion {
  Eigen::VectorXd center;
  Eigen::MatrixXd covariance;
  double coverage_probability = 0.0;
  double k_p = 0.0;  // region: (η − center)ᵀ covariance⁺ (η − center) ≤ k_p²
  int rank = 0;
  // Mahalanobis distance² of η (pseudo-inverse on the rank subspace).
  [[nodiscard]] double distance_squared(const Eigen::VectorXd& eta) const;
};

struct MonteCarloSummary {
  bool run = false;
  bool converged = false;               // adaptive: stabilised; fixed: always true
  std::string termination = "not run";  // what ended the run
  long long trials = 0;
  long long block_trials = 0;
  int blocks = 0;
  std::vector<std::string> warnings;
};

struct MonteCarloResult {
  std::vector<std::string> output_names;
  std::vector<MonteCarloOutput> outputs;
  Eigen::MatrixXd output_covariance;
  Eigen::MatrixXd output_correlation;
  CoverageRegion region;  // for num_outputs > 1 (else empty)
  MonteCarloSummary summary;
  MonteCarloOptions options;
};

// Runs the Monte Carlo method. Throws InputError for invalid options or inputs (as
// InputSampler), NumericalError if the model fails or gives a non-finite output for a trial
// (naming the output and the trial's inputs).
[[nodiscard]] MonteCarloResult run_monte_carlo(const Model& model, const InputSet& inputs,
                                               const MonteCarloOptions& options = {});

struct GumValidation {
  std::string output;
  int significant_digits = 0;
  double numerical_tolerance = 0.0;  // δ of the GUM's u_c(y)
  double d_low = 0.0, d_high = 0.0;
  bool passed = false;
};

// JCGM 101 §8 for every output. Throws InputError if the two results are for different outputs
// or coverage probabilities, or n_dig < 1.
[[nodiscard]] std::vector<GumValidation> validate_gum(const GumResult& gum,
                                                      const MonteCarloResult& monte_carlo,
                                                      int significant_digits = 2);

// The GUM (first-order Gaussian) coverage region of a result, JCGM 102 §6.5.2.
[[nodiscard]] CoverageRegion gum_coverage_region(const GumResult& gum, double coverage_probability);

}  // namespace tracemet::uncertainty
