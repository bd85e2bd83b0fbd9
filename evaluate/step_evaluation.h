// Step-height evaluation of a step artefact (step master, step block) against its calibration
// certificate, with a GUM uncertainty per step, E_n, linearity and conformance verdicts.
// (evaluate/step_height.h is the earlier statistics-only evaluation that `tracemet steps` uses.)
//
// Method (seed 000 §5.2 and Table 2; seed 003 §3.2 and eq 21; ISO 5436-1 type A1 in spirit):
//  1. Levels: the histogram level finding of step_height.h (segment_step_levels), oriented so
//     that "up" faces the sensor (n_z < 0 in the scan frame: every camera model looks along +z),
//     matched to the certificate's levels by their heights above the lowest level (nominal
//     within max(match_tolerance_um, match_tolerance_relative·|nominal|), one to one).
//  2. Edge bands: on each level, a band of edge_band_fraction × the level's width along the step
//     axis (its extent in the data, step_height.h level_extent_along) is excluded at both ends;
//     the central part is evaluated.
//  3. One joint robust fit of all central parts with a common normal (parallel_planes.h:
//     IRLS Tukey by default); step height h_k = c_k − c_ref, the distance between the parallel
//     planes of level k and of the certificate's reference level, signed along "up".
//  4. Uncertainty by the GUM engine (lib/uncertainty) with the model
//        H_k = [h_k + δ_k + S_k·(θ − θ̂)]·[1 − α·(T − T_ref)],   E_k = H_k − C_k
//     inputs:  δ = (δ_1..δ_K), joint block "fit": the random error of the fitted heights, its
//                covariance either propagated from the per-point random covariances V_i (PLY
//                cxx..czz, or from sigma_px through the calibration's Jacobian when the cloud has
//                none) as the robust fit's sandwich Σ_i g_ki V_i g_liᵀ, g the random gradient of
//                parallel_planes.h (the influence a_i of the point times √E[ψ²]/σ_i for its σ_i
//                along n: for least squares g = ∂h/∂p_i; holding Tukey's weights fixed made u
//                ~2 % small), or the Type A estimate Σ_i a_ki a_li s_j², s_j² = mean ψ² of each
//                level (least squares: the mean square residual), whichever has the larger trace
//                (both are reported; the Type A one carries
//                ν = min_j (n_j − 1)). Points are taken as independent: the stage term's
//                correlation within a frame is not in the PLY (it moves points along n_d, in the
//                level planes, so its effect on heights is second order).
//              θ, joint block "calibration": every sensor parameter with the calibration's joint
//                covariance. S_k = Σ_i g_ki·∂p_i/∂θ, g = ∂h/∂p_i (the derivative, with ψ':
//                parallel_planes.h; triangulate/point_uncertainty.h point_jacobian_at at every
//                fitted point): the calibration error is the same for
//                all points, so it does not average out (a scale error scales every height).
//                Only with a calibration that has a covariance; else omitted with a warning.
//              T (°C, u from the user) and α (1/K, certificate): thermal expansion of the
//                artefact to its reference temperature T_ref; omitted with a warning when no
//                temperature is given.
//              C_k, the certified heights with u = U_k/k_k (normal, ν = ∞).
//     outputs: H_k (the measured height at T_ref) with u, ν_eff, k, U; E_k (error of
//              indication against the certificate), whose U includes the certificate's.
//     E_n = |E_k| / √(U(H_k)² + U_cert,k²)  (ISO 13528 style; ≤ 1: agreement).
//  5. Linearity (seed 003 eq 21): δ = ΔY_max / FS × 100 %, ΔY_max the largest deviation of the
//     measured level heights from the least-squares line through (certified, measured) of all
//     levels (the reference at (0, 0)), FS the certified range. Needs >= 3 levels.
//  6. Verdicts (optional, with mpe_mm): per step E_k ± U(E_k) against [−MPE, +MPE] by the
//     decision rule (decision.h), combined into an overall verdict (worst). A result whose fit
//     did not converge is not valid: every verdict is then "inconclusive", never "pass".
//
// Failure modes: InputError for invalid options, a certificate that is not a step artefact, a
// cloud with a non-finite coordinate (named vertex), levels that do not match the certificate
// (names the certificate levels that are missing or the measured levels without a match), too
// few points in a level's central part (names the level), a calibration whose laser plane does
// not reproduce the cloud's stripe positions (the cloud was reconstructed with another
// calibration); NumericalError for a degenerate geometry (step_height.h, parallel_planes.h).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/json_reader.h"
#include "evaluate/artefact_certificate.h"
#include "evaluate/decision.h"
#include "evaluate/parallel_planes.h"
#include "evaluate/step_height.h"
#include "geometry/point_cloud.h"
#include "triangulate/sensor.h"
#include "uncertainty/gum.h"

namespace tracemet {

struct StepEvaluationOptions {
  // Level finding (its edge_margin_mm is not used here: see edge_band_fraction).
  StepHeightOptions segmentation;
  // Excluded at each end of every level, as a fraction of the level's width along the step
  // axis, in [0, 0.5). Default 1/3: the central third is evaluated.
  double edge_band_fraction = 1.0 / 3.0;
  ParallelPlanesOptions fit;
  // A level's central part needs at least this many points, >= 10.
  std::size_t min_points_per_level = 200;
  // Matching measured levels to certified ones: |measured − nominal| (both above the lowest
  // level) ≤ max(match_tolerance_um, match_tolerance_relative·|nominal|). > 0 and in (0, 1).
  double match_tolerance_um = 5.0;
  double match_tolerance_relative = 0.1;
  // Artefact temperature during the scan, °C, and its standard uncertainty, K (>= 0). Without a
  // temperature the thermal term is left out (a warning says so).
  std::optional<double> temperature_c;
  double u_temperature_k = 0.0;
  double coverage_probability = 0.95;  // of every U, in (0, 1)
  // Maximum permissible error of a step height, mm, > 0; no verdicts without it.
  std::optional<double> mpe_mm;
  DecisionRule decision_rule = DecisionRule::kGuardBanded;
  // With a calibration and a cloud with (u, v): the median distance between the recorded stripe
  // positions and the re-projection of the points must be below this, px (> 0).
  double max_stripe_mismatch_px = 0.05;
  void validate() const;  // InputError "step evaluation options: <field> ..."
};

struct EvaluatedLevel {
  std::string name;                // certificate level name
  double nominal_mm = 0.0;         // above the reference level (0 for the reference)
  bool reference = false;
  std::size_t points_in_level = 0;  // found by the segmentation
  std::size_t points_used = 0;      // in the central part (fitted)
  double width_mm = 0.0;            // extent along the step axis in the data
  double axis_start_mm = 0.0;       // start of that extent: min of axis·p, the segmentation axis
                                    // (step_axis before its projection into the planes)
  double edge_band_mm = 0.0;        // excluded at each end
  ParallelPlaneLevel fit;           // offset, weights summary, residual RMS / PV, σ̂
  // s_j² = mean of ψ² = (w·r)² over the central part (least squares: the mean square residual),
  // the Type A estimate of the sandwich's E[ψ²].
  double residual_variance_mm2 = 0.0;
};

struct EvaluatedStep {
  std::string name;                      // certificate step (level) name
  double nominal_mm = 0.0, certified_mm = 0.0;
  double certified_expanded_uncertainty_mm = 0.0, certified_coverage_factor = 2.0;
  double measured_height_mm = 0.0;       // h_k from the fit, at the scan temperature
  double height_mm = 0.0;                // H_k at the reference temperature
  double u_height_mm = 0.0, U_height_mm = 0.0, k_height = 0.0, dof_height = 0.0;
  double error_mm = 0.0;                 // E_k = H_k − C_k
  double u_error_mm = 0.0, U_error_mm = 0.0, k_error = 0.0, dof_error = 0.0;
  double en = 0.0;                       // E_n
  // Standard-uncertainty components of H_k, mm.
  double u_random_mm = 0.0;              // the one used (see random_method)
  double u_random_propagated_mm = 0.0;   // from the per-point covariances (0 if none)
  double u_random_type_a_mm = 0.0;       // from the fit residuals
  double u_calibration_mm = 0.0;         // 0 without a calibration covariance
  double u_thermal_mm = 0.0;             // 0 without a temperature
  std::optional<ConformanceDecision> decision;  // with an MPE
};

struct StepLinearity {
  bool computed = false;
  std::string reason;           // why not, when not computed
  double slope = 0.0, intercept_mm = 0.0;
  double max_deviation_mm = 0.0;  // ΔY_max
  double full_scale_mm = 0.0;     // FS
  double linearity_percent = 0.0;
};

struct StepEvaluationSummary {
  std::string status = "not run";   // "ok" when evaluate_steps returns
  bool valid = false;               // the fit converged and every check passed
  std::string random_source = "none";  // "ply_covariance", "sigma_px" or "none"
  std::string random_method;           // "propagated" or "type_a"
  bool calibration_term = false;       // θ with a covariance was propagated
  bool thermal_term = false;
  double stripe_mismatch_px = -1.0;    // median, -1 if not checked
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();         // common normal, facing the sensor
  Eigen::Vector3d step_axis = Eigen::Vector3d::UnitX();  // across the edges
  int fit_iterations = 0;
  bool fit_converged = false;
  std::string fit_termination;
  std::optional<Verdict> verdict;      // overall, with an MPE
  std::vector<std::string> warnings;
};

struct StepEvaluation {
  std::string certificate_id, certificate_number, reference_level;
  std::string calibration_id;          // "" without a calibration
  std::vector<EvaluatedLevel> levels;  // by height, lowest first
  std::vector<EvaluatedStep> steps;    // in the certificate's order
  StepLinearity linearity;
  uncertainty::GumResult gum;          // the whole budget (inputs, Jacobian, per-output budgets)
  StepEvaluationSummary summary;
  StepEvaluationOptions options;
};

// `sensor` may be null (then no calibration term, no sigma_px covariances, no consistency
// check). See the header comment for the method and the failure modes.
[[nodiscard]] StepEvaluation evaluate_steps(const PointCloud& cloud,
                                            const ArtefactCertificate& certificate,
                                            const SheetOfLightSensor* sensor,
                                            const StepEvaluationOptions& options = {});

// The "result" member of a tracemet.step_evaluation/1 file (docs/formats.md).
[[nodiscard]] Json to_json(const StepEvaluation& evaluation);

}  // namespace tracemet
