// The Monte Carlo method: JCGM 101:2008 §9.2 (additive model, normal and rectangular inputs,
// validation of the GUM), sampling of every distribution, a singular (unit-vector) joint input,
// coverage regions (JCGM 102), the adaptive procedure, reproducibility and failures.
#include "uncertainty/monte_carlo.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <type_traits>

#include "core/error.h"
#include "test_util.h"
#include "uncertainty/sampling.h"
#include "uncertainty/uncertainty_json.h"

namespace tracemet::uncertainty {
namespace {

using ::testing::HasSubstr;

const Model kAdditiveModel({"X1", "X2", "X3", "X4"}, {"Y"}, [](const auto* x, auto* y) {
  y[0] = x[0] + x[1] + x[2] + x[3];
  return true;
});

// 95 % probabilistically symmetric endpoints from M = 1e6 trials: the standard error of a
// 2.5 % quantile of N(0, 2²) is √(p(1−p)/M)/pdf ≈ 0.0053; four of them.
constexpr double kEndpointTol1e6 = 0.021;

// P(S ≤ s) for S = ΣX_i, four X_i rectangular with u = 1 (half-width √3): Irwin–Hall CDF of
// n = 4 uniforms on [0, 1] after S = 2√3·ΣU − 4√3.
double irwin_hall4_quantile(double p) {
  auto cdf = [](double t) {
    const double binom[5] = {1, 4, 6, 4, 1};
    double s = 0.0;
    for (int k = 0; k <= 4; ++k)
      s += (k % 2 ? -1.0 : 1.0) * binom[k] * std::pow(std::max(t - k, 0.0), 4);
    return s / 24.0;
  };
  double lo = 0.0, hi = 4.0;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (cdf(mid) < p ? lo : hi) = mid;
  }
  return 2.0 * std::sqrt(3.0) * lo - 4.0 * std::sqrt(3.0);
}

TEST(MonteCarloJcgm101, AdditiveModelNormalInputs) {
  // JCGM 101 §9.2.2, Table 2: GUM and MCM (M = 1e6) give y = 0.00, u = 2.00, [−3.92, 3.92].
  InputSet inputs;
  for (const char* n : {"X1", "X2", "X3", "X4"}) inputs.add(normal_input(n, 0.0, 1.0));
  const GumResult gum = propagate(kAdditiveModel, inputs);
  constexpr double kPrintedTol = 0.005;  // Table 2 prints two decimals
  EXPECT_NEAR(gum.budgets[0].standard_uncertainty, 2.00, kPrintedTol);
  EXPECT_NEAR(gum.budgets[0].expanded_uncertainty, 3.92, kPrintedTol);

  MonteCarloOptions options;
  options.adaptive = false;
  options.trials = 1000000;
  options.seed = test::seed_from_test_name();
  const MonteCarloResult mc = run_monte_carlo(kAdditiveModel, inputs, options);
  const MonteCarloOutput& y = mc.outputs[0];
  constexpr double kMeanTol = 4.0 * 2.0 / 1000.0;  // 4 standard errors of the mean, u/√M
  constexpr double kSdTol = 0.0057;                // 4 s.e. of a normal sd, 4·u/√(2M)
  EXPECT_NEAR(y.estimate, 0.0, kMeanTol);
  EXPECT_NEAR(y.standard_uncertainty, 2.0, kSdTol);
  const double exact = 2.0 * 1.959963984540054;  // 2·z_0.975, analytic
  EXPECT_NEAR(y.symmetric.low, -exact, kEndpointTol1e6);
  EXPECT_NEAR(y.symmetric.high, exact, kEndpointTol1e6);
  // Symmetric pdf: the shortest interval is the symmetric one. Its width is well determined
  // (the minimum over shifts of a noisy width, noise ≈ 0.0075), its centre only to second order:
  // a shift c widens it by ≈ 0.98·c² (N(0, 2²), p = 0.95), so its centre scatters by ≈ 0.09.
  constexpr double kShortestWidthTol = 0.04;   // ≈ 5 s.e. of the width, incl. the minimum's bias
  constexpr double kShortestCentreTol = 0.25;  // ≈ 3 s.e. of the centre
  EXPECT_NEAR(y.shortest.high - y.shortest.low, 2.0 * exact, kShortestWidthTol);
  EXPECT_NEAR(0.5 * (y.shortest.high + y.shortest.low), 0.0, kShortestCentreTol);
  EXPECT_LE(y.shortest.high - y.shortest.low, y.symmetric.high - y.symmetric.low);
  // §8 with n_dig = 2 (δ = 0.05): the GUM is validated.
  const auto v = validate_gum(gum, mc, 2);
  EXPECT_DOUBLE_EQ(v[0].numerical_tolerance, 0.05);
  EXPECT_LT(v[0].d_low, kEndpointTol1e6);
  EXPECT_LT(v[0].d_high, kEndpointTol1e6);
  EXPECT_TRUE(v[0].passed);
  EXPECT_EQ(mc.summary.trials, 1000000);
  EXPECT_NO_THROW((void)dump_json(to_json(mc)));
  EXPECT_NO_THROW((void)dump_json(to_json(v)));
}

TEST(MonteCarloJcgm101, AdditiveModelRectangularInputs) {
  // JCGM 101 §9.2.3, Table 3: rectangular inputs with u = 1: the GUM still gives ±3.92 (normal
  // output assumed), the MCM ±3.88. Analytic (Irwin–Hall): ±3.8794.
  InputSet inputs;
  for (const char* n : {"X1", "X2", "X3", "X4"})
    inputs.add(rectangular_input(n, 0.0, std::sqrt(3.0)));
  const GumResult gum = propagate(kAdditiveModel, inputs);
  EXPECT_NEAR(gum.budgets[0].expanded_uncertainty, 3.92, 0.005);

  MonteCarloOptions options;
  options.adaptive = false;
  options.trials = 2000000;  // endpoint s.e. ≈ 0.0037
  options.seed = test::seed_from_test_name();
  const MonteCarloResult mc = run_monte_carlo(kAdditiveModel, inputs, options);
  const MonteCarloOutput& y = mc.outputs[0];
  const double exact = irwin_hall4_quantile(0.975);
  constexpr double kAnalyticRoundTol = 0.005;  // 3.8794 prints as 3.88
  EXPECT_NEAR(exact, 3.88, kAnalyticRoundTol);
  constexpr double kEndpointTol2e6 = 0.015;  // 4 s.e. at M = 2e6
  EXPECT_NEAR(y.symmetric.low, -exact, kEndpointTol2e6);
  EXPECT_NEAR(y.symmetric.high, exact, kEndpointTol2e6);
  EXPECT_NEAR(y.standard_uncertainty, 2.0, 0.005);

  // §8: d = |3.92 − 3.88| ≈ 0.04. With n_dig = 2 (δ = 0.05) the GUM result is validated; with
  // n_dig = 3 (δ = 0.005) it is not: the difference is the non-normal output pdf, not noise.
  const auto v2 = validate_gum(gum, mc, 2);
  const auto v3 = validate_gum(gum, mc, 3);
  constexpr double kDTol = kEndpointTol2e6;
  EXPECT_NEAR(v2[0].d_low, gum.budgets[0].expanded_uncertainty - exact, kDTol);
  EXPECT_NEAR(v2[0].d_high, gum.budgets[0].expanded_uncertainty - exact, kDTol);
  EXPECT_TRUE(v2[0].passed);
  EXPECT_DOUBLE_EQ(v3[0].numerical_tolerance, 0.005);
  EXPECT_FALSE(v3[0].passed);
}

TEST(MonteCarloSampling, EveryDistributionHasItsMeanAndStandardUncertainty) {
  InputSet inputs;
  inputs.add(normal_input("normal", 1.0, 0.5));
  inputs.add(rectangular_input("rectangular", -2.0, 0.3));
  inputs.add(triangular_input("triangular", 3.0, 0.6));
  inputs.add(arcsine_input("arcsine", 0.0, 2.0));
  inputs.add(trapezoidal_input("trapezoidal", 5.0, 1.0, 0.4));
  inputs.add(student_t_input("t", 7.0, 0.2, 10.0));
  std::vector<std::string> names;
  for (const auto& q : inputs.quantities()) names.push_back(q.name);
  const InputSampler sampler(inputs, names);
  Rng rng(test::seed_from_test_name());
  constexpr int kDraws = 400000;
  const int n = sampler.size();
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(n), sum_sq = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd lo = Eigen::VectorXd::Constant(n, 1e300), hi = -lo;
  std::vector<double> x(n);
  for (int t = 0; t < kDraws; ++t) {
    sampler.draw(rng, x.data());
    for (int i = 0; i < n; ++i) {
      sum(i) += x[i];
      sum_sq(i) += x[i] * x[i];
      lo(i) = std::min(lo(i), x[i]);
      hi(i) = std::max(hi(i), x[i]);
    }
  }
  for (int i = 0; i < n; ++i) {
    const InputQuantity& q = inputs.quantities()[i];
    const double mean = sum(i) / kDraws;
    const double sd = std::sqrt(sum_sq(i) / kDraws - mean * mean);
    // The t's standard deviation is u·√(ν/(ν−2)) (JCGM 101 6.4.9.4); the others' is u.
    const double expected_sd = q.distribution.kind == DistributionKind::kStudentT
                                   ? q.standard_uncertainty * std::sqrt(10.0 / 8.0)
                                   : q.standard_uncertainty;
    constexpr double kMeanSe = 5.0;     // standard errors
    constexpr double kSdRelTol = 0.01;  // ≥ 4 s.e. of the sd for every shape at 4e5 draws
    EXPECT_NEAR(mean, q.estimate, kMeanSe * expected_sd / std::sqrt(kDraws)) << q.name;
    EXPECT_NEAR(sd, expected_sd, kSdRelTol * expected_sd) << q.name;
    if (q.half_width() > 0.0) {  // bounded shapes stay within x ± a and reach near it
      EXPECT_GE(lo(i), q.estimate - q.half_width()) << q.name;
      EXPECT_LE(hi(i), q.estimate + q.half_width()) << q.name;
      EXPECT_LT(lo(i), q.estimate - 0.95 * q.half_width()) << q.name;
    }
  }
}

TEST(MonteCarloSampling, JointStudentTBlockHasScaledCovariance) {
  // Multivariate t (JCGM 101 6.4.9): covariance = ν/(ν−2)·scale matrix.
  JointInput block;
  block.name = "pair";
  block.component_names = {"p", "q"};
  block.estimates = Eigen::Vector2d(1.0, -1.0);
  block.covariance = (Eigen::Matrix2d() << 4.0, -1.2, -1.2, 1.0).finished();
  block.dof = 10.0;
  block.distribution = DistributionKind::kStudentT;
  InputSet inputs;
  inputs.add(block);
  const InputSampler sampler(inputs, {"p", "q"});
  Rng rng(test::seed_from_test_name());
  constexpr int kDraws = 400000;
  Eigen::Matrix2d s = Eigen::Matrix2d::Zero();
  Eigen::Vector2d m = Eigen::Vector2d::Zero();
  std::vector<Eigen::Vector2d> draws(kDraws);
  for (auto& d : draws) {
    sampler.draw(rng, d.data());
    m += d;
  }
  m /= kDraws;
  for (const auto& d : draws) s += (d - m) * (d - m).transpose();
  s /= kDraws - 1;
  const Eigen::Matrix2d expected = 10.0 / 8.0 * block.covariance;
  constexpr double kCovRelTol = 0.02;  // t_10 has excess kurtosis 1: s.e. ≈ 0.3 % here
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b)
      EXPECT_NEAR(s(a, b), expected(a, b), kCovRelTol * std::sqrt(expected(a, a) * expected(b, b)));
}

TEST(MonteCarloGum, LinearModelAgreesWithinNumericalTolerance) {
  // y = 2a − 3b + c + d, mixed shapes: GUM and adaptive MCM agree in y and u to δ (n_dig = 2);
  // for a linear model the law of propagation is exact in y and u.
  InputSet inputs;
  inputs.add(triangular_input("a", 1.0, 0.5 * std::sqrt(6.0)));
  inputs.add(trapezoidal_input("b", 2.0, 0.3 * std::sqrt(6.0 / 1.25), 0.5));
  inputs.add(normal_input("c", -1.0, 1.0));
  inputs.add(arcsine_input("d", 0.5, 0.2 * std::sqrt(2.0)));
  const Model model({"a", "b", "c", "d"}, {"y"}, [](const auto* x, auto* y) {
    using T = std::remove_cv_t<std::remove_pointer_t<decltype(x)>>;
    y[0] = T(2.0) * x[0] - T(3.0) * x[1] + x[2] + x[3];
    return true;
  });
  const GumResult gum = propagate(model, inputs);
  EXPECT_NEAR(gum.budgets[0].standard_uncertainty, std::sqrt(2.85), 1e-14);  // analytic
  MonteCarloOptions options;
  options.seed = test::seed_from_test_name();
  options.significant_digits = 2;
  const MonteCarloResult mc = run_monte_carlo(model, inputs, options);
  ASSERT_TRUE(mc.summary.converged) << mc.summary.termination;
  EXPECT_EQ(mc.summary.trials % 10000, 0);  // blocks of max(100/(1−p), 1e4) = 1e4
  EXPECT_GE(mc.summary.blocks, 2);
  const double delta = mc.outputs[0].numerical_tolerance;
  EXPECT_DOUBLE_EQ(delta, 0.05);  // u ≈ 1.7 → c = 17, l = −1
  EXPECT_NEAR(mc.outputs[0].estimate, gum.budgets[0].estimate, delta);
  EXPECT_NEAR(mc.outputs[0].standard_uncertainty, gum.budgets[0].standard_uncertainty, delta);
}

// A plane n·p + d = 0 whose unit normal n has the rank-2 covariance σ²(I − nnᵀ) (uncertain only
// in the tangent plane), and the projection of a fixed point onto it: p' = p − (n·p + d)·n.
TEST(MonteCarloGum, UnitVectorWithRank2CovariancePropagatesOffDiagonalTerms) {
  const Eigen::Vector3d n(0.6, 0.0, 0.8);
  constexpr double kSigmaRad = 1e-3;
  JointInput normal;
  normal.name = "plane_normal";
  normal.component_names = {"nx", "ny", "nz"};
  normal.estimates = n;
  normal.covariance = kSigmaRad * kSigmaRad * (Eigen::Matrix3d::Identity() - n * n.transpose());
  InputSet inputs;
  inputs.add(normal);  // rank 2: accepted
  inputs.add(normal_input("d", -8.0, 0.005));
  const Eigen::Vector3d p(10.0, 20.0, 5.0);
  const Model model({"nx", "ny", "nz", "d"}, {"x", "y", "z"}, [p](const auto* v, auto* out) {
    using T = std::remove_cv_t<std::remove_pointer_t<decltype(v)>>;
    const T dist = v[0] * T(p(0)) + v[1] * T(p(1)) + v[2] * T(p(2)) + v[3];
    for (int i = 0; i < 3; ++i) out[i] = T(p(i)) - dist * v[i];
    return true;
  });
  const GumResult gum = propagate(model, inputs);
  // The point is 2 mm off the plane; its projection moves in all three axes together.
  EXPECT_NEAR(gum.output_estimates(0), 10.0 - 2.0 * 0.6, 1e-12);
  EXPECT_GT(std::abs(gum.output_correlation(0, 2)), 0.3);
  EXPECT_GT(std::abs(gum.output_correlation(0, 1)), 0.1);

  // The sampler keeps every normal in the tangent plane (eigen-factor of a singular matrix).
  {
    const InputSampler sampler(inputs, model.input_names());
    Rng rng(test::seed_from_test_name());
    double worst = 0.0;
    for (int t = 0; t < 10000; ++t) {
      Eigen::Vector4d x;
      sampler.draw(rng, x.data());
      worst = std::max(worst, std::abs((x.head<3>() - n).dot(n)));
    }
    constexpr double kTangentTol = 1e-15;  // rounding of Q·√Λ·z
    EXPECT_LT(worst, kTangentTol);
  }

  MonteCarloOptions options;
  options.adaptive = false;
  options.trials = 200000;
  options.seed = test::seed_from_test_name();
  const MonteCarloResult mc = run_monte_carlo(model, inputs, options);
  // Covariances agree to MC noise: s.e. of a covariance ≈ √((1+ρ²)/M)·σ_aσ_b ≤ 0.0032·σ_aσ_b;
  // second-order effects are O(σ²·|p|²/u²) ≈ 1e-6 relative.
  constexpr double kCovarianceRelTol = 0.015;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) {
      const double scale = std::sqrt(gum.output_covariance(a, a) * gum.output_covariance(b, b));
      EXPECT_NEAR(mc.output_covariance(a, b), gum.output_covariance(a, b),
                  kCovarianceRelTol * scale)
          << a << "," << b;
    }
  // Coverage regions (JCGM 102): GUM k_p = √χ²_3(0.95) = 2.7955 (χ² table: 7.815); the MC k_p
  // from the Mahalanobis distances of a Gaussian output matches it (s.e. ≈ 0.004 at 2e5).
  const CoverageRegion region = gum_coverage_region(gum, 0.95);
  EXPECT_EQ(region.rank, 3);
  constexpr double kChi2TableTol = 5e-4;
  EXPECT_NEAR(region.k_p * region.k_p, 7.815, kChi2TableTol * 2);
  EXPECT_EQ(mc.region.rank, 3);
  constexpr double kMcKpTol = 0.02;
  EXPECT_NEAR(mc.region.k_p, region.k_p, kMcKpTol);
}

TEST(MonteCarloGum, NormalisedUnitVectorKeepsItsRank2Covariance) {
  // m = a/|a| with a a unit vector of covariance σ²(I − aaᵀ): J = (I − aaᵀ), so V(m) = V(a)
  // (analytic) and the GUM coverage region has rank 2, k_p² = χ²_2(0.95) = 5.991.
  const Eigen::Vector3d a = Eigen::Vector3d(1.0, 2.0, 2.0) / 3.0;
  JointInput block;
  block.name = "direction";
  block.component_names = {"ax", "ay", "az"};
  block.estimates = a;
  block.covariance = 4e-6 * (Eigen::Matrix3d::Identity() - a * a.transpose());
  InputSet inputs;
  inputs.add(block);
  const Model model({"ax", "ay", "az"}, {"mx", "my", "mz"}, [](const auto* v, auto* m) {
    using std::sqrt;
    const auto norm = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (int i = 0; i < 3; ++i) m[i] = v[i] / norm;
    return true;
  });
  const GumResult gum = propagate(model, inputs);
  constexpr double kAnalyticTol = 1e-18;  // rounding on entries of size 4e-6
  EXPECT_LT((gum.output_covariance - block.covariance).cwiseAbs().maxCoeff(), kAnalyticTol);
  const CoverageRegion region = gum_coverage_region(gum, 0.95);
  EXPECT_EQ(region.rank, 2);
  EXPECT_NEAR(region.k_p * region.k_p, 5.991, 0.001);  // χ² table, 3 decimals
  MonteCarloOptions options;
  options.adaptive = false;
  options.trials = 100000;
  options.seed = test::seed_from_test_name();
  const MonteCarloResult mc = run_monte_carlo(model, inputs, options);
  constexpr double kCovarianceRelTol = 0.02;  // > 4 s.e. at M = 1e5
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      EXPECT_NEAR(mc.output_covariance(i, j), gum.output_covariance(i, j),
                  kCovarianceRelTol * 4e-6);
}

TEST(MonteCarloProcedure, SameSeedSameResultsAndAdaptiveCap) {
  InputSet inputs;
  for (const char* n : {"X1", "X2", "X3", "X4"}) inputs.add(student_t_input(n, 0.0, 1.0, 6.0));
  MonteCarloOptions options;
  options.seed = 7;
  const MonteCarloResult a = run_monte_carlo(kAdditiveModel, inputs, options);
  const MonteCarloResult b = run_monte_carlo(kAdditiveModel, inputs, options);
  EXPECT_EQ(a.outputs[0].estimate, b.outputs[0].estimate);
  EXPECT_EQ(a.outputs[0].symmetric.low, b.outputs[0].symmetric.low);
  EXPECT_EQ(a.summary.trials, b.summary.trials);
  EXPECT_EQ(dump_json(to_json(a)), dump_json(to_json(b)));
  options.seed = 8;
  const MonteCarloResult c = run_monte_carlo(kAdditiveModel, inputs, options);
  EXPECT_NE(a.outputs[0].estimate, c.outputs[0].estimate);

  // n_dig = 4 (δ = 0.0005 for u ≈ 2.4) cannot be reached in 5e4 trials: reported, not hidden.
  options.significant_digits = 4;
  options.max_trials = 50000;
  const MonteCarloResult capped = run_monte_carlo(kAdditiveModel, inputs, options);
  EXPECT_FALSE(capped.summary.converged);
  EXPECT_EQ(capped.summary.trials, 50000);
  EXPECT_THAT(capped.summary.termination, HasSubstr("max_trials"));
  EXPECT_FALSE(capped.summary.warnings.empty());
}

TEST(MonteCarloErrors, ModelNaNAndCorrelatedNonNormalInputs) {
  InputSet inputs;
  inputs.add(normal_input("x", 1.0, 1.0));
  const Model root({"x"}, {"r"}, [](const auto* x, auto* y) {
    using std::sqrt;
    y[0] = sqrt(x[0]);
    return true;
  });
  MonteCarloOptions options;
  options.seed = test::seed_from_test_name();
  try {
    (void)run_monte_carlo(root, inputs, options);
    FAIL() << "expected NumericalError";
  } catch (const NumericalError& e) {
    EXPECT_THAT(e.what(), HasSubstr("model output 'r' is NaN"));
    EXPECT_THAT(e.what(), HasSubstr("x=-"));
  }

  InputSet correlated;
  correlated.add(rectangular_input("a", 0.0, 1.0));
  correlated.add(normal_input("b", 0.0, 1.0));
  correlated.set_correlation("a", "b", 0.3);
  const Model sum({"a", "b"}, {"s"}, [](const auto* x, auto* y) {
    y[0] = x[0] + x[1];
    return true;
  });
  try {
    (void)run_monte_carlo(sum, correlated, options);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("input 'a' is rectangular and correlated"));
  }
  MonteCarloOptions bad;
  bad.adaptive = false;
  bad.trials = 10;  // < 1/(1 − 0.95) = 20
  EXPECT_THROW((void)run_monte_carlo(sum, inputs, bad), InputError);
}

TEST(NumericalTolerance, Jcgm101Clause792) {
  // 7.9.2 example: u(y) = 1.02 with n_dig = 2 → c = 10, l = −1, δ = 0.05 (JCGM 101 7.9.2
  // states the rule; these are its arithmetic).
  EXPECT_DOUBLE_EQ(numerical_tolerance(1.02, 2), 0.05);
  EXPECT_DOUBLE_EQ(numerical_tolerance(2.0, 3), 0.005);
  EXPECT_DOUBLE_EQ(numerical_tolerance(0.000123, 2), 0.000005);
  EXPECT_DOUBLE_EQ(numerical_tolerance(0.0999, 2), 0.005);  // rounds to 0.10 → c = 10, l = −2
  EXPECT_DOUBLE_EQ(numerical_tolerance(35.0e-6, 1), 5e-6);  // 3.5e-5 → c = 4, l = −5
}

// The shared building blocks (sampling.h), also used by evaluate/flatness.
// Golden indices from JCGM 101 §7.7.1 by hand: M = 20, p = 0.95: q = pM = 19 (an integer),
// r = (M − q + 1)/2 = 1, interval [y_(1), y_(20)] = 0-based [0, 19]; M = 1000: q = 950,
// r = 25, [y_(25), y_(975)] = [24, 974]; M = 999: pM = 949.05, q = ⌊949.55⌋ = 949, r = 25,
// [24, 973]; M = 50: pM = 47.5, q = 48, r = 1, [0, 48].
TEST(MonteCarloSampling, SymmetricIndicesFollowJcgm101) {
  EXPECT_EQ(coverage_count(0.95, 20), 19);
  EXPECT_EQ(symmetric_indices(0.95, 20), std::make_pair(0LL, 19LL));
  EXPECT_EQ(symmetric_indices(0.95, 1000), std::make_pair(24LL, 974LL));
  EXPECT_EQ(coverage_count(0.95, 999), 949);
  EXPECT_EQ(symmetric_indices(0.95, 999), std::make_pair(24LL, 973LL));
  EXPECT_EQ(coverage_count(0.95, 50), 48);
  EXPECT_EQ(symmetric_indices(0.95, 50), std::make_pair(0LL, 48LL));
}

// F·Fᵀ = V for a full-rank and a rank-1 covariance (where Cholesky fails); the eigenvalues are
// returned before clamping, so a caller sees a negative one.
TEST(MonteCarloSampling, CovarianceFactorReproducesTheCovariance) {
  // Backward error of the symmetric eigen-decomposition: a small multiple of ε·‖V‖ (‖V‖ <= 5).
  constexpr double kTol = 20 * 2.2e-16 * 5;
  Eigen::Matrix3d full;
  full << 4, 1, 0.5, 1, 3, 0.2, 0.5, 0.2, 2;
  Eigen::Vector3d l;
  const Eigen::Matrix3d f = covariance_factor(full, &l);
  EXPECT_LT((f * f.transpose() - full).cwiseAbs().maxCoeff(), kTol);
  EXPECT_GT(l.minCoeff(), 0.0);
  const Eigen::Vector3d v(0.6, 0.0, 0.8);
  const Eigen::MatrixXd rank1 = v * v.transpose();
  Eigen::VectorXd lx;
  const Eigen::MatrixXd g = covariance_factor(rank1, &lx);
  EXPECT_LT((g * g.transpose() - rank1).cwiseAbs().maxCoeff(), kTol);
  Eigen::Matrix3d indefinite = Eigen::Matrix3d::Identity();
  indefinite(2, 2) = -1.0;
  (void)covariance_factor(indefinite, &l);
  EXPECT_EQ(l(0), -1.0);
}

}  // namespace
}  // namespace tracemet::uncertainty
