// The expression language of model files (expression.h): values against hand-computed
// arithmetic, first and second derivatives by Jets against analytic derivatives, and every
// parse error with its column; hostile input (deep nesting, huge numbers) is an error, not a
// crash.
#include "uncertainty/expression.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "core/error.h"

namespace tracemet::uncertainty {
namespace {

using ::testing::HasSubstr;

constexpr double kPi = 3.14159265358979323846;
// Values and derivatives are computed by the same double operations as the analytic formulas,
// in a different order: a few ulps.
constexpr double kRoundingRelTol = 1e-14;

void expect_close(double actual, double expected, const std::string& what) {
  EXPECT_NEAR(actual, expected, kRoundingRelTol * std::max(1.0, std::abs(expected))) << what;
}

double constant_value(const std::string& text) {
  const Expression e = Expression::parse(text, "test");
  EXPECT_TRUE(e.variables().empty()) << text;
  EXPECT_EQ(e.num_nodes(), 1) << text << ": numbers only must fold into one constant";
  return e.evaluate<double>(nullptr);
}

TEST(ExpressionParse, PrecedenceAssociativityAndNumbers) {
  // Golden values: the arithmetic by hand, with the conventions of expression.h.
  expect_close(constant_value("1 + 2 * 3"), 7.0, "* before +");
  expect_close(constant_value("(1 + 2) * 3"), 9.0, "parentheses");
  expect_close(constant_value("7 - 3 - 2"), 2.0, "- is left-associative");
  expect_close(constant_value("8 / 4 / 2"), 1.0, "/ is left-associative");
  expect_close(constant_value("2 ^ 3 ^ 2"), 512.0, "^ is right-associative: 2^(3^2)");
  expect_close(constant_value("-2 ^ 2"), -4.0, "unary minus binds looser than ^");
  expect_close(constant_value("(-2) ^ 2"), 4.0, "parenthesised negative base");
  expect_close(constant_value("2 ^ -1"), 0.5, "signed exponent");
  expect_close(constant_value("2 * -3"), -6.0, "unary minus after an operator");
  expect_close(constant_value("--3"), 3.0, "double negation");
  expect_close(constant_value("+3 - -3"), 6.0, "unary plus");
  expect_close(constant_value("1e-6 * 2"), 2e-6, "exponent notation");
  expect_close(constant_value("1.5E+3"), 1500.0, "upper-case exponent with sign");
  expect_close(constant_value(".5 + 2."), 2.5, "leading and trailing decimal point");
  expect_close(constant_value("2 * pi"), 2.0 * kPi, "pi");
  expect_close(constant_value("atan2(1, -1)"), 0.75 * kPi, "atan2 in the second quadrant");
  expect_close(constant_value("sqrt(16) + abs(-2) + exp(0) + log(1)"), 7.0, "functions");
  expect_close(constant_value(" \t3\n*\r2 "), 6.0, "blanks");
}

TEST(ExpressionParse, VariablesInOrderOfFirstOccurrenceWithColumns) {
  const Expression e = Expression::parse("b + a*b + c_1", "test");
  ASSERT_EQ(e.variables().size(), 3u);
  EXPECT_EQ(e.variables()[0].name, "b");
  EXPECT_EQ(e.variables()[0].column, 1);
  EXPECT_EQ(e.variables()[1].name, "a");
  EXPECT_EQ(e.variables()[1].column, 5);
  EXPECT_EQ(e.variables()[2].name, "c_1");
  EXPECT_EQ(e.variables()[2].column, 11);
  const double values[] = {2.0, 3.0, 5.0};  // b, a, c_1
  EXPECT_EQ(e.evaluate(values), 2.0 + 3.0 * 2.0 + 5.0);
  // Through a slot map: b = slots[2], a = slots[0], c_1 = slots[1].
  const double slots[] = {3.0, 5.0, 2.0};
  EXPECT_EQ(e.evaluate(slots, std::vector<int>{2, 0, 1}), 13.0);
}

// f(x, y) and its gradient by a Jet with x seeded in slot 0 and y in slot 1.
Jet1 value_and_gradient(const std::string& text, double x, double y) {
  const Expression e = Expression::parse(text, "test");
  std::vector<Jet1> v;
  for (const ExpressionVariable& var : e.variables())
    v.push_back(var.name == "x" ? Jet1(x, 0) : Jet1(y, 1));
  return e.evaluate(v.data());
}

TEST(ExpressionDerivatives, JetGradientsMatchAnalyticDerivatives) {
  const double x = 0.7, y = -1.3;
  struct Case {
    const char* text;
    double value, d_dx, d_dy;  // analytic
  };
  const double r2 = x * x + y * y;
  const Case cases[] = {
      // atan2(y, x): ∂/∂x = −y/(x²+y²), ∂/∂y = x/(x²+y²).
      {"atan2(y, x)", std::atan2(y, x), -y / r2, x / r2},
      // x^2.5 (non-integer constant exponent): 2.5·x^1.5.
      {"x^2.5", std::pow(x, 2.5), 2.5 * std::pow(x, 1.5), 0.0},
      // x^(y + 3) (variable exponent): ∂/∂x = (y+3)·x^(y+2), ∂/∂y = x^(y+3)·ln x.
      {"x^(y + 3)", std::pow(x, y + 3), (y + 3) * std::pow(x, y + 2),
       std::pow(x, y + 3) * std::log(x)},
      // Precedence and unary minus: −x²·y + x/y − (−y).
      {"-x^2*y + x/y - -y", -x * x * y + x / y + y, -2 * x * y + 1 / y, -x * x - x / (y * y) + 1},
      {"sqrt(x)", std::sqrt(x), 0.5 / std::sqrt(x), 0.0},
      {"exp(x*y)", std::exp(x * y), y * std::exp(x * y), x * std::exp(x * y)},
      {"log(x)", std::log(x), 1 / x, 0.0},
      {"sin(x) * cos(y)", std::sin(x) * std::cos(y), std::cos(x) * std::cos(y),
       -std::sin(x) * std::sin(y)},
      {"tan(x)", std::tan(x), 1 / (std::cos(x) * std::cos(x)), 0.0},
      {"asin(x)", std::asin(x), 1 / std::sqrt(1 - x * x), 0.0},
      {"acos(x)", std::acos(x), -1 / std::sqrt(1 - x * x), 0.0},
      {"atan(y)", std::atan(y), 0.0, 1 / (1 + y * y)},
      {"abs(y)", std::abs(y), 0.0, -1.0},
      {"2^x", std::pow(2.0, x), std::pow(2.0, x) * std::log(2.0), 0.0},
      {"x * pi / 180", x * kPi / 180, kPi / 180, 0.0},
  };
  for (const Case& c : cases) {
    const Jet1 f = value_and_gradient(c.text, x, y);
    expect_close(f.a, c.value, std::string(c.text) + " value");
    expect_close(f.v[0], c.d_dx, std::string(c.text) + " d/dx");
    expect_close(f.v[1], c.d_dy, std::string(c.text) + " d/dy");
  }
}

TEST(ExpressionDerivatives, IntegerPowersOfNegativeBasesHaveFiniteDerivatives) {
  // x^2 and x^3 fold the exponent into pow(x, c): at x = −3 the derivatives 2x = −6 and
  // 3x² = 27 (analytic); a general pow(x, y) would need log(x) here.
  const Jet1 square = value_and_gradient("x^2", -3.0, 0.0);
  expect_close(square.a, 9.0, "(-3)^2");
  expect_close(square.v[0], -6.0, "d/dx x^2 at -3");
  const Jet1 cube = value_and_gradient("x^(1 + 2)", -3.0, 0.0);
  expect_close(cube.a, -27.0, "(-3)^3");
  expect_close(cube.v[0], 27.0, "d/dx x^3 at -3");
  const Jet1 inverse = value_and_gradient("x^-1", -2.0, 0.0);
  expect_close(inverse.v[0], -0.25, "d/dx 1/x at -2");
}

TEST(ExpressionDerivatives, SecondDerivativesByNestedJets) {
  // f = x^2.5·y + sin(x·y): ∂²f/∂x² = 3.75·x^0.5·y − y²·sin(xy),
  // ∂²f/∂x∂y = 2.5·x^1.5 + cos(xy) − xy·sin(xy), ∂²f/∂y² = −x²·sin(xy).
  const double x = 1.2, y = 0.4;
  const Expression e = Expression::parse("x^2.5*y + sin(x*y)", "test");
  ASSERT_EQ(e.variables()[0].name, "x");
  std::vector<Jet2> v = {Jet2(Jet1(x, 0), 0), Jet2(Jet1(y, 1), 1)};
  const Jet2 f = e.evaluate(v.data());
  const double s = std::sin(x * y), c = std::cos(x * y);
  expect_close(f.v[0].v[0], 3.75 * std::sqrt(x) * y - y * y * s, "d2f/dx2");
  expect_close(f.v[0].v[1], 2.5 * std::pow(x, 1.5) + c - x * y * s, "d2f/dxdy");
  expect_close(f.v[1].v[0], 2.5 * std::pow(x, 1.5) + c - x * y * s, "d2f/dydx");
  expect_close(f.v[1].v[1], -x * x * s, "d2f/dy2");
  expect_close(f.a.v[0], 2.5 * std::pow(x, 1.5) * y + y * c, "df/dx");
}

std::string parse_error(const std::string& text) {
  try {
    (void)Expression::parse(text, "m.json: outputs.l.expression");
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(ExpressionParse, ErrorsNameTheColumnAndWhatWasExpected) {
  struct Case {
    const char* text;
    const char* message;  // expected substring after "m.json: outputs.l.expression: "
  };
  const Case cases[] = {
      {"", "the expression is empty at column 1"},
      {"   ", "the expression is empty at column 1"},
      {"l_s + sqr(x)", "unknown function 'sqr' at column 7 (known: sqrt,"},
      {"x +", "expected a number, a name or '(', got end of the expression at column 4"},
      {"(x + 1",
       "expected ')', got end of the expression at column 7 (to close the '(' at column 1)"},
      {"x + 1)", "unmatched ')' at column 6"},
      {"2 x", "unexpected 'x' at column 3 (expected an operator or the end of the expression)"},
      {"x ** 2", "'**' is not an operator at column 3 (write powers as x^2)"},
      {"x # 2", "unexpected '#' at column 3"},
      {"x \xe2\x88\x92 2", "unexpected non-ASCII byte 0xe2 at column 3"},  // U+2212 minus sign
      {"atan2(x)", "atan2() takes 2 arguments, got 1 at column 1"},
      {"1 + sqrt(x, 2)", "sqrt() takes 1 argument, got 2 at column 5"},
      {"sqrt(x; 2)", "expected ',' or ')' in the arguments of sqrt(), got ';' at column 7"},
      {"sqrt + 1", "function 'sqrt' without its argument list at column 1"},
      {"pi(2)", "'pi' is a constant, not a function at column 1"},
      {"1e999 * x", "the number '1e999' is out of the range of double at column 1"},
      {"x * 1e", "expected the digits of an exponent after '1e' at column 5"},
      {"x + .", "expected digits around '.' at column 5"},
      {"x + 1/0", "the constant sub-expression gives inf (division by zero) at column 6"},
      {"sqrt(-1) * x",
       "the constant sub-expression gives NaN (sqrt of a negative number (-1)) at column 1"},
      {"x + 1e308 * 10", "the constant sub-expression gives inf (overflow) at column 11"},
  };
  for (const Case& c : cases)
    EXPECT_THAT(parse_error(c.text),
                HasSubstr(std::string("m.json: outputs.l.expression: ") + c.message))
        << "'" << c.text << "'";
}

TEST(ExpressionParse, HostileInputIsAnErrorNotACrash) {
  const std::string nested_too_deep =
      "too deeply (more than " + std::to_string(kMaxExpressionDepth);
  const int n = 100000;
  EXPECT_THAT(parse_error(std::string(n, '(') + "x" + std::string(n, ')')),
              HasSubstr(nested_too_deep));
  EXPECT_THAT(parse_error(std::string(n, '-') + "x"), HasSubstr(nested_too_deep));
  std::string tower = "x";
  for (int i = 0; i < n; ++i) tower += "^x";
  EXPECT_THAT(parse_error(tower), HasSubstr(nested_too_deep));
  std::string calls;
  for (int i = 0; i < n; ++i) calls += "sin(";
  EXPECT_THAT(parse_error(calls + "x"), HasSubstr(nested_too_deep));
  // Just inside the limit parses (each level of parentheses is one level of nesting).
  const int inside = kMaxExpressionDepth - 1;
  const Expression deep =
      Expression::parse(std::string(inside, '(') + "x" + std::string(inside, ')'), "t");
  const double two = 2.0;
  EXPECT_EQ(deep.evaluate(&two), 2.0);
  // A long flat sum needs no recursion: 100000 terms.
  std::string sum = "x";
  for (int i = 1; i < n; ++i) sum += " + x";
  const Expression flat = Expression::parse(sum, "t");
  EXPECT_EQ(flat.evaluate(&two), 2.0 * n);  // exact: sums of small integers
}

TEST(ExpressionEvaluate, NonFiniteResultsNameTheOperation) {
  struct Case {
    const char* text;
    double x;
    int column;
    const char* description;
  };
  const Case cases[] = {
      {"1 + sqrt(x - 1)", 0.75, 5, "sqrt of a negative number (-0.25)"},
      {"log(x)", 0.0, 1, "log of zero"},
      {"2 * log(x)", -1.0, 5, "log of a negative number (-1)"},
      {"1 / (x - 2)", 2.0, 3, "division by zero"},
      {"x^0.5", -4.0, 2, "a negative number (-4) to a non-integer power (0.5)"},
      {"asin(x)", 2.0, 1, "asin of a number outside [-1, 1] (2)"},
      {"acos(x) + x", -3.0, 1, "acos of a number outside [-1, 1] (-3)"},
      {"exp(x)", 1000.0, 1, "overflow in exp(1000)"},
  };
  for (const Case& c : cases) {
    const Expression e = Expression::parse(c.text, "t");
    const std::vector<int> identity = {0};
    EXPECT_FALSE(std::isfinite(e.evaluate(&c.x))) << c.text;
    const auto bad = e.first_non_finite(&c.x, identity);
    ASSERT_TRUE(bad.has_value()) << c.text;
    EXPECT_EQ(bad->column, c.column) << c.text;
    EXPECT_EQ(bad->description, c.description) << c.text;
  }
  const Expression fine = Expression::parse("sqrt(x)", "t");
  const double four = 4.0;
  EXPECT_FALSE(fine.first_non_finite(&four, {0}).has_value());
}

TEST(ExpressionNames, ValidAndReserved) {
  EXPECT_TRUE(is_valid_name("l_s"));
  EXPECT_TRUE(is_valid_name("_x2"));
  EXPECT_FALSE(is_valid_name(""));
  EXPECT_FALSE(is_valid_name("2x"));
  EXPECT_FALSE(is_valid_name("a-b"));
  EXPECT_FALSE(is_valid_name("\xce\xb8"));  // θ: names are ASCII
  for (const char* r :
       {"pi", "sqrt", "exp", "log", "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "abs"})
    EXPECT_TRUE(is_reserved_name(r)) << r;
  EXPECT_FALSE(is_reserved_name("e"));
}

}  // namespace
}  // namespace tracemet::uncertainty
