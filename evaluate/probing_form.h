// Probing form error P_F of an optical sensor on a certified reference sphere (VDI/VDE 2634-2
// quality parameter P_F), with its uncertainty, and the trimmed sphere fit that the probing size
// error P_S (evaluate/sphere_evaluation.h) is computed from.
//
// What P_F is (the definition verify and the history use):
//   P_F = max e_i − min e_i, the range of the radial deviations e_i = |p_i − c| − r of the
//   sphere's points from their least-squares (Gaussian, geometric) sphere with free radius, after
//   removing the ⌊0.003·N⌋ points with the largest |e_i| (VDI/VDE 2634-2 lets up to 0.3 % of the
//   points be left out) and refitting once. The sphere's points are those the detection took
//   (|e_i| <= inlier_distance_mm of geometry/sphere_fit.h from the detected sphere); points near
//   the sphere but beyond that distance are counted and warned about (P_F would understate a
//   form error larger than the inlier distance).
//   The sphere's own form is part of the measured points and so of P_F (as in VDI/VDE 2634-2: a
//   sphere suitable for the test has a certified form small against the MPE).
//
// Its uncertainty (GUM, k = 2):
//   u_random    the Monte Carlo standard deviation of P_F (JCGM 101): every point perturbed by
//               its own covariance (the PLY's cxx..czz, else from sigma_px through the
//               calibration, evaluate/cloud_point_terms.h), the fit, the 0.3 % removal and the
//               refit repeated in each trial. The measured points already carry one dose of
//               noise, so the trials see √2× the noise: for a noise-dominated P_F this u is up to
//               √2 too large (conservative), and the MC mean exceeds P_F by the noise bias, which
//               is reported, never subtracted (as for the flatness error F, flatness_error.h).
//   u_artefact  the sphere's own form: a range of a sum differs from the sensor's own range by at
//               most the artefact's range F_s; taken as rectangular on [−F_s, +F_s] with F_s the
//               certified form (u_s = U_s/k_s): u_artefact² = (F_s² + u_s²)/3.
//   u_calibration  with a calibration covariance (ProbingFormCalibration; evaluate_spheres gives
//               it when the calibration has one): a second Monte Carlo over the calibration alone,
//               each trial moving every point by ∂p_i/∂θ·δθ with one δθ ~ N(0, Cov(θ)) for all
//               points, then the fit, removal and refit; its standard deviation. An affine
//               calibration error turns the sphere into an ellipsoid, a distortion error (k1)
//               bends it: both change P_F. First order in δθ per point (as the step and sphere
//               evaluations' calibration terms), exact in the removal and the range, which are
//               not smooth: a first-order propagation through the two points that bound the
//               range overstated a 3σ change twelvefold (the extremes are removed or replaced as
//               they move; tests/evaluate/sphere_evaluation_test.cpp). The noise and the
//               calibration are independent inputs: their u are combined in quadrature.
//   Left out: temperature (a uniform expansion keeps a sphere a sphere).
//   U = 2·√(u_random² + u_artefact² + u_calibration²).
//
// The value compared to [0, MPE] is P_F itself, with U (decide_upper_limit, evaluate/decision.h).
// A result that is not valid (no Monte Carlo: no per-point covariances, trials = 0 or fewer than
// kMinProbingFormPoints points; a fit that did not converge) is never a pass: inconclusive.
//
// Failure modes: InputError for invalid options, covariances (or calibration Jacobians, or a
// calibration covariance of another size than theirs) of another count than the points,
// a non-finite point or a non-finite or non-positive-semi-definite covariance (naming the point,
// by its vertex number when `vertex_ids` are given); NumericalError when a fit degenerates
// (coplanar points; in a Monte Carlo trial, naming it).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "evaluate/artefact_certificate.h"
#include "evaluate/decision.h"
#include "evaluate/flatness.h"  // kVdi2634OutlierFraction
#include "evaluate/range_monte_carlo.h"
#include "geometry/sphere_fit.h"

namespace tracemet {

// With fewer points P_F is not valid: the 0.3 % rule then removes at most two points and P_F is
// the range of a few single extremes, not a surface measurement.
inline constexpr std::size_t kMinProbingFormPoints = 1000;
inline constexpr double kProbingFormCoverageFactor = 2.0;

struct ProbingFormOptions {
  double outlier_fraction = kVdi2634OutlierFraction;  // points removed, [0, 0.5)
  // Monte Carlo trials (each ~2 ms for 3e4 points), >= 20; u is resolved to ~5 % by 200;
  // 0 evaluates P_F without an uncertainty (not valid: never a pass).
  int monte_carlo_trials = 200;
  std::uint64_t seed = 1;  // the trials' streams; the same seed gives the same result
  int threads = 0;         // for the trials, 0 = TBB's default; the result does not depend on it
  double coverage_probability = 0.95;  // of the Monte Carlo interval, in (0, 1)
  void validate() const;  // InputError "probing form options: <field> ..."
};

struct ProbingFormResult {
  // The trimmed fit: indices of the kept points (into the given points; evaluate_spheres maps
  // them to the cloud's vertices), residuals, N⁻¹.
  SphereFit fit;
  std::vector<std::size_t> removed;  // the same indexing, ascending
  std::size_t points_given = 0, points_used = 0, points_removed = 0;
  double value_mm = 0.0;             // P_F of the kept points
  double residual_min_mm = 0.0, residual_max_mm = 0.0, rms_mm = 0.0;
  // Monte Carlo of P_F.
  bool evaluated = false;            // the Monte Carlo ran
  bool valid = false;                // evaluated, and every fit (trials included) converged
  std::string status = "not run";    // "ok", or why the result is not valid
  int trials = 0, trials_not_converged = 0;
  std::uint64_t seed = 0;
  TrialSummary monte_carlo;          // of P_F over the trials (u_mm is u_random)
  // The artefact's form and the combined uncertainty.
  double certified_form_mm = 0.0, certified_expanded_uncertainty_mm = 0.0,
         certified_coverage_factor = 2.0;
  double u_random_mm = 0.0, u_artefact_mm = 0.0, u_calibration_mm = 0.0;
  bool calibration_evaluated = false;  // the calibration Monte Carlo ran (u_calibration)
  TrialSummary calibration_monte_carlo;
  double u_value_mm = 0.0, U_value_mm = 0.0;
  double k_value = kProbingFormCoverageFactor;
  std::optional<double> mpe_mm;
  std::optional<ConformanceDecision> decision;  // with an MPE (finish_probing_form)
  ProbingFormOptions options;
};

// The calibration's share of the points' errors: ∂p_i/∂θ per point (3 × N, mm per unit of each
// sensor parameter, in the points' order) and Cov(θ) (N × N).
struct ProbingFormCalibration {
  std::vector<Eigen::Matrix<double, 3, Eigen::Dynamic>> point_jacobians;
  Eigen::MatrixXd covariance;
};

// P_F of `points` (the sphere's points) with their covariances (same size, mm²; empty: no Monte
// Carlo, the result is not valid), the fit started at `start` (e.g. the detected sphere).
// `certified_form` is the sphere's certified form deviation (ArtefactCertificate::form);
// `vertex_ids`, when given (same size), name the points in errors; `calibration`, when given,
// adds u_calibration. No decision: finish_probing_form makes it.
[[nodiscard]] ProbingFormResult evaluate_probing_form(
    const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Matrix3d>& covariances,
    const Sphere& start, const CertifiedValue& certified_form, const ProbingFormOptions& options = {},
    const std::vector<std::size_t>& vertex_ids = {},
    const ProbingFormCalibration* calibration = nullptr);

// With an MPE (mm, > 0) decides P_F against [0, MPE] by `rule`: inconclusive whenever the result
// is not valid; without one clears the decision.
void finish_probing_form(ProbingFormResult& result, std::optional<double> mpe_mm, DecisionRule rule);

// The "probing_form" member of a sphere evaluation result (docs/formats.md).
[[nodiscard]] Json to_json(const ProbingFormResult& result);

}  // namespace tracemet
