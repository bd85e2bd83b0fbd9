// The checks derived from evaluation results (evaluate/verification_checks.h) on synthetic
// results: the linearity's U as a simultaneous bound (against analytic bounds), and the
// sphere-spacing outcome (value, U, zone, invalid results, a result of the wrong kind).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <boost/math/distributions/normal.hpp>
#include <cmath>

#include "core/error.h"
#include "evaluate/verification_checks.h"
#include "evaluate/verification_plan.h"

namespace tracemet {
namespace {

// The seeded Monte Carlo bound scatters by ~0.5 % (20000 draws); 2 % covers it.
constexpr double kBoundRelTol = 0.02;

double normal_quantile(double p) { return boost::math::quantile(boost::math::normal(), p); }

// A step result with certified heights `c`, measured `h` and independent errors of standard
// uncertainty `u` each (the GUM output covariance of error.*).
Json step_result(const std::vector<double>& c, const std::vector<double>& h, double u, bool valid) {
  Json steps = Json::array(), names = Json::array();
  const int n = static_cast<int>(c.size());
  Json cov = Json::array();
  for (int i = 0; i < n; ++i) {
    const std::string name = "L" + std::to_string(i + 1);
    steps.push_back({{"name", name}, {"certified_mm", c[i]}, {"height_mm", h[i]},
                     {"error_mm", h[i] - c[i]}, {"U_error_mm", 2 * u}, {"k_error", 2.0}, {"en", 0.1}});
    names.push_back("error." + name);
    Json row = Json::array();
    for (int j = 0; j < n; ++j) row.push_back(i == j ? u * u : 0.0);
    cov.push_back(row);
  }
  return {{"summary", {{"valid", valid}}},
          {"steps", steps},
          {"linearity",
           {{"computed", true}, {"full_scale_mm", c.back()}, {"max_deviation_mm", 1e-5},
            {"linearity_percent", 1e-5 / c.back() * 100}, {"slope", 1.0}, {"intercept_mm", 0.0}}},
          {"gum", {{"output_names", names}, {"output_covariance", cov}}}};
}

PlanCheck linearity_check() {
  PlanCheck c;
  c.id = "linearity";
  c.kind = CheckKind::kLinearity;
  c.mpe = 0.1;
  c.mpe_is_percent = true;
  c.tolerance = mpe_tolerance_zone(c.kind, c.mpe);
  return c;
}

TEST(VerificationChecks, LinearityUIsTheSimultaneousBoundOfTheDeviations) {
  constexpr double kU = 1e-4;  // mm
  const std::vector<double> c = {0.02, 0.07, 0.17, 0.47};
  const Json r = step_result(c, c, kU, true);
  const std::vector<CheckOutcome> o = step_check_outcomes(r, linearity_check(), "plan", "r.json");
  ASSERT_EQ(o.size(), 1u);
  const double U = o[0].record.expanded_uncertainty_mm;
  // The deviations Δ = (I − P)E of the 5 levels (the reference's E = 0) have the covariance
  // u²(I − P) D (I − P)ᵀ, D = diag(0, 1, 1, 1, 1). Bounds for U, the 0.95-quantile of max|Δ_i|:
  //   below: no smaller than the largest single component's 1.96σ_i;
  //   above: Šidák, P(max|Δ_i| ≤ c) ≥ Π P(|Δ_i| ≤ c), so U ≤ σ_max·Φ⁻¹((1 + 0.95^(1/5)) / 2).
  Eigen::MatrixXd x(5, 2);
  x.col(0).setOnes();
  x.col(1) << 0.0, c[0], c[1], c[2], c[3];
  const Eigen::MatrixXd p = x * (x.transpose() * x).inverse() * x.transpose();
  const Eigen::MatrixXd rm = Eigen::MatrixXd::Identity(5, 5) - p;
  Eigen::VectorXd d = Eigen::VectorXd::Ones(5);
  d[0] = 0.0;
  const Eigen::MatrixXd v = kU * kU * rm * d.asDiagonal() * rm.transpose();
  const double sigma_max = v.diagonal().cwiseSqrt().maxCoeff();
  const double lower = normal_quantile(0.975) * sigma_max;
  const double upper = normal_quantile(0.5 * (1.0 + std::pow(0.95, 1.0 / 5.0))) * sigma_max;
  std::printf("U %.4g mm, bounds [%.4g, %.4g], k recorded %.3f\n", U, lower, upper,
              o[0].record.coverage_factor);
  EXPECT_GT(U, lower * (1 - kBoundRelTol));
  EXPECT_LT(U, upper * (1 + kBoundRelTol));
  // k = U / σ_max lies between the same two factors.
  EXPECT_NEAR(o[0].record.coverage_factor, U / sigma_max, 1e-12);
  EXPECT_GT(o[0].record.coverage_factor, normal_quantile(0.975) * (1 - kBoundRelTol));
  // Zone [0, 0.1 % of 470 µm].
  EXPECT_EQ(o[0].record.mpe_zone_mm.lower, 0.0);
  EXPECT_NEAR(o[0].record.mpe_zone_mm.upper, 0.47e-3, 1e-15);
  // Deterministic: the same result gives the same U.
  EXPECT_EQ(step_check_outcomes(r, linearity_check(), "plan", "r.json")[0].record.expanded_uncertainty_mm, U);
}

Json sphere_result(double error_mm, double U_mm, bool valid, const std::string& quantity) {
  return {{"summary", {{"valid", valid}}},
          {"result",
           {{"quantity", quantity}, {"error_mm", error_mm}, {"U_error_mm", U_mm}, {"k_error", 1.96},
            {"en", 0.2}, {"certified_mm", 8.8}, {"value_mm", 8.8 + error_mm}}}};
}

PlanCheck spacing_check() {
  PlanCheck c;
  c.id = "sphere_spacing";
  c.kind = CheckKind::kSphereSpacing;
  c.mpe = 2e-3;
  c.tolerance = mpe_tolerance_zone(c.kind, c.mpe);
  return c;
}

TEST(VerificationChecks, SphereSpacingOutcome) {
  const auto pass = sphere_check_outcomes(sphere_result(-0.06e-3, 0.3e-3, true, "centre_distance"),
                                          spacing_check(), "plan", "s.json");
  ASSERT_EQ(pass.size(), 1u);
  EXPECT_EQ(pass[0].record.check_id, "sphere_spacing");
  EXPECT_EQ(pass[0].record.verdict, Verdict::kPass);
  EXPECT_EQ(pass[0].record.value_mm, -0.06e-3);
  EXPECT_EQ(pass[0].record.expanded_uncertainty_mm, 0.3e-3);
  EXPECT_EQ(pass[0].record.mpe_zone_mm.lower, -2e-3);
  // Guard-banded: |SD| + U > MPE but |SD| − U < MPE is inconclusive; beyond MPE + U a fail.
  EXPECT_EQ(sphere_check_outcomes(sphere_result(-1.9e-3, 0.3e-3, true, "centre_distance"),
                                  spacing_check(), "p", "s")[0].record.verdict,
            Verdict::kInconclusive);
  EXPECT_EQ(sphere_check_outcomes(sphere_result(-5.8e-3, 0.3e-3, true, "centre_distance"),
                                  spacing_check(), "p", "s")[0].record.verdict,
            Verdict::kFail);
  // An invalid result is never a pass, nor a fail.
  const auto invalid = sphere_check_outcomes(sphere_result(-5.8e-3, 0.3e-3, false, "centre_distance"),
                                             spacing_check(), "p", "s");
  EXPECT_EQ(invalid[0].record.verdict, Verdict::kInconclusive);
  EXPECT_NE(invalid[0].reason.find("not valid"), std::string::npos);
  // A sphere's result (a diameter) for a spacing check, and a step check kind.
  EXPECT_THROW((void)sphere_check_outcomes(sphere_result(0, 1e-4, true, "diameter"), spacing_check(),
                                           "p", "s"),
               InputError);
  EXPECT_THROW((void)sphere_check_outcomes(sphere_result(0, 1e-4, true, "centre_distance"),
                                           linearity_check(), "p", "s"),
               InputError);
}

}  // namespace
}  // namespace tracemet
