// The checks of a verification plan (evaluate/verification_plan.h) derived from a step
// evaluation (evaluate/step_evaluation.h, the "result" member of a tracemet.step_evaluation/1
// file): one outcome per history record, with its value, U, MPE zone and verdict under the
// check's decision rule (evaluate/decision.h). Issue 8, `tracemet verify`.
//
//   step_error  one outcome per step of the check ("<id>.<step>"): value = error of indication
//               E = H − C (mm), U = U(E) of the evaluation (fit, calibration, thermal and
//               certificate terms), k of U(E); zone [−MPE, +MPE].
//   linearity   one outcome ("<id>"): value = ΔY_max, the largest |deviation| of the measured
//               heights from their least-squares line against the certified ones (seed 003
//               eq 21), in mm; zone [0, mpe_percent/100 · FS] with FS the certified full scale;
//               U = the 95 % simultaneous bound of the deviations' errors: the 0.95-quantile
//               of max_i |Z_i|, Z ~ N(0, Cov(Δ)), so that |ΔY_max − ΔY_max,true| ≤
//               max_i |Δ_i − Δ_i,true| ≤ U with probability 0.95 (a maximum of |Δ_i| is not
//               covered by k·u of one level: 2u at the worst level covered 0.84 of 200
//               simulated repeats); k is recorded as U / max_i u(Δ_i) (between 1.96 and
//               Šidák's Φ⁻¹((1 + 0.95^(1/n)) / 2)). Cov(Δ) = (I − P) V_E (I − P)ᵀ: Δ = (I − P) y for the hat matrix P of
//               the line fit over x = (0, C_1..C_n), and since (I − P) x = 0, Δ = (I − P)(y − x) =
//               (I − P) E, so the covariance V_E of the errors (error.* outputs of the
//               evaluation's GUM result, certificate included; E_0 = 0 for the reference level)
//               propagates exactly, to first order in the certified values' uncertainty.
//               The percentages go into extras_json. The zone is one-sided: 0 is the
//               quantity's natural bound, so only the upper limit is guard-banded
//               (pass ⇔ ΔY_max + U <= MPE, fail ⇔ ΔY_max − U > MPE).
//
//   sphere_spacing  one outcome ("<id>") from a sphere evaluation of a ball bar
//               (evaluate/sphere_evaluation.h): value = SD = L − L_cert (mm), U = U(SD), zone
//               [−MPE, +MPE] (VDI/VDE 2634-2 sphere-spacing error).
//   probing_size    likewise from a sphere: value = P_S = D − D_cert (the diameter of the
//               trimmed VDI/VDE 2634-2 fit), U = U(P_S).
//   probing_form    one outcome ("<id>") from the same sphere evaluation's probing_form member
//               (evaluate/probing_form.h): value = P_F, the range of the radial deviations from
//               the LS sphere after the 0.3 % removal (mm), U = U(P_F) (Monte Carlo of P_F and the
//               sphere's certified form, k = 2), zone [0, MPE], only the upper limit
//               guard-banded. Valid only when its Monte Carlo ran; InputError when the result
//               has no probing_form (the certificate states no form).
//
//   flatness_error  one outcome ("<id>") from a flatness error evaluation of an optical flat
//               (evaluate/flatness_error.h): value = F, the range of the signed distances from
//               the LS plane over the certificate's aperture after the 0.3 % removal (mm), U =
//               U(F) (Monte Carlo of F and the flat's own certified form, k = 2), zone [0, MPE],
//               only the upper limit guard-banded (decide_upper_limit).
//
// A result whose summary is not valid (the fit did not converge, ...) is never a pass: every
// outcome of it is inconclusive, with the reason. The run fields of the records (run_id,
// time_utc, scan_id, software) are left for the caller.
//
// Failure modes: InputError "<where>: <member>: ..." for a malformed or missing member (a
// step of the check missing from the result); NumericalError naming the check for a
// linearity the evaluation could not compute (fewer than 3 levels); InputError for a check
// kind that is not derived from the evaluation given.
#pragma once

#include <string>
#include <vector>

#include "core/json_reader.h"
#include "evaluate/decision.h"
#include "evaluate/verification_history.h"
#include "evaluate/verification_plan.h"

namespace tracemet {

// Coverage probability of the linearity's U (the step errors carry their own U and k from the
// evaluation), and the Monte Carlo draws of its simultaneous bound.
inline constexpr double kLinearityCoverageProbability = 0.95;
inline constexpr int kSimultaneousBoundDraws = 20000;

struct CheckOutcome {
  std::string plan_check_id;  // the plan check this outcome belongs to
  CheckKind kind = CheckKind::kStepError;
  HistoryRecord record;       // value, U, k, MPE zone (mm), verdict, quantity, extras
  ConformanceDecision decision;
  std::string reason;         // the decision's reason, or why the outcome is inconclusive
  bool result_valid = true;   // false: the evaluation behind it is not valid (inconclusive)
};

// The outcomes of `check` (step_error or linearity) from a step evaluation result.
// `where` names the result in errors (e.g. the file).
[[nodiscard]] std::vector<CheckOutcome> step_check_outcomes(const Json& step_result,
                                                            const PlanCheck& check,
                                                            const std::string& plan_id,
                                                            const std::string& where);

// The outcome of `check` (sphere_spacing, probing_size or probing_form) from a sphere evaluation
// result (the "result" member of a tracemet.sphere_evaluation/1 file).
[[nodiscard]] std::vector<CheckOutcome> sphere_check_outcomes(const Json& sphere_result,
                                                              const PlanCheck& check,
                                                              const std::string& plan_id,
                                                              const std::string& where);

// The outcome of a flatness_error `check` from a flatness error evaluation result (the "result"
// member of a tracemet.flatness_error_evaluation/1 file).
[[nodiscard]] std::vector<CheckOutcome> flatness_check_outcomes(const Json& flatness_result,
                                                                const PlanCheck& check,
                                                                const std::string& plan_id,
                                                                const std::string& where);

}  // namespace tracemet
