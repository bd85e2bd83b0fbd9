// ISO 14253-1 guard-banded decisions and the simple acceptance rule, at and around every zone
// boundary. Golden verdicts from the rule's definition (decision.h): pass iff
// lower + U <= y <= upper - U, fail iff y - U > upper or y + U < lower.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/error.h"
#include "evaluate/decision.h"

namespace tracemet {
namespace {

constexpr double kMpe = 1.0;
constexpr double kU = 0.2;
// Offset used to step just across a boundary; far above rounding of numbers of order 1.
constexpr double kEps = 1e-9;

Verdict guarded(double y, double u = kU) {
  return decide_conformance(y, u, ToleranceZone::symmetric(kMpe)).verdict;
}
Verdict simple(double y, double u = kU) {
  return decide_conformance(y, u, ToleranceZone::symmetric(kMpe), DecisionRule::kSimpleAcceptance)
      .verdict;
}

TEST(Decision, GuardBandedZonesAndBoundaries) {
  EXPECT_EQ(guarded(0.0), Verdict::kPass);
  EXPECT_EQ(guarded(kMpe - kU), Verdict::kPass);            // y + U touches the limit: inside
  EXPECT_EQ(guarded(kMpe - kU + kEps), Verdict::kInconclusive);
  EXPECT_EQ(guarded(kMpe), Verdict::kInconclusive);         // on the limit
  EXPECT_EQ(guarded(kMpe + kU), Verdict::kInconclusive);    // y − U touches the limit
  EXPECT_EQ(guarded(kMpe + kU + kEps), Verdict::kFail);
  EXPECT_EQ(guarded(-(kMpe - kU)), Verdict::kPass);
  EXPECT_EQ(guarded(-(kMpe - kU) - kEps), Verdict::kInconclusive);
  EXPECT_EQ(guarded(-(kMpe + kU)), Verdict::kInconclusive);
  EXPECT_EQ(guarded(-(kMpe + kU) - kEps), Verdict::kFail);
  // U = 0: the guard bands vanish, the verdict is the simple one (limit inclusive).
  EXPECT_EQ(guarded(kMpe, 0.0), Verdict::kPass);
  EXPECT_EQ(guarded(kMpe + kEps, 0.0), Verdict::kFail);
}

TEST(Decision, GuardBandedCannotPassWhenUExceedsHalfTheZone) {
  const ConformanceDecision d = decide_conformance(0.0, 1.5 * kMpe, ToleranceZone::symmetric(kMpe));
  EXPECT_EQ(d.verdict, Verdict::kInconclusive);
  EXPECT_GT(d.acceptance_lower, d.acceptance_upper);  // empty acceptance zone
  EXPECT_NE(d.reason.find("no pass is possible"), std::string::npos) << d.reason;
}

TEST(Decision, SimpleAcceptanceIgnoresU) {
  EXPECT_EQ(simple(kMpe), Verdict::kPass);
  EXPECT_EQ(simple(kMpe + kEps), Verdict::kFail);
  EXPECT_EQ(simple(-kMpe), Verdict::kPass);
  EXPECT_EQ(simple(-kMpe - kEps), Verdict::kFail);
  EXPECT_EQ(simple(kMpe - kU + kEps), Verdict::kPass);  // inconclusive under the guarded rule
  const ConformanceDecision d =
      decide_conformance(0.3, kU, ToleranceZone::symmetric(kMpe), DecisionRule::kSimpleAcceptance);
  EXPECT_EQ(to_json(d).at("rule"), "simple_acceptance");
  EXPECT_EQ(d.acceptance_upper, kMpe);
}

TEST(Decision, AsymmetricZone) {
  const ToleranceZone zone{-0.5, 2.0};
  EXPECT_EQ(decide_conformance(1.0, 0.4, zone).verdict, Verdict::kPass);
  EXPECT_EQ(decide_conformance(-0.2, 0.4, zone).verdict, Verdict::kInconclusive);
  EXPECT_EQ(decide_conformance(-1.0, 0.4, zone).verdict, Verdict::kFail);
}

TEST(Decision, CombinedVerdictIsTheWorst) {
  EXPECT_EQ(combine_verdicts(Verdict::kPass, Verdict::kPass), Verdict::kPass);
  EXPECT_EQ(combine_verdicts(Verdict::kPass, Verdict::kInconclusive), Verdict::kInconclusive);
  EXPECT_EQ(combine_verdicts(Verdict::kInconclusive, Verdict::kFail), Verdict::kFail);
  EXPECT_EQ(combine_verdicts(Verdict::kFail, Verdict::kPass), Verdict::kFail);
}

TEST(Decision, BadInputIsAnError) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW((void)decide_conformance(nan, kU, ToleranceZone::symmetric(kMpe)), InputError);
  EXPECT_THROW((void)decide_conformance(0.0, -kU, ToleranceZone::symmetric(kMpe)), InputError);
  EXPECT_THROW((void)decide_conformance(0.0, kU, ToleranceZone{1.0, -1.0}), InputError);
  EXPECT_THROW((void)ToleranceZone::symmetric(0.0), InputError);
  EXPECT_THROW((void)parse_decision_rule("shared_risk", "x"), InputError);
  EXPECT_EQ(parse_decision_rule("iso14253_guard_banded", "x"), DecisionRule::kGuardBanded);
}

}  // namespace
}  // namespace tracemet
