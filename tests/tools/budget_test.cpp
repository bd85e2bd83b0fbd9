// tracemet budget end to end: the shipped GUM H.1 model file (JCGM 100 Annex H.1) through the
// program gives the engine's numbers (tests/uncertainty/gum_test.cpp) and the analytic budget,
// first and second order; --mc adds a reproducible Monte Carlo result and the JCGM 101 §8
// validation; JCGM 101 §9.2 (four rectangular inputs) gives MC ±3.88 against GUM ±3.92; bad
// input is "error: <file>: <field>: ..." with its documented exit code and no output file.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/file_util.h"
#include "core/json_reader.h"
#include "core/sha256.h"
#include "test_util.h"
#include "tools/cli_run.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;
using test::RunResult;
using ::testing::HasSubstr;

constexpr double kNm = 1e-6;  // 1 nm in mm

std::string example() {
  return (fs::path(TRACEMET_SOURCE_DIR) / "docs" / "examples" / "gum_h1_end_gauge.json").string();
}

RunResult run(const std::string& args, const fs::path& scratch) {
  return test::run_tracemet(args, scratch);
}

// --- Analytic budget of GUM H.1 with the linearised model H.3 (inputs H.1.3) --------------------
constexpr double kLs = 50.000623, kThetaBar = -0.1, kAlphaS = 11.5e-6;
const double kU2Ls = std::pow(25 * kNm, 2), kU2D0 = std::pow(5.8 * kNm, 2),
             kU2D1 = std::pow(3.9 * kNm, 2), kU2D2 = std::pow(6.7 * kNm, 2);
const double kU2DeltaAlpha = 1e-12 / 3.0;           // rectangular ±1e-6 /°C
const double kU2DeltaTheta = 0.05 * 0.05 / 3.0;     // rectangular ±0.05 °C
const double kU2AlphaS = 4e-12 / 3.0;               // rectangular ±2e-6 /°C
const double kU2Theta = 0.2 * 0.2 + 0.5 * 0.5 / 2;  // θ̄ (normal) + Δ (arcsine ±0.5 °C)

// Contributions c_i·u(x_i) and ν_i of the six inputs that first order sees (H.1.4, Table H.1).
struct Contribution {
  double variance, dof;
};
std::vector<Contribution> first_order_contributions() {
  return {{kU2Ls, 18},
          {kU2D0, 24},
          {kU2D1, 5},
          {kU2D2, 8},
          {kLs * kLs * kThetaBar * kThetaBar * kU2DeltaAlpha, 50},
          {kLs * kLs * kAlphaS * kAlphaS * kU2DeltaTheta, 2}};
}
double first_order_uc() {
  double v = 0.0;
  for (const Contribution& c : first_order_contributions()) v += c.variance;
  return std::sqrt(v);
}
double welch_satterthwaite_dof() {
  double denominator = 0.0;
  for (const Contribution& c : first_order_contributions())
    denominator += c.variance * c.variance / c.dof;
  return std::pow(first_order_uc(), 4) / denominator;
}
// Variance of H.3 itself: y = l_s(1 − A) + d with A = δα·θ + α_s·δθ, E[A] = 0 and independent
// inputs, so Var y = u²(l_s) + u²(d) + (l_s² + u²(l_s))·Var A,
// Var A = u²(δα)(θ̄² + u²(θ)) + u²(δθ)(α_s² + u²(α_s)). Exact for any input shapes; the GUM's
// second-order formula (multilinear model) gives the same to 1e-15 relative.
double exact_uc() {
  const double var_a = kU2DeltaAlpha * (kThetaBar * kThetaBar + kU2Theta) +
                       kU2DeltaTheta * (kAlphaS * kAlphaS + kU2AlphaS);
  return std::sqrt(kU2Ls + kU2D0 + kU2D1 + kU2D2 + (kLs * kLs + kU2Ls) * var_a);
}

const Json& budget_of(const Json& result) { return result.at("gum").at("budgets").at(0); }

TEST(BudgetCli, EndGaugeReproducesAnnexH1At99Percent) {
  const fs::path dir = test::scratch_dir();
  const fs::path out = dir / "budget.json";
  const RunResult r = run("budget " + example() + " --coverage 0.99 --out " + out.string(), dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::printf("%s", r.out.c_str());
  const Json j = read_json_file(out.string());
  EXPECT_EQ(j.at("schema"), "tracemet.budget/1");
  EXPECT_EQ(j.at("model").at("file"), example());
  EXPECT_EQ(j.at("model").at("sha256"), sha256_file_hex(example()));
  EXPECT_EQ(j.at("model").at("outputs").at("l").at("unit"), "mm");
  EXPECT_EQ(j.at("gum").at("schema"), "tracemet.gum_result/1");
  EXPECT_TRUE(j.at("monte_carlo").is_null());
  const Json& b = budget_of(j);

  const double uc = b.at("standard_uncertainty").get<double>();
  const double dof = b.at("effective_dof").get<double>();
  const double k = b.at("coverage_factor").get<double>();
  const double big_u = b.at("expanded_uncertainty").get<double>();
  // Against the analytic budget above: the Jacobian is exact (automatic differentiation), so
  // only rounding separates them.
  constexpr double kAnalyticRelTol = 1e-10;
  EXPECT_NEAR(uc, first_order_uc(), kAnalyticRelTol * first_order_uc());
  EXPECT_NEAR(dof, welch_satterthwaite_dof(), kAnalyticRelTol * welch_satterthwaite_dof());
  // The engine test's values (unrounded): u_c = 31.66 nm, ν_eff = 16.75, k = 2.9208,
  // U_99 = 92.48 nm; and the GUM's published ones: 31.7 nm (32 nm), 16.7 (→ 16), 2.92, 93 nm.
  constexpr double kUnroundedTolNm = 0.005;   // 31.66 and 92.48 are stated to 0.01 nm
  constexpr double kUnroundedDofTol = 0.005;  // 16.75 stated to 2 decimals
  constexpr double kTTableTol = 5e-5;         // t_0.995(16) = 2.9208 to 4 decimals
  constexpr double kPublished31_7TolNm = 0.05;
  constexpr double kPublishedDofTol = 0.1;  // GUM's ν from contributions rounded to 0.1 nm
  constexpr double kPublished93TolNm = 1.0;
  EXPECT_NEAR(b.at("estimate").get<double>(), 50.000838, 1e-12);
  EXPECT_NEAR(uc / kNm, 31.66, kUnroundedTolNm);
  EXPECT_NEAR(uc / kNm, 31.7, kPublished31_7TolNm);
  EXPECT_NEAR(dof, 16.75, kUnroundedDofTol);
  EXPECT_NEAR(dof, 16.7, kPublishedDofTol);
  EXPECT_EQ(b.at("coverage_dof").get<double>(), 16.0);
  EXPECT_NEAR(k, 2.9208, kTTableTol);
  EXPECT_NEAR(big_u / kNm, 92.48, kUnroundedTolNm);
  EXPECT_NEAR(big_u / kNm, 93.0, kPublished93TolNm);
  EXPECT_EQ(b.at("negligible_inputs"), Json({"Delta", "alpha_s", "theta_bar"}));

  // The table: the summary line, largest contribution first (l_s 62 %, then δθ 27 %), flags.
  EXPECT_THAT(r.out, HasSubstr("output l [mm] (GUM, first order)"));
  EXPECT_THAT(r.out, HasSubstr("nu_eff = 16.75  k = 2.9208 (p = 0.99, nu = 16)  U = 9.2483e-05"));
  EXPECT_LT(r.out.find("\n  l_s "), r.out.find("\n  delta_theta "));
  EXPECT_LT(r.out.find("\n  delta_theta "), r.out.find("\n  d2 "));
  EXPECT_THAT(r.out, HasSubstr("62.34%"));
  EXPECT_THAT(r.out, HasSubstr("flagged (u > 0 but no first-order contribution; see --second-order "
                               "or --mc): Delta alpha_s theta_bar"));
  EXPECT_THAT(r.out,
              HasSubstr("intermediates at the estimates: d = 0.000215 mm, theta = -0.1 degC"));
}

TEST(BudgetCli, EndGaugeSecondOrderTermsGiveAbout34nm) {
  const fs::path dir = test::scratch_dir();
  const fs::path out = dir / "budget.json";
  const RunResult r = run("budget " + example() + " --second-order --out " + out.string(), dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json j = read_json_file(out.string());
  const Json& b = budget_of(j);
  const double uc = b.at("standard_uncertainty").get<double>();
  // H.3 is multilinear, so its second-order u_c is the exact standard deviation (exact_uc());
  // GUM H.1.7: "34 nm" (published to 1 nm); the engine test: 33.81 nm.
  constexpr double kSecondOrderRelTol = 1e-9;  // the formula drops u²(l_s)u²(δα)u²(θ) ~ 1e-15
  constexpr double kPublished34TolNm = 0.5;
  constexpr double kUnroundedTolNm = 0.005;
  EXPECT_NEAR(uc, exact_uc(), kSecondOrderRelTol * exact_uc());
  EXPECT_NEAR(uc / kNm, 34.0, kPublished34TolNm);
  EXPECT_NEAR(uc / kNm, 33.81, kUnroundedTolNm);
  EXPECT_NEAR(b.at("first_order_uncertainty").get<double>() / kNm, 31.66, kUnroundedTolNm);
  EXPECT_THAT(r.out, HasSubstr("(GUM, with second-order terms)"));
  EXPECT_TRUE(j.at("gum").at("options").at("second_order_terms"));
}

TEST(BudgetCli, EndGaugeMonteCarloIsReproducibleAndGivesAVerdict) {
  const fs::path dir = test::scratch_dir();
  const std::string seed = std::to_string(test::seed_from_test_name());
  const std::string args = "budget " + example() + " --coverage 0.99 --mc 200000 --seed " + seed;
  const RunResult r = run(args + " --out " + (dir / "a.json").string(), dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::printf("%s", r.out.c_str());
  const Json j = read_json_file((dir / "a.json").string());
  const Json& mc = j.at("monte_carlo");
  EXPECT_EQ(mc.at("schema"), "tracemet.monte_carlo_result/1");
  EXPECT_EQ(mc.at("summary").at("trials"), 200000);
  EXPECT_TRUE(mc.at("summary").at("converged"));
  EXPECT_EQ(mc.at("options").at("seed").get<std::uint64_t>(), test::seed_from_test_name());
  const Json& y = mc.at("outputs").at(0);
  // Monte Carlo propagates the distributions through the model itself, so its u is the exact
  // standard deviation of H.3 (33.81 nm), not the first-order 31.66 nm. The standard error of a
  // sample standard deviation is u·√((κ − 1)/(4M)); κ ≤ 5 for this output (a sum dominated by
  // normal terms plus products of bounded ones) gives ≤ u/√M = 0.076 nm at M = 2e5.
  constexpr double kMcUncertaintyTolNm = 4 * 0.076;  // 4 standard errors
  EXPECT_NEAR(y.at("standard_uncertainty").get<double>() / kNm, exact_uc() / kNm,
              kMcUncertaintyTolNm);
  constexpr double kMcMeanTolNm = 4 * 34.0 / 447.0;  // 4 standard errors of the mean, u/√M
  EXPECT_NEAR((y.at("estimate").get<double>() - 50.000838) / kNm, 0.0, kMcMeanTolNm);

  // JCGM 101 §8 with n_dig = 2: u_c = 32 nm → δ = 0.5 nm (§7.9.2). The first-order interval
  // (k = 2.92 from ν_eff = 16, u_c = 31.66 nm) is wider than the Monte Carlo one by several nm,
  // far more than δ: the GUM result is not validated, and the verdict says so.
  const Json& v = j.at("validation").at(0);
  constexpr double kDelta = 0.5 * kNm;
  EXPECT_DOUBLE_EQ(v.at("numerical_tolerance").get<double>(), kDelta);
  const double d_low = v.at("d_low").get<double>(), d_high = v.at("d_high").get<double>();
  EXPECT_EQ(v.at("passed").get<bool>(), d_low <= kDelta && d_high <= kDelta);
  EXPECT_GT(std::min(d_low, d_high), 4 * kDelta);
  EXPECT_FALSE(v.at("passed").get<bool>());
  EXPECT_THAT(r.out, HasSubstr("validation of the GUM (JCGM 101 8, n_dig = 2): delta = 5e-07"));
  EXPECT_THAT(r.out, HasSubstr(": not validated"));

  // The same seed gives a byte-identical budget file (DESIGN.md: randomness is seeded).
  const RunResult again = run(args + " --out " + (dir / "b.json").string(), dir);
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(read_file((dir / "a.json").string()), read_file((dir / "b.json").string()));
}

TEST(BudgetCli, AdaptiveMonteCarloConverges) {
  const fs::path dir = test::scratch_dir();
  const RunResult r =
      run("budget " + example() + " --mc adaptive --seed " +
              std::to_string(test::seed_from_test_name()) + " --out " + (dir / "b.json").string(),
          dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json j = read_json_file((dir / "b.json").string());
  const Json& s = j.at("monte_carlo").at("summary");
  EXPECT_TRUE(s.at("converged"));
  // JCGM 101 §7.9.4: blocks of max(⌈100/(1 − p)⌉, 10⁴) = 10⁴ trials at p = 0.95.
  EXPECT_EQ(s.at("block_trials"), 10000);
  EXPECT_EQ(s.at("trials").get<long long>(), 10000LL * s.at("blocks").get<long long>());
  EXPECT_TRUE(j.at("monte_carlo").at("options").at("adaptive"));
  EXPECT_EQ(j.at("validation").size(), 1u);
  EXPECT_THAT(r.out, HasSubstr("Monte Carlo (JCGM 101), adaptive"));
}

// P(S ≤ s) for S = X1 + X2 + X3 + X4, each rectangular with u = 1 (half-width √3): the Irwin–Hall
// distribution of four uniforms, inverted by bisection (as tests/uncertainty/monte_carlo_test.cpp).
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

TEST(BudgetCli, Jcgm101AdditiveModelWithRectangularInputs) {
  // JCGM 101 §9.2.3, Table 3: Y = X1 + X2 + X3 + X4, each rectangular with u = 1: GUM ±3.92,
  // Monte Carlo ±3.88 (Irwin–Hall: 3.8794).
  const fs::path dir = test::scratch_dir();
  Json model = {{"schema", "tracemet.budget_model/1"},
                {"description", "JCGM 101 9.2.3"},
                {"inputs", Json::object()},
                {"outputs", {{"Y", {{"expression", "X1 + X2 + X3 + X4"}}}}}};
  for (const char* x : {"X1", "X2", "X3", "X4"})
    model["inputs"][x] = {
        {"estimate", 0.0}, {"half_width", std::sqrt(3.0)}, {"distribution", "rectangular"}};
  write_file_atomic((dir / "additive.json").string(), dump_json(model));
  const RunResult r =
      run("budget " + (dir / "additive.json").string() + " --mc 1e6 --seed " +
              std::to_string(test::seed_from_test_name()) + " --out " + (dir / "b.json").string(),
          dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::printf("%s", r.out.c_str());
  const Json j = read_json_file((dir / "b.json").string());
  const double gum_u = budget_of(j).at("expanded_uncertainty").get<double>();
  constexpr double kPrintedTol = 0.005;  // Table 3 prints two decimals
  EXPECT_NEAR(gum_u, 3.92, kPrintedTol);
  EXPECT_NEAR(gum_u, 2.0 * 1.959963984540054, 1e-12);  // 2·z_0.975 with u_c = 2, ν = ∞

  const Json& y = j.at("monte_carlo").at("outputs").at(0);
  const double low = y.at("symmetric_interval").at(0).get<double>();
  const double high = y.at("symmetric_interval").at(1).get<double>();
  const double exact = irwin_hall4_quantile(0.975);
  // Standard error of a 2.5 % quantile at M = 1e6 ≈ 0.005 (tests/uncertainty/monte_carlo_test.cpp).
  constexpr double kEndpointTol1e6 = 0.021;  // 4 standard errors
  EXPECT_NEAR(exact, 3.88, kPrintedTol);
  EXPECT_NEAR(low, -exact, kEndpointTol1e6);
  EXPECT_NEAR(high, exact, kEndpointTol1e6);
  EXPECT_NEAR(0.5 * (high - low), 3.88, kPrintedTol + kEndpointTol1e6);
  // §8: d_low, d_high ≈ 3.92 − 3.88 against δ = 0.05 (n_dig = 2).
  const Json& v = j.at("validation").at(0);
  EXPECT_DOUBLE_EQ(v.at("numerical_tolerance").get<double>(), 0.05);
  EXPECT_NEAR(v.at("d_low").get<double>(), gum_u - exact, kEndpointTol1e6);
  EXPECT_NEAR(v.at("d_high").get<double>(), gum_u - exact, kEndpointTol1e6);
  EXPECT_EQ(v.at("passed").get<bool>(),
            v.at("d_low").get<double>() <= 0.05 && v.at("d_high").get<double>() <= 0.05);
}

// A valid small model to damage: y = 2·x.
Json small_model() {
  return {{"schema", "tracemet.budget_model/1"},
          {"inputs", {{"x", {{"estimate", 1.0}, {"standard_uncertainty", 0.1}}}}},
          {"outputs", {{"y", {{"expression", "2 * x"}}}}}};
}

TEST(BudgetCli, BadInputIsAClearErrorWithItsExitCodeAndNoOutput) {
  const fs::path dir = test::scratch_dir();
  const fs::path out = dir / "budget.json";
  struct Case {
    const char* name;
    Json model;
    const char* extra_args;
    int exit_code;  // docs/formats.md: 2 usage, 3 invalid input, 4 numerical, 5 i/o
    std::string message;
  };
  std::vector<Case> cases;
  auto with = [](const std::function<void(Json&)>& edit) {
    Json j = small_model();
    edit(j);
    return j;
  };
  cases.push_back({"unknown_field", with([](Json& j) { j["ouputs"] = j["outputs"]; }), "", 3,
                   "unknown_field.json: unknown field(s) 'ouputs'"});
  cases.push_back(
      {"unknown_function", with([](Json& j) { j["outputs"]["y"]["expression"] = "2 * sqr(x)"; }),
       "", 3, "unknown_function.json: outputs.y.expression: unknown function 'sqr' at column 5"});
  cases.push_back({"undefined_name",
                   with([](Json& j) { j["outputs"]["y"]["expression"] = "2 * z"; }), "", 3,
                   "undefined_name.json: outputs.y.expression: undefined name 'z' at column 5"});
  cases.push_back(
      {"cycle", with([](Json& j) {
         j["intermediates"] = {{"a", {{"expression", "x + b"}}}, {"b", {{"expression", "2 * a"}}}};
         j["outputs"]["y"]["expression"] = "a";
       }),
       "", 3, "cycle.json: intermediates.a.expression: circular definition a -> b -> a"});
  cases.push_back({"negative_u",
                   with([](Json& j) { j["inputs"]["x"]["standard_uncertainty"] = -0.1; }), "", 3,
                   "negative_u.json: inputs.x: input 'x': standard_uncertainty must be >= 0"});
  cases.push_back({"t_without_dof", with([](Json& j) {
                     j["inputs"]["x"]["distribution"] = "student_t";
                     j["inputs"]["x"]["dof"] = 0;
                   }),
                   "", 3, "t_without_dof.json: inputs.x: input 'x': dof must be > 0"});
  cases.push_back(
      {"unknown_distribution", with([](Json& j) { j["inputs"]["x"]["distribution"] = "gauss"; }),
       "", 3, "unknown_distribution.json: inputs.x.distribution: unknown distribution 'gauss'"});
  cases.push_back({"sqrt_of_negative",
                   with([](Json& j) { j["outputs"]["y"]["expression"] = "sqrt(x - 2)"; }), "", 3,
                   "sqrt_of_negative.json: outputs.y.expression: sqrt of a negative number (-1) at "
                   "column 1, at the input estimates (x = 1)"});
  cases.push_back({"non_psd_block", with([](Json& j) {
                     j["covariance_blocks"] = {{{"name", "pq"},
                                                {"components", {"p", "q"}},
                                                {"estimates", {0.0, 0.0}},
                                                {"covariance", {{1.0, 2.0}, {2.0, 1.0}}}}};
                     j["outputs"]["y"]["expression"] = "x + p + q";
                   }),
                   "", 3,
                   "non_psd_block.json: covariance_blocks[0]: joint input 'pq': covariance is not "
                   "positive semi-definite"});
  cases.push_back(
      {"deep_nesting", with([](Json& j) {
         j["outputs"]["y"]["expression"] = std::string(50000, '(') + "x" + std::string(50000, ')');
       }),
       "", 3, "deep_nesting.json: outputs.y.expression: the expression is nested too deeply"});
  cases.push_back({"second_order_correlated", with([](Json& j) {
                     j["inputs"]["w"] = {{"estimate", 1.0}, {"standard_uncertainty", 0.1}};
                     j["correlations"] = {{{"inputs", {"x", "w"}}, {"r", 0.5}}};
                     j["outputs"]["y"]["expression"] = "x * w";
                   }),
                   "--second-order", 3,
                   "second_order_correlated.json: GumOptions.second_order_terms: the GUM 5.1.2 "
                   "formula needs uncorrelated inputs"});
  // Valid at the estimates, but Monte Carlo draws x < 0: a numerical failure on valid input.
  cases.push_back({"mc_outside_domain", with([](Json& j) {
                     j["inputs"]["x"]["standard_uncertainty"] = 1.0;
                     j["outputs"]["y"]["expression"] = "sqrt(x)";
                   }),
                   "--mc 1000", 4, "mc_outside_domain.json: Monte Carlo trial"});
  // Finite inputs whose propagated variance overflows double: numerical, not a JSON failure.
  cases.push_back({"variance_overflow", with([](Json& j) {
                     j["inputs"]["x"]["standard_uncertainty"] = 1e150;
                     j["outputs"]["y"]["expression"] = "x * 1e10";
                   }),
                   "", 4, "variance_overflow.json: output 'y': the combined variance is not finite"});
  cases.push_back({"scan_and_model", small_model(), "--scan cloud.ply", 2,
                   "budget: give either MODEL.json or --scan CLOUD.ply, not both"});
  cases.push_back({"calib_without_scan", small_model(), "--points 3", 2,
                   "budget: --points belongs to --scan CLOUD.ply"});
  cases.push_back(
      {"too_few_trials", small_model(), "--mc 5", 2, "budget: --mc N needs N in [20, "});
  cases.push_back({"bad_coverage", small_model(), "--coverage 1.5", 2, "budget: --coverage"});
  cases.push_back({"seed_without_mc", small_model(), "--seed 3", 2,
                   "budget: --seed is for the Monte Carlo run"});
  cases.push_back({"bad_trials", small_model(), "--mc lots", 2, "budget: --mc expects a number"});

  for (const Case& c : cases) {
    const fs::path model = dir / (std::string(c.name) + ".json");
    write_file_atomic(model.string(), dump_json(c.model));
    const RunResult r =
        run("budget " + model.string() + " " + c.extra_args + " --out " + out.string(), dir);
    EXPECT_EQ(r.exit_code, c.exit_code) << c.name << ": " << r.err;
    EXPECT_THAT(r.err, HasSubstr("error: ")) << c.name;
    EXPECT_THAT(r.err, HasSubstr(c.message)) << c.name;
    EXPECT_FALSE(fs::exists(out)) << c.name << ": an output was written";
  }

  // Not JSON (the position), a missing file (i/o), the output onto the input (usage).
  write_file_atomic((dir / "truncated.json").string(), "{\"schema\": \n");
  RunResult r = run("budget " + (dir / "truncated.json").string() + " --out " + out.string(), dir);
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_THAT(r.err, HasSubstr("truncated.json:2:1: invalid JSON"));
  r = run("budget " + (dir / "missing.json").string() + " --out " + out.string(), dir);
  EXPECT_EQ(r.exit_code, 5);
  EXPECT_THAT(r.err, HasSubstr("missing.json: cannot open"));
  r = run("budget " + (dir / "unknown_field.json").string() + " --out " +
              (dir / "unknown_field.json").string(),
          dir);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("would overwrite the input"));
  r = run("budget", dir);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("budget: expected one MODEL.json argument"));
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace tracemet
