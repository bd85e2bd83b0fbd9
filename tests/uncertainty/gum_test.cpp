// The GUM uncertainty framework: JCGM 100:2008 Annex H.1 (end gauge, first and second order,
// ν_eff, k for 99 %), Annex H.2 (simultaneous observations, correlated vector output), the
// automatic Jacobian and Hessian against analytic derivatives and central differences.
#include "uncertainty/gum.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "gum_h1.h"
#include "uncertainty/uncertainty_json.h"

namespace tracemet::uncertainty {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

using test::end_gauge_inputs;
using test::EndGaugeLinear;
using test::kEndGaugeInputs;
using test::kNm;

// GUM eq H.2 (exact): l = [l_s(1 + α_s(θ − δθ)) + d] / [1 + (α_s + δα)θ].
struct EndGaugeExact {
  template <typename T>
  bool operator()(const T* x, T* y) const {
    const T& l_s = x[0];
    const T d = x[1] + x[2] + x[3];
    const T& alpha_s = x[4];
    const T theta = x[5] + x[6];
    y[0] = (l_s * (T(1.0) + alpha_s * (theta - x[8])) + d) / (T(1.0) + (alpha_s + x[7]) * theta);
    return true;
  }
};

// Analytic first-order variance of H.3 at the estimates: c(l_s) = c(d_i) = 1,
// c(δα) = −l_s·θ̄, c(δθ) = −l_s·α_s, c(α_s) = c(θ) = 0 (H.1.4).
double end_gauge_first_order_variance(const InputSet& s) {
  auto u = [&](const char* n) { return s.quantity(n).standard_uncertainty; };
  const double l_s = 50.000623, theta = -0.1, alpha_s = 11.5e-6;
  const double c_da = -l_s * theta, c_dt = -l_s * alpha_s;
  return u("l_s") * u("l_s") + u("d0") * u("d0") + u("d1") * u("d1") + u("d2") * u("d2") +
         std::pow(c_da * u("delta_alpha"), 2) + std::pow(c_dt * u("delta_theta"), 2);
}

TEST(GumEndGauge, FirstOrderReproducesAnnexH1) {
  const InputSet inputs = end_gauge_inputs();
  const Model model(kEndGaugeInputs, {"l"}, EndGaugeLinear{});
  GumOptions options;
  options.coverage_probability = 0.99;
  const GumResult r = propagate(model, inputs, options);
  const OutputBudget& b = r.budgets[0];

  // H.1.5: l = l_s + d = 50.000 838 mm (the thermal terms vanish at δα = δθ = 0).
  constexpr double kEstimateTolMm = 1e-12;  // rounding of 50.000 623 + 0.000 215 in double
  EXPECT_NEAR(b.estimate, 50.000838, kEstimateTolMm);

  // u_c: analytic value of the first-order law with exact input u's (31.664 nm), and the GUM's
  // published 31.7 nm (H.1.5, Table H.1) to half a unit of its last digit.
  constexpr double kAnalyticRelTol = 1e-10;     // rounding only
  constexpr double kPublished31_7TolNm = 0.05;  // published to 0.1 nm
  const double uc_analytic = std::sqrt(end_gauge_first_order_variance(inputs));
  EXPECT_NEAR(b.standard_uncertainty, uc_analytic, kAnalyticRelTol * uc_analytic);
  EXPECT_NEAR(b.standard_uncertainty / kNm, 31.7, kPublished31_7TolNm);

  // ν_eff (H.1.6): Welch–Satterthwaite over the six contributions; GUM prints 16.7 from
  // contributions rounded to 0.1 nm (Table H.1), which moves ν_eff by up to ±0.1.
  auto contrib = [&](const char* n) {
    for (const auto& e : b.entries)
      if (e.input == n) return e.contribution;
    return 0.0;
  };
  const double ws =
      welch_satterthwaite({contrib("l_s"), contrib("d0"), contrib("d1"), contrib("d2"),
                           contrib("delta_alpha"), contrib("delta_theta")},
                          {18, 24, 5, 8, 50, 2});
  constexpr double kDofAnalyticTol = 1e-9;
  constexpr double kPublishedDofTol = 0.1;
  EXPECT_NEAR(b.effective_dof, ws, kDofAnalyticTol * ws);
  EXPECT_NEAR(b.effective_dof, 16.7, kPublishedDofTol);
  EXPECT_EQ(b.effective_dof_floor, 16.0);  // GUM G.4.1: "ν_eff = 16"
  EXPECT_EQ(b.coverage_dof, 16.0);

  // H.1.6: k = t_99(16) = 2.92 (Table G.2; t_{0.995}(16) = 2.9208 to 4 decimals), and
  // U_99 = k·u_c = 93 nm as published from the rounded u_c = 32 nm (92.5 nm unrounded).
  constexpr double kTTableTol = 5e-5;         // Table G.2-style value given to 4 decimals
  constexpr double kPublishedU99TolNm = 1.0;  // published to 1 nm from u_c rounded to 32 nm
  EXPECT_NEAR(b.coverage_factor, 2.9208, kTTableTol);
  EXPECT_NEAR(b.expanded_uncertainty, b.coverage_factor * b.standard_uncertainty, 1e-18);
  EXPECT_NEAR(b.expanded_uncertainty / kNm, 93.0, kPublishedU99TolNm);

  // H.1.4: α_s and θ have zero sensitivity; first order cannot see them (H.1.7).
  EXPECT_THAT(b.negligible_inputs, ElementsAre("alpha_s", "theta_bar", "Delta"));
  // Shares of independent inputs sum to 1; no cross terms.
  double share = 0.0;
  for (const auto& e : b.entries) share += e.variance_share;
  constexpr double kShareSumTol = 1e-12;
  EXPECT_NEAR(share, 1.0, kShareSumTol);
  EXPECT_TRUE(b.cross_terms.empty());
  // Signs: c(δθ) = −l_s·α_s < 0, c(δα) = −l_s·θ̄ > 0 (θ̄ = −0.1 °C).
  EXPECT_LT(contrib("delta_theta"), 0.0);
  EXPECT_GT(contrib("delta_alpha"), 0.0);
  EXPECT_NEAR(contrib("delta_theta") / kNm, -16.6, 0.05);  // Table H.1: 16.6 nm
  EXPECT_NEAR(contrib("delta_alpha") / kNm, 2.9, 0.05);    // Table H.1: 2.9 nm

  // The JSON of the result holds the budget (infinite dof as null).
  const Json j = to_json(r);
  EXPECT_EQ(j["schema"], "tracemet.gum_result/1");
  EXPECT_EQ(j["budgets"][0]["entries"][4]["input"], "alpha_s");
  EXPECT_TRUE(j["budgets"][0]["entries"][4]["dof"].is_null());
  EXPECT_NO_THROW((void)dump_json(j));
}

TEST(GumEndGauge, ExactModelAgreesWithLinearisation) {
  const InputSet inputs = end_gauge_inputs();
  const GumResult lin = propagate(Model(kEndGaugeInputs, {"l"}, EndGaugeLinear{}), inputs);
  const GumResult exact = propagate(Model(kEndGaugeInputs, {"l"}, EndGaugeExact{}), inputs);
  // H.1.2: the linearisation drops terms of relative size α·θ ≈ 1e-6 in the sensitivities.
  constexpr double kLinearisationTolNm = 1e-3;
  EXPECT_NEAR(exact.budgets[0].standard_uncertainty / kNm,
              lin.budgets[0].standard_uncertainty / kNm, kLinearisationTolNm);
  EXPECT_NEAR(exact.budgets[0].estimate, lin.budgets[0].estimate, 1e-9);
  // Exact model: c(α_s) = −d·θ/D² and c(θ) = −d·α_s/D² are tiny but not zero; still flagged.
  EXPECT_THAT(exact.budgets[0].negligible_inputs, ElementsAre("alpha_s", "theta_bar", "Delta"));
}

TEST(GumEndGauge, SecondOrderTermsGiveAbout34nm) {
  const InputSet inputs = end_gauge_inputs();
  GumOptions options;
  options.second_order_terms = true;
  for (const bool exact_model : {false, true}) {
    const GumResult r =
        exact_model ? propagate(Model(kEndGaugeInputs, {"l"}, EndGaugeExact{}), inputs, options)
                    : propagate(Model(kEndGaugeInputs, {"l"}, EndGaugeLinear{}), inputs, options);
    const OutputBudget& b = r.budgets[0];
    // Analytic second-order terms of H.3 (GUM 5.1.2 note; H.3 is multilinear, so no third
    // derivatives): mixed second derivatives −l_s (δα with θ̄ and Δ; α_s with δθ), −θ̄
    // (l_s with δα), −α_s (l_s with δθ).
    auto u2 = [&](const char* n) { return std::pow(inputs.quantity(n).standard_uncertainty, 2); };
    const double l_s = 50.000623, theta = -0.1, alpha_s = 11.5e-6;
    const double second = l_s * l_s * u2("delta_alpha") * (u2("theta_bar") + u2("Delta")) +
                          l_s * l_s * u2("alpha_s") * u2("delta_theta") +
                          theta * theta * u2("l_s") * u2("delta_alpha") +
                          alpha_s * alpha_s * u2("l_s") * u2("delta_theta");
    const double uc = std::sqrt(end_gauge_first_order_variance(inputs) + second);
    constexpr double kAnalyticTolNm = 1e-4;  // exact model: O(α·θ) terms; linear: rounding
    EXPECT_NEAR(b.standard_uncertainty / kNm, uc / kNm, kAnalyticTolNm) << exact_model;
    // H.1.7: "u_c(l) = 34 nm" when the product term is included (published to 1 nm).
    constexpr double kPublished34TolNm = 0.5;
    EXPECT_NEAR(b.standard_uncertainty / kNm, 34.0, kPublished34TolNm);
    // The product term alone contributes 11.7 nm (H.1.7: l_s·u(δα)·u(θ)).
    constexpr double kPublished11_7TolNm = 0.05;
    EXPECT_NEAR(std::sqrt(l_s * l_s * u2("delta_alpha") * (u2("theta_bar") + u2("Delta"))) / kNm,
                11.7, kPublished11_7TolNm);
    EXPECT_NEAR(b.first_order_uncertainty / kNm, 31.7, 0.05);
    // The formula assumes normal inputs: the rectangular and arcsine ones are reported.
    EXPECT_THAT(r.summary.warnings, ::testing::Contains(HasSubstr("'delta_alpha' is rectangular")));
  }
}

// --- JCGM 100 Annex H.2: simultaneous resistance and reactance measurement ----------------------
// Table H.2: five simultaneous readings of V (V), I (mA), φ (rad). Golden values: Table H.2
// (means, s(q̄), correlations) and Table H.3 (R, X, Z, their u and correlations), which the GUM
// prints to 3 or 4 significant digits.
TEST(GumSimultaneousObservations, ReproducesAnnexH2) {
  const std::vector<std::vector<double>> readings = {
      {5.007, 4.994, 5.005, 4.990, 4.999},
      {19.663e-3, 19.639e-3, 19.640e-3, 19.685e-3, 19.678e-3},
      {1.0456, 1.0438, 1.0468, 1.0428, 1.0433}};
  const JointInput vip = from_joint_observations("V_I_phi", {"V", "I", "phi"}, readings);
  EXPECT_EQ(vip.dof, 4.0);  // ν = n − 1
  InputSet inputs;
  inputs.add(vip);
  EXPECT_NEAR(inputs.quantity("V").standard_uncertainty, 0.0032, 0.00005);
  EXPECT_NEAR(inputs.quantity("I").standard_uncertainty, 0.0095e-3, 0.00005e-3);
  EXPECT_NEAR(inputs.quantity("phi").standard_uncertainty, 0.00075, 0.000005);

  const Model model({"V", "I", "phi"}, {"R", "X", "Z"}, [](const auto* x, auto* y) {
    using std::cos;
    using std::sin;
    y[0] = x[0] / x[1] * cos(x[2]);
    y[1] = x[0] / x[1] * sin(x[2]);
    y[2] = x[0] / x[1];
    return true;
  });
  const GumResult r = propagate(model, inputs);
  constexpr double kPrinted3Decimals = 0.0005;  // Table H.3 prints R, X, Z to 1 mΩ
  EXPECT_NEAR(r.output_estimates(0), 127.732, kPrinted3Decimals);
  EXPECT_NEAR(r.output_estimates(1), 219.847, kPrinted3Decimals);
  EXPECT_NEAR(r.output_estimates(2), 254.260, kPrinted3Decimals);
  EXPECT_NEAR(r.budgets[0].standard_uncertainty, 0.071, kPrinted3Decimals);
  EXPECT_NEAR(r.budgets[1].standard_uncertainty, 0.295, 0.001);  // 0.2956: GUM truncates
  EXPECT_NEAR(r.budgets[2].standard_uncertainty, 0.236, kPrinted3Decimals);
  EXPECT_NEAR(r.output_correlation(0, 1), -0.588, kPrinted3Decimals);
  EXPECT_NEAR(r.output_correlation(0, 2), -0.485, kPrinted3Decimals);
  EXPECT_NEAR(r.output_correlation(1, 2), 0.993, kPrinted3Decimals);

  // Budget of R: cross terms listed for the three correlated pairs, shares sum to 1.
  const OutputBudget& b = r.budgets[0];
  ASSERT_EQ(b.cross_terms.size(), 3u);
  EXPECT_EQ(b.cross_terms[0].input_a, "V");
  EXPECT_EQ(b.cross_terms[0].input_b, "I");
  EXPECT_NEAR(b.cross_terms[0].correlation, -0.36, 0.005);  // Table H.2: r(V̄, Ī) = −0.36
  double share = 0.0;
  for (const auto& e : b.entries) share += e.variance_share;
  for (const auto& c : b.cross_terms) share += c.variance_share;
  constexpr double kShareSumTol = 1e-12;
  EXPECT_NEAR(share, 1.0, kShareSumTol);
  // One correlated group with ν = 4 for every input: ν_eff = 4 exactly.
  EXPECT_NEAR(b.effective_dof, 4.0, 1e-12);
}

// --- Derivatives
// ---------------------------------------------------------------------------------- Ten inputs
// (two Jet chunks of 8), three outputs with trigonometric, exponential and root terms.
struct TenInputModel {
  template <typename T>
  bool operator()(const T* x, T* y) const {
    using std::exp;
    using std::log;
    using std::sin;
    using std::sqrt;
    T s = T(0.0);
    for (int i = 0; i < 10; ++i) s += sin(x[i]) * x[(i + 1) % 10];
    y[0] = s;
    y[1] = exp(x[0] * x[9]) / (T(1.0) + x[5] * x[5]);
    y[2] = sqrt(x[3] * x[3] + x[7] * x[7]) * log(x[8]);
    return true;
  }
};

Eigen::VectorXd ten_input_point() {
  Eigen::VectorXd x(10);
  x << 0.3, -1.2, 0.7, 2.0, 0.1, -0.4, 1.5, 0.9, 2.5, -0.6;
  return x;
}

std::vector<std::string> numbered(const char* prefix, int n) {
  std::vector<std::string> names;
  for (int i = 0; i < n; ++i) names.push_back(prefix + std::to_string(i));
  return names;
}

TEST(ModelDerivatives, AutomaticJacobianMatchesAnalyticAndCentralDifferences) {
  const Model model(numbered("x", 10), {"a", "b", "c"}, TenInputModel{});
  const Eigen::VectorXd x = ten_input_point();
  const Eigen::MatrixXd ad = model.jacobian_automatic(x);
  // Analytic entries.
  constexpr double kAnalyticTol = 1e-13;
  EXPECT_NEAR(ad(0, 0), std::cos(x(0)) * x(1) + std::sin(x(9)), kAnalyticTol);
  EXPECT_NEAR(ad(1, 9), x(0) * std::exp(x(0) * x(9)) / (1 + x(5) * x(5)), kAnalyticTol);
  EXPECT_NEAR(ad(2, 8), std::hypot(x(3), x(7)) / x(8), kAnalyticTol);
  EXPECT_EQ(ad(1, 3), 0.0);
  // Central differences with h = ∛ε·max(|x|, 1): error O(h²·f''') + O(ε/h) ≈ 1e-10 here.
  const Eigen::MatrixXd fd = model.jacobian_central_difference(x, Eigen::VectorXd::Ones(10));
  constexpr double kCentralDifferenceTol = 1e-8;
  EXPECT_LT((ad - fd).cwiseAbs().maxCoeff(), kCentralDifferenceTol);
}

TEST(ModelDerivatives, NestedJetHessianMatchesAnalytic) {
  const Model model(numbered("x", 10), {"a", "b", "c"}, TenInputModel{});
  const Eigen::VectorXd x = ten_input_point();
  const auto h = model.hessians_automatic(x);
  constexpr double kAnalyticTol = 1e-12;
  // a = Σ sin(x_i)·x_{i+1}: ∂²a/∂x_i² = −sin(x_i)·x_{i+1}; ∂²a/∂x_i∂x_{i+1} = cos(x_i).
  EXPECT_NEAR(h[0](2, 2), -std::sin(x(2)) * x(3), kAnalyticTol);
  EXPECT_NEAR(h[0](8, 9), std::cos(x(8)), kAnalyticTol);  // crosses the chunk boundary
  EXPECT_NEAR(h[0](9, 8), std::cos(x(8)), kAnalyticTol);
  EXPECT_NEAR(h[0](9, 0), std::cos(x(9)), kAnalyticTol);
  EXPECT_EQ(h[0](1, 5), 0.0);
  // b = exp(x0·x9)/(1 + x5²): ∂²b/∂x0∂x9 = (1 + x0·x9)·exp(x0·x9)/(1 + x5²).
  EXPECT_NEAR(h[1](0, 9), (1 + x(0) * x(9)) * std::exp(x(0) * x(9)) / (1 + x(5) * x(5)),
              kAnalyticTol);
  // Symmetric.
  for (int k = 0; k < 3; ++k) EXPECT_LT((h[k] - h[k].transpose()).cwiseAbs().maxCoeff(), 1e-14);
}

TEST(GumOptionsTest, CentralDifferencesCrossCheckAgreesWithAutomatic) {
  InputSet inputs;
  const Eigen::VectorXd x = ten_input_point();
  for (int i = 0; i < 10; ++i) inputs.add(normal_input("x" + std::to_string(i), x(i), 0.01));
  const Model model(numbered("x", 10), {"a", "b", "c"}, TenInputModel{});
  GumOptions options;
  options.jacobian = JacobianMethod::kCentralDifference;
  options.cross_check_jacobian = true;
  const GumResult r = propagate(model, inputs, options);
  EXPECT_EQ(r.summary.jacobian_method, "central_difference");
  EXPECT_TRUE(r.summary.jacobian_cross_checked);
  EXPECT_LT(r.summary.jacobian_max_difference, options.jacobian_cross_check_tolerance);
  EXPECT_THAT(r.summary.warnings, ::testing::Not(::testing::Contains(HasSubstr("Jacobians"))));
  // b depends on x0, x5, x9 only: the other seven inputs are listed as independent (zero
  // gradient and Hessian row), not flagged as hidden from first order.
  EXPECT_TRUE(r.budgets[1].negligible_inputs.empty());
  int independent = 0;
  for (const BudgetEntry& e : r.budgets[1].entries) independent += e.independent ? 1 : 0;
  EXPECT_EQ(independent, 7);
  EXPECT_FALSE(r.budgets[1].entries[0].independent);  // x0
  EXPECT_THAT(r.summary.warnings, ::testing::Not(::testing::Contains(HasSubstr("sensitivity"))));
}

// y = x0³ + x1 at x0 = 0: gradient and Hessian row of x0 are 0, but y does depend on x0, so x0
// stays flagged (not "independent").
struct CubeModel {
  template <typename T>
  bool operator()(const T* x, T* y) const {
    y[0] = x[0] * x[0] * x[0] + x[1];
    return true;
  }
};

TEST(GumBudget, ZeroGradientAndHessianStillFlagsAnInputTheOutputDependsOn) {
  InputSet inputs;
  inputs.add(normal_input("x0", 0.0, 0.1));
  inputs.add(normal_input("x1", 1.0, 0.01));
  const GumResult r = propagate(Model({"x0", "x1"}, {"y"}, CubeModel{}), inputs);
  EXPECT_FALSE(r.budgets[0].entries[0].independent);
  EXPECT_TRUE(r.budgets[0].entries[0].negligible_first_order);
  EXPECT_THAT(r.budgets[0].negligible_inputs, ElementsAre("x0"));
}

// --- Degrees of freedom and coverage factors -----------------------------------------------------
TEST(CoverageFactor, StudentTAndNormalQuantiles) {
  // GUM Table G.2 (to the 3 decimals printed there) and the normal quantiles 1.960, 2.576.
  constexpr double kTableTol = 0.0005;
  EXPECT_NEAR(coverage_factor(0.95, 1), 12.71, 0.005);
  EXPECT_NEAR(coverage_factor(0.95, 10), 2.228, kTableTol);
  EXPECT_NEAR(coverage_factor(0.99, 16), 2.921, kTableTol);
  EXPECT_NEAR(coverage_factor(0.95, kInfiniteDof), 1.960, kTableTol);
  EXPECT_NEAR(coverage_factor(0.99, kInfiniteDof), 2.576, kTableTol);
  EXPECT_THROW((void)coverage_factor(0.95, 0.0), InputError);
  EXPECT_THROW((void)coverage_factor(1.0, 5.0), InputError);
}

TEST(CoverageFactor, CorrelatedInputsFormOneConservativeGroup) {
  // y = a + b with r(a, b) = 0.5, u = 1 each, ν_a = 5, ν_b = 20: the group's variance is
  // 1 + 1 + 2·0.5 = 3, its ν is the smaller one (gum.h), so ν_eff = 3²/(3²/5) = 5.
  InputSet inputs;
  inputs.add(normal_input("a", 0.0, 1.0, 5));
  inputs.add(normal_input("b", 0.0, 1.0, 20));
  inputs.add(normal_input("c", 0.0, 0.0));
  inputs.set_correlation("a", "b", 0.5);
  const Model model({"a", "b", "c"}, {"y"}, [](const auto* x, auto* y) {
    y[0] = x[0] + x[1] + x[2];
    return true;
  });
  GumOptions options;
  options.dof_rounding = DofRounding::kNone;
  const GumResult r = propagate(model, inputs, options);
  EXPECT_NEAR(r.budgets[0].standard_uncertainty, std::sqrt(3.0), 1e-15);
  EXPECT_NEAR(r.budgets[0].effective_dof, 5.0, 1e-12);
  EXPECT_NEAR(r.budgets[0].coverage_factor, coverage_factor(0.95, 5.0), 1e-15);
  ASSERT_EQ(r.budgets[0].cross_terms.size(), 1u);
  EXPECT_NEAR(r.budgets[0].cross_terms[0].value, 1.0, 1e-15);  // 2·1·1·0.5
  EXPECT_NEAR(r.budgets[0].cross_terms[0].variance_share, 1.0 / 3.0, 1e-15);
  // c has u = 0: not flagged (nothing to see).
  EXPECT_TRUE(r.budgets[0].negligible_inputs.empty());
  // Second-order terms need uncorrelated inputs.
  options.second_order_terms = true;
  try {
    (void)propagate(model, inputs, options);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("'a' and 'b' are correlated"));
  }
}

}  // namespace
}  // namespace tracemet::uncertainty
