// Input quantities and their validation: Type A from readings (GUM 4.2, 5.2.3), joint blocks
// with singular covariances, and a clear InputError / NumericalError for every kind of bad input.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/error.h"
#include "uncertainty/gum.h"
#include "uncertainty/input_set.h"
#include "uncertainty/uncertainty_json.h"

namespace tracemet::uncertainty {
namespace {

using ::testing::HasSubstr;

// Runs `f`, which must throw E; returns its message.
template <typename E, typename F>
std::string message_of(F f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  ADD_FAILURE() << "no exception of the expected type";
  return "";
}

TEST(InputQuantityTest, TypeAFromReadings) {
  // Readings 1..5: mean 3, s = √2.5, u = s/√5 = √0.5, ν = 4 (GUM 4.2.2-4.2.3, analytic).
  const InputQuantity q = from_observations("q", {1, 2, 3, 4, 5});
  EXPECT_DOUBLE_EQ(q.estimate, 3.0);
  EXPECT_NEAR(q.standard_uncertainty, std::sqrt(0.5), 1e-15);
  EXPECT_EQ(q.dof, 4.0);
  EXPECT_EQ(q.distribution.kind, DistributionKind::kStudentT);
  EXPECT_THAT(message_of<InputError>([] { (void)from_observations("q", {1.0}); }),
              HasSubstr("input 'q': a Type A evaluation needs at least 2 readings"));
  EXPECT_THAT(message_of<InputError>([] {
                (void)from_observations("q", {1.0, NAN});
              }),
              HasSubstr("reading 1 is not a finite number"));
}

TEST(InputQuantityTest, HalfWidthFactorsOfJcgm101) {
  // u = a/√3, a/√6, a/√2, a·√((1+β²)/6) (JCGM 101 6.4.2-6.4.6; GUM 4.3.7-4.3.9).
  EXPECT_NEAR(rectangular_input("r", 0, 3.0).standard_uncertainty, 3.0 / std::sqrt(3.0), 1e-15);
  EXPECT_NEAR(triangular_input("t", 0, 3.0).standard_uncertainty, 3.0 / std::sqrt(6.0), 1e-15);
  EXPECT_NEAR(arcsine_input("a", 0, 3.0).standard_uncertainty, 3.0 / std::sqrt(2.0), 1e-15);
  const InputQuantity z = trapezoidal_input("z", 0, 3.0, 0.5);
  EXPECT_NEAR(z.standard_uncertainty, 3.0 * std::sqrt(1.25 / 6.0), 1e-15);
  EXPECT_NEAR(z.half_width(), 3.0, 1e-15);
}

TEST(InputQuantityTest, BadScalarInputsAreNamed) {
  EXPECT_THAT(message_of<InputError>([] { (void)normal_input("x", 1.0, -0.1); }),
              HasSubstr("input 'x': standard_uncertainty must be >= 0 (got -0.1)"));
  EXPECT_THAT(message_of<InputError>([] { (void)normal_input("x", NAN, 0.1); }),
              HasSubstr("input 'x': estimate must be finite"));
  EXPECT_THAT(message_of<InputError>([] { (void)student_t_input("t", 0.0, 1.0, 0.0); }),
              HasSubstr("input 't': dof must be > 0 or infinite (got 0)"));
  EXPECT_THAT(message_of<InputError>([] { (void)student_t_input("t", 0.0, 1.0, -3.0); }),
              HasSubstr("input 't': dof must be > 0"));
  EXPECT_THAT(message_of<InputError>([] { (void)student_t_input("t", 0.0, 1.0, kInfiniteDof); }),
              HasSubstr("a student_t input needs finite degrees of freedom"));
  EXPECT_THAT(message_of<InputError>([] { (void)trapezoidal_input("z", 0.0, 1.0, 1.5); }),
              HasSubstr("input 'z': trapezoid_beta must be in [0, 1]"));
  InputSet set;
  set.add(normal_input("x", 1.0, 0.1));
  EXPECT_THAT(message_of<InputError>([&] { set.add(normal_input("x", 2.0, 0.1)); }),
              HasSubstr("input 'x': is defined twice"));
}

TEST(InputQuantityTest, JsonReadsDistributionsAndRejectsUnknownNames) {
  const Json ok = parse_json(
      R"({"name": "alpha_s", "estimate": 11.5e-6, "half_width": 2e-6,
          "distribution": "rectangular"})",
      "model.json");
  const InputQuantity q = input_quantity_from_json(ok, "model.json: inputs[0]");
  EXPECT_NEAR(q.standard_uncertainty, 2e-6 / std::sqrt(3.0), 1e-20);
  EXPECT_EQ(q.dof, kInfiniteDof);
  // Round trip (infinite dof written as null).
  const InputQuantity back = input_quantity_from_json(to_json(q), "roundtrip");
  EXPECT_EQ(back.standard_uncertainty, q.standard_uncertainty);
  EXPECT_EQ(back.distribution.kind, DistributionKind::kRectangular);

  const Json typo = parse_json(
      R"({"name": "x", "estimate": 1, "standard_uncertainty": 0.1, "distribution": "gauss"})", "m");
  EXPECT_THAT(message_of<InputError>(
                  [&] { (void)input_quantity_from_json(typo, "model.json: inputs[1]"); }),
              HasSubstr("model.json: inputs[1].distribution: unknown distribution 'gauss' "
                        "(known: normal, rectangular"));
  const Json field = parse_json(R"({"name": "x", "estimate": 1, "standard_uncertainy": 0.1})", "m");
  EXPECT_THAT(message_of<InputError>([&] { (void)input_quantity_from_json(field, "m.json: x"); }),
              HasSubstr("m.json: x: unknown field(s) 'standard_uncertainy'"));
  const Json both = parse_json(
      R"({"name": "x", "estimate": 1, "standard_uncertainty": 0.1, "half_width": 0.2})", "m");
  EXPECT_THAT(message_of<InputError>([&] { (void)input_quantity_from_json(both, "m.json: x"); }),
              HasSubstr("exactly one of standard_uncertainty and half_width"));
  const Json extra =
      parse_json(R"({"name": "x", "estimate": 1, "standard_uncertainty": 0.1, "unit": "mm"})", "m");
  EXPECT_THAT(message_of<InputError>([&] { (void)input_quantity_from_json(extra, "m.json: x"); }),
              HasSubstr("unknown field(s) 'unit'"));
  const Json t0 = parse_json(
      R"({"name": "t", "estimate": 1, "standard_uncertainty": 0.1, "distribution": "student_t",
          "dof": 0})",
      "m");
  EXPECT_THAT(message_of<InputError>([&] { (void)input_quantity_from_json(t0, "m.json: t"); }),
              HasSubstr("m.json: t: input 't': dof must be > 0"));
  const Json obs = parse_json(R"({"name": "q", "observations": [1, 2, 3, 4, 5]})", "m");
  EXPECT_EQ(input_quantity_from_json(obs, "m").dof, 4.0);
}

JointInput block_with(const Eigen::Matrix2d& c) {
  JointInput b;
  b.name = "cam";
  b.component_names = {"fx", "cx"};
  b.estimates = Eigen::Vector2d(1000.0, 320.0);
  b.covariance = c;
  return b;
}

TEST(JointInputTest, InvalidCovariancesAreNamedSingularOnesAccepted) {
  InputSet set;
  EXPECT_THAT(message_of<InputError>(
                  [&] { set.add(block_with((Eigen::Matrix2d() << 1, 0.5, 0.4, 1).finished())); }),
              HasSubstr("joint input 'cam': covariance is not symmetric at (0,1) ['fx', 'cx']"));
  EXPECT_THAT(message_of<InputError>(
                  [&] { set.add(block_with((Eigen::Matrix2d() << 1, 2, 2, 1).finished())); }),
              HasSubstr("joint input 'cam': covariance is not positive semi-definite: its "
                        "correlation matrix has eigenvalue -1"));
  EXPECT_THAT(message_of<InputError>(
                  [&] { set.add(block_with((Eigen::Matrix2d() << 1, NAN, NAN, 1).finished())); }),
              HasSubstr("joint input 'cam': covariance entry (0,1) ['fx', 'cx'] is not a finite"));
  EXPECT_THAT(message_of<InputError>(
                  [&] { set.add(block_with((Eigen::Matrix2d() << 1, 0, 0, -4).finished())); }),
              HasSubstr("joint input 'cam': variance of 'cx' is negative (-4)"));
  // Rank-deficient (fully correlated, and a rounding-level negative eigenvalue): accepted.
  EXPECT_NO_THROW(
      set.add(block_with((Eigen::Matrix2d() << 4, 2 + 1e-13, 2 + 1e-13, 1).finished())));
  // A unit vector with the rank-2 covariance σ²(I − nnᵀ).
  const Eigen::Vector3d n = Eigen::Vector3d(1, 1, 1).normalized();
  JointInput unit;
  unit.name = "normal";
  unit.component_names = {"nx", "ny", "nz"};
  unit.estimates = n;
  unit.covariance = 1e-6 * (Eigen::Matrix3d::Identity() - n * n.transpose());
  EXPECT_NO_THROW(set.add(unit));
  EXPECT_EQ(set.block_of("ny"), "normal");
  EXPECT_THAT(message_of<InputError>([&] { set.set_correlation("nx", "ny", 0.1); }),
              HasSubstr("both are components of joint input 'normal'"));
}

TEST(JointInputTest, CorrelationsThatMakeTheSetIndefinite) {
  InputSet set;
  for (const char* n : {"a", "b", "c"}) set.add(normal_input(n, 0.0, 1.0));
  EXPECT_THAT(message_of<InputError>([&] { set.set_correlation("a", "b", 1.2); }),
              HasSubstr("correlation('a', 'b'): r must be in [-1, 1]"));
  set.set_correlation("a", "b", 0.9);
  set.set_correlation("a", "c", 0.9);
  set.set_correlation("b", "c", -0.9);  // each |r| ≤ 1, together impossible
  const Model model({"a", "b", "c"}, {"y"}, [](const auto* x, auto* y) {
    y[0] = x[0] + x[1] + x[2];
    return true;
  });
  EXPECT_THAT(message_of<InputError>([&] { (void)propagate(model, set); }),
              HasSubstr("inputs (with their correlations): covariance is not positive "
                        "semi-definite"));
}

TEST(ModelErrors, NaNOutputsAndNameMismatches) {
  InputSet set;
  set.add(normal_input("x", -1.0, 0.1));
  const Model root({"x"}, {"r"}, [](const auto* x, auto* y) {
    using std::sqrt;
    y[0] = sqrt(x[0]);
    return true;
  });
  EXPECT_THAT(message_of<NumericalError>([&] { (void)propagate(root, set); }),
              HasSubstr("model output 'r' is NaN at the input estimates"));
  const Model refuses({"x"}, {"r"}, [](const auto*, auto*) { return false; });
  EXPECT_THAT(message_of<NumericalError>([&] { (void)propagate(refuses, set); }),
              HasSubstr("functor returned false"));
  const Model other({"y"}, {"r"}, [](const auto* x, auto* y) {
    y[0] = x[0];
    return true;
  });
  EXPECT_THAT(message_of<InputError>([&] { (void)propagate(other, set); }),
              HasSubstr("model input 'y': is not defined in the input set"));
  set.add(normal_input("y", 1.0, 0.1));
  EXPECT_THAT(message_of<InputError>([&] { (void)propagate(other, set); }),
              HasSubstr("input 'x': is not used by the model"));
  EXPECT_THAT(message_of<InputError>([] {
                Model m({"a", "a"}, {"y"}, [](const auto*, auto*) { return true; });
              }),
              HasSubstr("input 'a' is listed twice"));
  GumOptions bad;
  bad.coverage_probability = 1.0;
  EXPECT_THAT(message_of<InputError>([&] { bad.validate(); }),
              HasSubstr("GumOptions.coverage_probability: must be in (0, 1)"));
}

}  // namespace
}  // namespace tracemet::uncertainty
