// Evaluation of a ball bar (sphere-spacing error, VDI/VDE 2634-2 SD) or a single sphere
// (probing errors size P_S and form P_F) against its certificate, with a GUM uncertainty, E_n and
// a verdict.
//
// Method:
//  1. Spheres: detect_spheres (geometry/sphere_fit.h) finds the ball bar's two balls (or the
//     one sphere) in the whole cloud by RANSAC with the certificate's nominal radius, then fits
//     each by geometric least squares on its inliers (|e_i| <= inlier_distance_mm). A ball bar's
//     balls are named A and B in the order of their centres along the scan frame's x.
//  2. Uncertainty by the GUM engine (lib/uncertainty) with the model
//        θ_s = θ̂_s + δ_s + S_s·(ϑ − ϑ̂)           (sphere s: centre and radius)
//        ball bar: L = |c_B − c_A|·[1 − α(T − T_ref)],   SD = L − L_cert
//        sphere:   D = 2r·[1 − α(T − T_ref)],          PS = D − D_cert
//     inputs: δ_s, block "fit.<name>": the fit's random error, either propagated from the
//               per-point covariances (evaluate/cloud_point_terms.h) as Σ_i g_i V_i g_iᵀ,
//               g_i = ∂θ/∂p_i, or the Type A estimate s²·N⁻¹ (ν = n − 4), whichever has the
//               larger trace (both reported). Points are taken as independent.
//             ϑ, block "calibration": the sensor parameters with the calibration's covariance,
//               S_s = Σ_i g_i·∂p_i/∂ϑ: the same calibration error moves every point, so it does
//               not average out (a scale error scales the spacing). Only with a calibration
//               that has a covariance; else omitted with a warning.
//             T, α: thermal expansion to the certificate's reference temperature, with a
//               temperature only (else omitted with a warning).
//             the certified centre distance / diameter, u = U/k.
//     The ball bar's ball diameters are reported too (without a certified value, no error).
//     E_n = |error| / √(U(value)² + U_cert²).
//  3. Verdict (with mpe_mm): error ± U(error) against [−MPE, +MPE] by the decision rule. A
//     result whose fits did not converge is not valid: its verdict is inconclusive.
//  A single sphere is evaluated the VDI/VDE 2634-2 way (evaluate/probing_form.h): the ⌊0.3 %⌋
//  of its points with the largest |e_i| are removed and the sphere refitted; that trimmed fit
//  gives D and P_S (steps 2–3), and the range of its residuals the probing form error P_F with
//  its own Monte Carlo uncertainty and the certified form of the sphere (`probing_form`; only when
//  the certificate has a `form`, else null with a warning). A ball bar's fits are not trimmed.
//  The trimmed residuals make the Type A estimate s² ~1.5 % low (a normal sample without its
//  0.3 % largest |e|); the propagated estimate, the larger on the simulated sphere, is not
//  affected.
//  The fit residuals' RMS and range are reported per sphere as fit diagnostics.
//  What P_S contains: it is the sensor's error of indication of a diameter, so every systematic
//  effect of the sensor is part of its value, not of its U, as for the other VDI/VDE 2634-2
//  errors. On a curved surface the stripe extraction is biased (outwards, on the simulated
//  balls): every point of a ball moves along its normal alike, which cancels in a centre distance
//  but not in a diameter (the simulated 3 mm sphere gives P_S = +0.05..+0.14 µm over 10 seeds,
//  the 2 mm balls +0.2..0.3 µm; tests/evaluate/sphere_evaluation_test.cpp).
//  U(P_S) is the uncertainty of measuring that error (fit, calibration, thermal, certificate),
//  so a diameter taken from this sensor as a measurement result needs P_S as a correction or a
//  bias term; the result's warnings say so.
//
// Failure modes: InputError for invalid options, a certificate that is neither a ball bar nor
// a sphere, a cloud with a non-finite coordinate (named vertex), fewer spheres found than the
// artefact has (says how many, with the nominal radius and the inlier distance), a calibration
// that does not reproduce the cloud's stripe positions; NumericalError for a degenerate fit.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/json_reader.h"
#include "evaluate/artefact_certificate.h"
#include "evaluate/decision.h"
#include "evaluate/probing_form.h"
#include "geometry/point_cloud.h"
#include "geometry/sphere_fit.h"
#include "triangulate/sensor.h"
#include "uncertainty/gum.h"

namespace tracemet {

struct SphereEvaluationOptions {
  // Detection; nominal_radius_mm is taken from the certificate (its value here is ignored).
  SphereDetectionOptions detection;
  // Artefact temperature during the scan, °C, and its standard uncertainty, K (>= 0).
  std::optional<double> temperature_c;
  double u_temperature_k = 0.0;
  double coverage_probability = 0.95;  // of every U, in (0, 1)
  // MPE of the sphere-spacing error (ball bar) or the probing size error (sphere), mm, > 0.
  std::optional<double> mpe_mm;
  DecisionRule decision_rule = DecisionRule::kGuardBanded;
  double max_stripe_mismatch_px = 0.05;  // as in step_evaluation.h, px, > 0
  // A single sphere's trimming and P_F's Monte Carlo (its coverage_probability is replaced by
  // the one above), and the MPE of P_F, mm, > 0 (a verdict against [0, MPE], by decision_rule).
  ProbingFormOptions probing_form;
  std::optional<double> form_mpe_mm;
  void validate() const;  // InputError "sphere evaluation options: <field> ..."
};

struct EvaluatedSphere {
  std::string name;                                   // "A", "B" (ball bar) or "sphere"
  Eigen::Vector3d centre_mm = Eigen::Vector3d::Zero();  // scan frame, fitted
  Eigen::Vector3d u_centre_mm = Eigen::Vector3d::Zero();  // random term only, per axis
  double radius_mm = 0.0;                             // fitted, at the scan temperature
  double diameter_mm = 0.0;                           // D at the reference temperature
  double u_diameter_mm = 0.0, U_diameter_mm = 0.0, k_diameter = 0.0, dof_diameter = 0.0;
  std::size_t points = 0;                             // fitted (inliers)
  double residual_rms_mm = 0.0, residual_range_mm = 0.0;  // fit diagnostics
  double residual_variance_mm2 = 0.0;                 // s²
  int iterations = 0;
  bool converged = false;
};

// The certified quantity: the ball bar's centre distance L, or the sphere's diameter D.
struct EvaluatedSphereQuantity {
  std::string quantity;              // "centre_distance" or "diameter"
  std::string error_name;            // "sphere_spacing_error" or "probing_size_error"
  double nominal_mm = 0.0, certified_mm = 0.0;
  double certified_expanded_uncertainty_mm = 0.0, certified_coverage_factor = 2.0;
  double measured_mm = 0.0;          // at the scan temperature
  double value_mm = 0.0;             // at the reference temperature
  double u_value_mm = 0.0, U_value_mm = 0.0, k_value = 0.0, dof_value = 0.0;
  double error_mm = 0.0;             // value − certified
  double u_error_mm = 0.0, U_error_mm = 0.0, k_error = 0.0, dof_error = 0.0;
  double en = 0.0;
  double u_random_mm = 0.0, u_random_propagated_mm = 0.0, u_random_type_a_mm = 0.0;
  double u_calibration_mm = 0.0, u_thermal_mm = 0.0;
  std::optional<ConformanceDecision> decision;
};

struct SphereEvaluationSummary {
  std::string status = "not run";
  bool valid = false;                  // every fit converged
  std::string random_source = "none";  // "ply_covariance", "sigma_px" or "none"
  std::string random_method;           // "propagated" or "type_a" (the larger trace, per sphere)
  bool calibration_term = false;
  bool thermal_term = false;
  double stripe_mismatch_px = -1.0;
  std::size_t cloud_points = 0, unused_points = 0;  // in no fitted sphere (trimmed ones included)
  // A single sphere: points outside the inlier distance but within kNearShellFactor times it of
  // the sphere (a form error beyond the inlier distance would hide there; warned about).
  std::size_t near_shell_points = 0;
  // With an MPE: the result's verdict; for a sphere with both MPEs, the worse of P_S and P_F
  // (fail before inconclusive before pass).
  std::optional<Verdict> verdict;
  std::vector<std::string> warnings;
};

inline constexpr double kNearShellFactor = 5.0;

struct SphereEvaluation {
  std::string certificate_id, certificate_number;
  ArtefactType artefact_type = ArtefactType::kBallBar;
  std::string calibration_id;
  std::vector<EvaluatedSphere> spheres;
  EvaluatedSphereQuantity result;
  std::optional<ProbingFormResult> probing_form;  // a sphere whose certificate has a form
  uncertainty::GumResult gum;
  SphereEvaluationSummary summary;
  SphereEvaluationOptions options;
};

// `sensor` may be null (no calibration term, no sigma_px covariances, no consistency check).
[[nodiscard]] SphereEvaluation evaluate_spheres(const PointCloud& cloud,
                                                const ArtefactCertificate& certificate,
                                                const SheetOfLightSensor* sensor,
                                                const SphereEvaluationOptions& options = {});

// The "result" member of a tracemet.sphere_evaluation/1 file (docs/formats.md).
[[nodiscard]] Json to_json(const SphereEvaluation& evaluation);

}  // namespace tracemet
