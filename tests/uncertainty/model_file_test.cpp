// Budget model files (model_file.h): the shipped GUM H.1 example gives the numbers of the engine
// with a C++ functor (tests/uncertainty/gum_test.cpp) and of the analytic budget; correlations,
// covariance blocks and simultaneous observations (GUM H.2) through expressions; every kind of
// bad file is an InputError naming the file and the JSON path.
#include "uncertainty/model_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "core/error.h"
#include "core/sha256.h"
#include "gum_h1.h"

namespace tracemet::uncertainty {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

using test::kNm;

std::string example_path() {
  return (std::filesystem::path(TRACEMET_SOURCE_DIR) / "docs" / "examples" /
          "gum_h1_end_gauge.json")
      .string();
}

// --- The engine's H.1 model (gum_h1.h), to compare the model file with.
using test::end_gauge_inputs;
using test::EndGaugeLinear;

const BudgetEntry& entry(const OutputBudget& b, const std::string& input) {
  for (const BudgetEntry& e : b.entries)
    if (e.input == input) return e;
  throw std::runtime_error("no budget entry " + input);
}

TEST(ModelFileEndGauge, ShippedExampleReproducesTheEngineAndAnnexH1) {
  const BudgetModel m = read_budget_model(example_path());
  EXPECT_EQ(m.sha256, sha256_file_hex(example_path()));
  EXPECT_THAT(m.description, HasSubstr("Annex H.1"));
  // Inputs in name order (JSON objects are unordered), intermediates in dependency order.
  EXPECT_THAT(m.input_names, ElementsAre("Delta", "alpha_s", "d0", "d1", "d2", "delta_alpha",
                                         "delta_theta", "l_s", "theta_bar"));
  ASSERT_EQ(m.intermediates.size(), 2u);
  EXPECT_EQ(m.intermediates[0].name, "d");
  EXPECT_EQ(m.intermediates[1].name, "theta");
  constexpr double kSumTol = 1e-18;  // d0 + 0 + 0 and −0.1 + 0 in double: exact
  EXPECT_NEAR(m.intermediates[0].value_at_estimates, 215 * kNm, kSumTol);
  EXPECT_NEAR(m.intermediates[1].value_at_estimates, -0.1, kSumTol);
  EXPECT_EQ(m.units.at("l"), "mm");

  GumOptions options = m.gum_options;
  options.coverage_probability = 0.99;
  const GumResult file = propagate(m.model, m.inputs, options);
  const GumResult engine = propagate(Model({"l_s", "d0", "d1", "d2", "alpha_s", "theta_bar",
                                            "Delta", "delta_alpha", "delta_theta"},
                                           {"l"}, EndGaugeLinear{}),
                                     end_gauge_inputs(), options);
  const OutputBudget& b = file.budgets[0];
  const OutputBudget& e = engine.budgets[0];
  // The same model evaluated by the expression tree instead of the functor: the same operations
  // up to their order, so the same numbers to rounding.
  constexpr double kSameModelRelTol = 1e-12;
  EXPECT_NEAR(b.estimate, e.estimate, kSameModelRelTol * e.estimate);
  EXPECT_NEAR(b.standard_uncertainty, e.standard_uncertainty,
              kSameModelRelTol * e.standard_uncertainty);
  EXPECT_NEAR(b.effective_dof, e.effective_dof, kSameModelRelTol * e.effective_dof);
  EXPECT_EQ(b.coverage_factor, e.coverage_factor);
  for (const BudgetEntry& x : e.entries) {
    EXPECT_NEAR(entry(b, x.input).sensitivity, x.sensitivity,
                kSameModelRelTol * std::max(1.0, std::abs(x.sensitivity)))
        << x.input;
    EXPECT_NEAR(entry(b, x.input).standard_uncertainty, x.standard_uncertainty,
                kSameModelRelTol * x.standard_uncertainty)
        << x.input;
  }

  // Annex H.1 (the engine test's golden values): u_c = 31.66 nm unrounded (GUM 31.7 nm, 32 nm
  // as published), ν_eff = 16.75 (GUM 16.7 from rounded contributions), k = t_0.995(16) = 2.9208,
  // U_99 = 92.5 nm (GUM 93 nm from u_c rounded to 32 nm).
  constexpr double kUnroundedTolNm = 0.005;  // 31.66 and 92.48 are given to 0.01 nm
  constexpr double kDofTol = 0.005;          // 16.75 given to 2 decimals
  constexpr double kTTableTol = 5e-5;        // 2.9208 given to 4 decimals
  EXPECT_NEAR(b.estimate, 50.000838, 1e-12);
  EXPECT_NEAR(b.standard_uncertainty / kNm, 31.66, kUnroundedTolNm);
  EXPECT_NEAR(b.effective_dof, 16.75, kDofTol);
  EXPECT_EQ(b.coverage_dof, 16.0);
  EXPECT_NEAR(b.coverage_factor, 2.9208, kTTableTol);
  EXPECT_NEAR(b.expanded_uncertainty / kNm, 92.48, kUnroundedTolNm);
  EXPECT_THAT(b.negligible_inputs, ElementsAre("Delta", "alpha_s", "theta_bar"));
}

TEST(ModelFileEndGauge, SecondOrderTermsFromTheOptionsField) {
  Json j = read_json_file(example_path());
  j["options"]["second_order_terms"] = true;
  const BudgetModel m = parse_budget_model(j, "h1.json");
  EXPECT_TRUE(m.gum_options.second_order_terms);
  const GumResult r = propagate(m.model, m.inputs, m.gum_options);
  // GUM H.1.7: 34 nm with the product term; 33.81 nm from the analytic second-order terms of
  // H.3 (tests/uncertainty/gum_test.cpp SecondOrderTermsGiveAbout34nm).
  constexpr double kPublished34TolNm = 0.5;
  constexpr double kUnroundedTolNm = 0.005;
  EXPECT_NEAR(r.budgets[0].standard_uncertainty / kNm, 34.0, kPublished34TolNm);
  EXPECT_NEAR(r.budgets[0].standard_uncertainty / kNm, 33.81, kUnroundedTolNm);
}

// A small file around one output, for the cases below.
Json minimal(const std::string& expression = "2 * x") {
  return {{"schema", "tracemet.budget_model/1"},
          {"inputs", {{"x", {{"estimate", 1.0}, {"standard_uncertainty", 0.1}}}}},
          {"outputs", {{"y", {{"expression", expression}}}}}};
}

TEST(ModelFile, CorrelationsAndCovarianceBlocks) {
  // y = a + b with r(a, b) = 0.5, u = 1 each: u² = 1 + 1 + 2·0.5 = 3; cross term 2·1·1·0.5 = 1
  // (as the engine test CoverageFactor.CorrelatedInputsFormOneConservativeGroup).
  // z = p − q from a block with V = [[4, 1], [1, 1]]: u² = 4 + 1 − 2·1 = 3.
  const Json j = {
      {"schema", "tracemet.budget_model/1"},
      {"inputs",
       {{"a", {{"estimate", 1.0}, {"standard_uncertainty", 1.0}, {"dof", 5}}},
        {"b", {{"estimate", 2.0}, {"standard_uncertainty", 1.0}, {"dof", 20}}}}},
      {"covariance_blocks",
       {{{"name", "pq"},
         {"components", {"p", "q"}},
         {"estimates", {3.0, 4.0}},
         {"covariance", {{4.0, 1.0}, {1.0, 1.0}}}}}},
      {"correlations", {{{"inputs", {"a", "b"}}, {"r", 0.5}}}},
      {"outputs", {{"y", {{"expression", "a + b"}}}, {"z", {{"expression", "p - q"}}}}}};
  const BudgetModel m = parse_budget_model(j, "c.json");
  EXPECT_THAT(m.input_names, ElementsAre("a", "b", "p", "q"));
  const GumResult r = propagate(m.model, m.inputs);
  constexpr double kExactTol = 1e-14;
  EXPECT_NEAR(r.budgets[0].standard_uncertainty, std::sqrt(3.0), kExactTol);
  // Every correlated pair is listed (gum.h): (a, b) and the block's (p, q), which y does not see.
  ASSERT_EQ(r.budgets[0].cross_terms.size(), 2u);
  EXPECT_EQ(r.budgets[0].cross_terms[0].input_a, "a");
  EXPECT_EQ(r.budgets[0].cross_terms[0].input_b, "b");
  EXPECT_NEAR(r.budgets[0].cross_terms[0].value, 1.0, kExactTol);
  EXPECT_EQ(r.budgets[0].cross_terms[1].value, 0.0);
  EXPECT_NEAR(r.budgets[1].cross_terms[1].value, -2.0, kExactTol);  // 2·1·(−1)·1
  EXPECT_NEAR(r.budgets[1].estimate, -1.0, kExactTol);
  EXPECT_NEAR(r.budgets[1].standard_uncertainty, std::sqrt(3.0), kExactTol);
  EXPECT_NEAR(r.output_covariance(0, 1), 0.0, kExactTol);  // no covariance between the groups
}

TEST(ModelFile, SimultaneousObservationsReproduceAnnexH2) {
  // GUM H.2, Table H.2 readings; Table H.3: R = 127.732 Ω (u 0.071), X = 219.847 Ω (u 0.295),
  // Z = 254.260 Ω (u 0.236), r(R, X) = −0.588. Z is an output used by the other two outputs.
  const Json j = {{"schema", "tracemet.budget_model/1"},
                  {"inputs", Json::object()},
                  {"covariance_blocks",
                   {{{"name", "V_I_phi"},
                     {"components", {"V", "I", "phi"}},
                     {"observations",
                      {{5.007, 4.994, 5.005, 4.990, 4.999},
                       {19.663e-3, 19.639e-3, 19.640e-3, 19.685e-3, 19.678e-3},
                       {1.0456, 1.0438, 1.0468, 1.0428, 1.0433}}}}}},
                  {"outputs",
                   {{"R", {{"expression", "Z * cos(phi)"}, {"unit", "ohm"}}},
                    {"X", {{"expression", "Z * sin(phi)"}, {"unit", "ohm"}}},
                    {"Z", {{"expression", "V / I"}, {"unit", "ohm"}}}}}};
  const BudgetModel m = parse_budget_model(j, "h2.json");
  const GumResult r = propagate(m.model, m.inputs);
  constexpr double kPrinted3Decimals = 0.0005;
  EXPECT_NEAR(r.output_estimates(0), 127.732, kPrinted3Decimals);
  EXPECT_NEAR(r.output_estimates(1), 219.847, kPrinted3Decimals);
  EXPECT_NEAR(r.output_estimates(2), 254.260, kPrinted3Decimals);
  EXPECT_NEAR(r.budgets[0].standard_uncertainty, 0.071, kPrinted3Decimals);
  EXPECT_NEAR(r.budgets[1].standard_uncertainty, 0.295, 0.001);  // 0.2956: GUM truncates
  EXPECT_NEAR(r.budgets[2].standard_uncertainty, 0.236, kPrinted3Decimals);
  EXPECT_NEAR(r.output_correlation(0, 1), -0.588, kPrinted3Decimals);
  EXPECT_EQ(r.budgets[0].cross_terms.size(), 3u);
}

TEST(ModelFile, TypeAObservations) {
  // GUM 4.2: readings 1, 2, 3, 4: q̄ = 2.5, s² = 5/3, u = s/√4 = √(5/12), ν = 3; y = x².
  Json j = minimal("x^2");
  j["inputs"]["x"] = {{"observations", {1.0, 2.0, 3.0, 4.0}}};
  const BudgetModel m = parse_budget_model(j, "a.json");
  const InputQuantity& x = m.inputs.quantity("x");
  constexpr double kExactTol = 1e-15;
  EXPECT_NEAR(x.estimate, 2.5, kExactTol);
  EXPECT_NEAR(x.standard_uncertainty, std::sqrt(5.0 / 12.0), kExactTol);
  EXPECT_EQ(x.dof, 3.0);
  EXPECT_EQ(x.distribution.kind, DistributionKind::kStudentT);
  const GumResult r = propagate(m.model, m.inputs);
  EXPECT_NEAR(r.budgets[0].estimate, 6.25, kExactTol);
  EXPECT_NEAR(r.budgets[0].entries[0].sensitivity, 5.0, kExactTol);  // 2·q̄
  EXPECT_NEAR(r.budgets[0].effective_dof, 3.0, 1e-12);  // one input: ν_eff = ν (W–S rounding)
}

std::string error_of(const Json& j) {
  try {
    (void)parse_budget_model(j, "m.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(ModelFile, BadFilesNameTheFileAndTheField) {
  Json j;
  j = minimal();
  j["schema"] = "tracemet.budget/1";
  EXPECT_THAT(error_of(j), HasSubstr("m.json: not a budget model file (schema must be"));
  j = minimal();
  j["ouputs"] = j["outputs"];
  EXPECT_THAT(error_of(j), HasSubstr("m.json: unknown field(s) 'ouputs'"));
  j = minimal();
  j["inputs"]["x"]["standard_uncertainy"] = 1;
  EXPECT_THAT(error_of(j), HasSubstr("m.json: inputs.x: unknown field(s) 'standard_uncertainy'"));
  j = minimal();
  j["outputs"]["y"]["units"] = "mm";
  EXPECT_THAT(error_of(j), HasSubstr("m.json: outputs.y: unknown field(s) 'units'"));
  j = minimal();
  j["inputs"]["x"]["name"] = "x";
  EXPECT_THAT(error_of(j), HasSubstr("m.json: inputs.x.name: the input's name is its key"));
  EXPECT_THAT(error_of(minimal("2 * sqr(x)")),
              HasSubstr("m.json: outputs.y.expression: unknown function 'sqr' at column 5"));
  EXPECT_THAT(error_of(minimal("")),
              HasSubstr("m.json: outputs.y.expression: the expression is empty"));
  j = minimal("2 * x + xx");
  EXPECT_THAT(error_of(j),
              HasSubstr("m.json: outputs.y.expression: undefined name 'xx' at column "
                        "9 (not an input, intermediate or output; did you mean 'x'?)"));
  j = minimal("a");
  j["intermediates"] = {{"a", {{"expression", "b + x"}}},
                        {"b", {{"expression", "2 * c"}}},
                        {"c", {{"expression", "a"}}}};
  EXPECT_THAT(error_of(j), HasSubstr("circular definition a -> b -> c -> a (each uses the next)"));
  j = minimal("a");
  j["intermediates"] = {{"a", {{"expression", "a + x"}}}};
  EXPECT_THAT(error_of(j),
              HasSubstr("m.json: intermediates.a.expression: circular definition a -> a"));
  j = minimal();
  j["inputs"]["x"]["standard_uncertainty"] = -0.1;
  EXPECT_THAT(error_of(j),
              HasSubstr("m.json: inputs.x: input 'x': standard_uncertainty must be >= 0"));
  j = minimal();
  j["inputs"]["x"]["distribution"] = "student_t";
  j["inputs"]["x"]["dof"] = 0;
  EXPECT_THAT(error_of(j), HasSubstr("m.json: inputs.x: input 'x': dof must be > 0"));
  j["inputs"]["x"].erase("dof");
  EXPECT_THAT(error_of(j), HasSubstr("a student_t input needs finite degrees of freedom"));
  j = minimal();
  j["inputs"]["x"]["distribution"] = "gauss";
  EXPECT_THAT(error_of(j),
              HasSubstr("m.json: inputs.x.distribution: unknown distribution 'gauss'"));
  j = minimal("sqrt(x - 5)");
  EXPECT_THAT(error_of(j), HasSubstr("m.json: outputs.y.expression: sqrt of a negative number (-4) "
                                     "at column 1, at the input estimates (x = 1)"));
  j = minimal("x * (1e300 * 1e300)");
  EXPECT_THAT(error_of(j),
              HasSubstr("outputs.y.expression: the constant sub-expression gives inf"));
  j = minimal("x * 1e300");
  j["inputs"]["x"]["estimate"] = 1e300;
  EXPECT_THAT(error_of(j), HasSubstr("m.json: outputs.y.expression: overflow at column 3"));
  j = minimal();
  j["inputs"]["z"] = {{"estimate", 0.0}, {"standard_uncertainty", 1.0}};
  EXPECT_THAT(error_of(j), HasSubstr("m.json: inputs.z: not used by any output"));
  j = minimal();
  j["intermediates"] = {{"unused", {{"expression", "x"}}}};
  EXPECT_THAT(error_of(j), HasSubstr("m.json: intermediates.unused: not used by any output"));
  j = minimal();
  j["outputs"]["x"] = {{"expression", "x"}};
  EXPECT_THAT(error_of(j), HasSubstr("the name 'x' is already used at m.json: inputs.x"));
  j = minimal("sqrt");
  j["inputs"] = {{"sqrt", {{"estimate", 1.0}, {"standard_uncertainty", 0.1}}}};
  EXPECT_THAT(error_of(j), HasSubstr("m.json: inputs.sqrt: 'sqrt' is reserved"));
  j = minimal();
  j["inputs"]["2x"] = j["inputs"]["x"];
  EXPECT_THAT(error_of(j), HasSubstr("m.json: inputs.2x: '2x' is not a valid name"));
  j = minimal();
  j["inputs"][""] = j["inputs"]["x"];
  EXPECT_THAT(error_of(j), HasSubstr("m.json: inputs.: '' is not a valid name"));
  j = minimal();
  j["outputs"] = Json::object();
  EXPECT_THAT(error_of(j), HasSubstr("m.json: outputs: is empty"));
  j = minimal("1");
  j["inputs"] = Json::object();
  EXPECT_THAT(error_of(j), HasSubstr("m.json: inputs: the model has no inputs"));
  j = minimal();
  j["inputs"]["x"] = {{"observations", {1.0}}};
  EXPECT_THAT(error_of(j), HasSubstr("m.json: inputs.x: input 'x': a Type A evaluation needs at "
                                     "least 2 readings"));
  j = minimal();
  j["inputs"]["x"]["standard_uncertainty"] = 1e200;
  EXPECT_THAT(error_of(j), HasSubstr("m.json: inputs.x: the standard uncertainty 1e+200 is too "
                                     "large (its square overflows double)"));
  j = minimal();
  j["outputs"]["y"]["expression"] = 2;
  EXPECT_THAT(error_of(j), HasSubstr("m.json: outputs.y.expression: expected a string"));
  j = minimal();
  j["inputs"]["x"]["unit"] = 5;
  EXPECT_THAT(error_of(j), HasSubstr("m.json: inputs.x.unit: expected a string"));
  j = minimal();
  j["options"] = {{"coverage_probability", 1.5}};
  EXPECT_THAT(error_of(j), HasSubstr("m.json: options: GumOptions.coverage_probability"));
  j = minimal();
  j["options"] = {{"dof_rounding", "round"}};
  EXPECT_THAT(error_of(j),
              HasSubstr("m.json: options.dof_rounding: expected \"floor\" or \"none\""));
}

TEST(ModelFile, BadCovariancesAndCorrelations) {
  Json j = minimal("x + p + q");
  j["covariance_blocks"] = {{{"name", "pq"},
                             {"components", {"p", "q"}},
                             {"estimates", {0.0, 0.0}},
                             {"covariance", {{1.0, 2.0}, {2.0, 1.0}}}}};  // eigenvalues 3, −1
  EXPECT_THAT(error_of(j),
              HasSubstr("m.json: covariance_blocks[0]: joint input 'pq': covariance is "
                        "not positive semi-definite"));
  j["covariance_blocks"][0]["covariance"] = {{1.0, 0.5}, {0.4, 1.0}};
  EXPECT_THAT(error_of(j), HasSubstr("covariance_blocks[0]: joint input 'pq': covariance is not "
                                     "symmetric"));
  j["covariance_blocks"][0]["covariance"] = {{1.0, 0.0}};
  EXPECT_THAT(error_of(j), HasSubstr("m.json: covariance_blocks[0].covariance: expected 2 rows"));
  j["covariance_blocks"][0]["covariance"] = {{1.0, 0.0}, {0.0, 1.0}};
  j["covariance_blocks"][0]["distribution"] = "rectangular";
  EXPECT_THAT(error_of(j), HasSubstr("covariance_blocks[0].distribution: a covariance block is "
                                     "normal or student_t"));
  j["covariance_blocks"][0].erase("distribution");
  j["correlations"] = {{{"inputs", {"x", "p"}}, {"r", 0.3}}};
  EXPECT_THAT(error_of(j),
              HasSubstr("m.json: correlations[0].inputs: 'p' is not a scalar input (it "
                        "belongs to covariance block 'pq'"));
  // Pairwise r = −0.9 between three inputs: each |r| ≤ 1 but V(X) is indefinite.
  j = minimal("x + a + b");
  j["inputs"]["a"] = j["inputs"]["x"];
  j["inputs"]["b"] = j["inputs"]["x"];
  j["correlations"] = {{{"inputs", {"x", "a"}}, {"r", 1.5}}};
  EXPECT_THAT(error_of(j), HasSubstr("m.json: correlations[0]: correlation('x', 'a'): r must be in "
                                     "[-1, 1]"));
  j["correlations"] = {{{"inputs", {"x", "a"}}, {"r", -0.9}},
                       {{"inputs", {"x", "b"}}, {"r", -0.9}},
                       {{"inputs", {"a", "b"}}, {"r", -0.9}}};
  EXPECT_THAT(error_of(j), HasSubstr("m.json: correlations: inputs (with their correlations): "
                                     "covariance is not positive semi-definite"));
}

}  // namespace
}  // namespace tracemet::uncertainty
