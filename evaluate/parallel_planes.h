// Parallel planes with a common normal: one joint least-squares fit of several plane patches
// (the levels of a step artefact) that share one unit normal n and have one offset c_j each,
//   minimise Σ_j Σ_{i∈j} w_i (n·p_i − c_j)²   subject to |n| = 1,
// so that the distance between two levels a, b is h_ab = c_a − c_b = n·(m_a − m_b), m_j the
// weighted centroid of level j (ISO 5436-1 type A1 step height: two parallel planes). For fixed
// weights the solution is closed form: c_j = n·m_j and n is the eigenvector of the smallest
// eigenvalue λ₁ of the pooled within-level scatter S = Σ_j Σ_{i∈j} w_i (p_i − m_j)(p_i − m_j)ᵀ.
//
// Robust weights by iteratively reweighted least squares (Huber 1964 / Beaton–Tukey 1974, the
// "robust estimation" of seed 000 §5.2), written here on Eigen (PCL is not a dependency): per
// level the robust scale σ̂_j = 1.4826·MAD of the residuals r_i = n·p_i − c_j, then
//   Tukey biweight  w = (1 − (r/cσ̂)²)² for |r| < cσ̂, else 0     (c = 4.685: 95 % efficiency)
//   Huber           w = min(1, cσ̂/|r|)                          (c = 1.345: 95 % efficiency)
// starting from ordinary least squares (w = 1), until the offsets and the normal change by less
// than ParallelPlanesOptions::convergence_mm.
//
// Sensitivity (for uncertainty propagation): the fit is the M-estimator that solves, for its
// final scales σ_j (held fixed: for errors symmetric about the planes the scale's influence on
// the planes vanishes to first order),
//   F(θ) = Σ_j Σ_{i∈j} ψ_j(r_i) ∂r_i/∂θ = 0,   θ = (α, d):
//   n = (n̂ + Eα)/|n̂ + Eα|,  c_j = n·m_j + d_j  (m_j held at the solution),
// ψ(r) = w(r)·r (least squares ψ = r; a fixed-weight fit ψ = w_i r), E = [v_2 v_3] the tangent
// basis, t_i = Eᵀ(p_i − m_j). H = ∂F/∂θ is built from the slopes ψ'(r_i) (Tukey
// (1 − u)(1 − 5u), u = (r/C_j)² < 1, else 0; Huber 1 for |r| ≤ C_j, else 0; least squares and
// fixed weights w_i; C_j = c·max(σ̂_j, min_scale_mm)):
//   H_αα = Σ ψ'_i t_i t_iᵀ − I·Σ ψ_i r_i,  H_αd_j = −Σ_{i∈j} ψ'_i t_i,  H_d_j d_j = Σ_{i∈j} ψ'_i.
// With β = H⁻¹ L, L = (Eᵀ(m_a − m_b), e_a − e_b) (h_ab = c_a − c_b), a point's influence is
//   a_i = β_d_j − β_α·t_i  (along n),   τ_i = −ψ_i·Eβ_α  (in the planes), and
//   ∂h_ab/∂p_i = ψ'_i a_i·n + τ_i   (point_height_gradient: the derivative, for a perturbation
//                                   common to all points, e.g. the calibration's).
// For a fixed-weight fit (ψ' = w) this is the first-order perturbation of the eigenvector,
//   ∂h_ab/∂p_i = w_i [ −r_i·q − (q·(p_i − m_j))·n + (δ_ja/W_a − δ_jb/W_b)·n ],
//   q = A·(m_a − m_b),  A = Σ_{e=2,3} v_e v_eᵀ/(λ_e − λ₁)  (S's eigenpairs),  W_j = Σ_{i∈j} w_i.
// Random errors: the height's error is Σ_i ψ(n·ε_i)·a_i (the influence function), whose variance
// for a point noise of σ_i along n is a_i²·E[ψ(r)²], r ~ N(0, σ_i²): the M-estimator's sandwich
// σ²·E[ψ²]/E[ψ']² (Huber 1964), NOT Σ (∂h/∂p_i)² σ_i² — ψ' varies within ±σ, so the linearisation
// at the observed residuals overstates it (Tukey c = 4.685: u ×1.05 at the normal) and holding the
// weights fixed, σ²·E[w²]/E[w]², understates it (Tukey: sd ×1.007 of least squares instead of
// ×1.026; Huber c = 1.345: ×1.006 instead of ×1.026). random_height_gradient is
// √E[ψ²]/σ_i·a_i·n + τ_i, so that gᵀV_i g is that variance (random_weight: √E[ψ²]/σ_i in closed
// form from the truncated normal moments; w_i for least squares and fixed weights, where it is
// the derivative).
// tests/evaluate/parallel_planes_test.cpp checks the derivative against central differences
// (fixed weights, and the IRLS fits at a fixed scale) and the random gradient's normalised height
// errors over many draws for every loss.
//
// Failure modes (NumericalError with the reason): a level with fewer than 3 points or zero
// total weight, all points collinear (λ₂ ≤ 1e-12·λ₃), or a normal that the data do not determine
// (λ₂ < 4·λ₁: the patches are too narrow for their scatter), a singular H (a robust fit whose
// ψ' sums to <= 0 on a level: nearly every point in Tukey's descending part).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/json_reader.h"

namespace tracemet {

enum class RobustLoss { kNone, kHuber, kTukey };
[[nodiscard]] std::string to_string(RobustLoss loss);  // "none", "huber", "tukey"
// InputError "<where>: unknown robust loss ..." for other names.
[[nodiscard]] RobustLoss parse_robust_loss(const std::string& name, const std::string& where);

struct ParallelPlanesOptions {
  RobustLoss loss = RobustLoss::kTukey;
  // c, in units of the robust scale σ̂_j; > 0. 4.685 for Tukey, use 1.345 for Huber.
  double tuning_constant = 4.685;
  int max_iterations = 50;        // IRLS iterations after the least-squares start, >= 1
  double convergence_mm = 1e-9;   // stop when every offset and 1 mm × |Δn| change less; > 0
  // Floor of σ̂_j, mm, > 0: noise-free data would otherwise give σ̂ = 0 and reject everything.
  double min_scale_mm = 1e-7;
  void validate() const;  // InputError "parallel planes options: <field> ..."
};

struct ParallelPlaneLevel {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  // weighted, m_j
  double offset_mm = 0.0;         // c_j = n·m_j (plane n·p = c_j)
  std::size_t points = 0;         // points given for this level
  double weight_sum = 0.0;        // W_j
  std::size_t down_weighted = 0;  // weight < 0.5
  std::size_t rejected = 0;       // weight 0 (Tukey only)
  double robust_scale_mm = 0.0;   // σ̂_j of the last iteration (before the floor)
  double loss_threshold_mm = 0.0;  // C_j = c·max(σ̂_j, min_scale_mm); 0 without a robust loss
  double rms_mm = 0.0;            // RMS of the residuals of all its points (weights ignored)
  double pv_mm = 0.0;             // peak-to-valley (max − min) of those residuals
};

// A point's influence on a height (see above): a_i along n, τ_i in the planes.
struct HeightInfluence {
  double normal_coefficient = 0.0;                        // a_i
  Eigen::Vector3d tangential = Eigen::Vector3d::Zero();  // τ_i, mm⁰ (∂h/∂p ⟂ n)
};

struct ParallelPlanesFit {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit, n·normal_hint >= 0
  std::vector<ParallelPlaneLevel> levels;
  std::vector<std::vector<double>> weights;  // per level, per point (the order given)
  // ψ'(r_i) per level, per point (see above): = weights for least squares and fixed weights.
  std::vector<std::vector<double>> slopes;
  Eigen::Vector3d eigenvalues = Eigen::Vector3d::Zero();  // of S, ascending
  Eigen::Matrix3d tangent_inverse = Eigen::Matrix3d::Zero();  // A (of the weights, ψ' = w)
  Eigen::Matrix<double, 3, 2> tangent_basis = Eigen::Matrix<double, 3, 2>::Zero();  // E
  Eigen::MatrixXd sensitivity_inverse;  // H⁻¹, (2 + levels)², order (α_1, α_2, d_0, d_1, ...)
  RobustLoss loss = RobustLoss::kNone;  // of the IRLS fit; kNone for least squares, fixed weights
  int iterations = 0;        // IRLS iterations done (0 for a fixed-weight fit)
  bool converged = false;    // true for a fixed-weight fit
  std::string termination = "not run";

  // h_ab = c_a − c_b, mm.
  [[nodiscard]] double height(int a, int b) const {
    return levels[a].offset_mm - levels[b].offset_mm;
  }
  // For point t of level j (weights[j][t], slopes[j][t]) at p, of h_ab (see above):
  [[nodiscard]] HeightInfluence height_influence(int a, int b, int j, std::size_t t,
                                                 const Eigen::Vector3d& p) const;
  // ∂h_ab/∂p = ψ'·a·n + τ.
  [[nodiscard]] Eigen::Vector3d point_height_gradient(int a, int b, int j, std::size_t t,
                                                      const Eigen::Vector3d& p) const;
  // random_weight(j, t, σ)·a·n + τ for a point whose noise has 1σ = sigma_n_mm along n.
  [[nodiscard]] Eigen::Vector3d random_height_gradient(int a, int b, int j, std::size_t t,
                                                       const Eigen::Vector3d& p,
                                                       double sigma_n_mm) const;
  // √E[ψ(r)²]/σ for r ~ N(0, σ²), σ = sigma_n_mm, with level j's threshold; weights[j][t] for
  // least squares, fixed weights or σ <= 0.
  [[nodiscard]] double random_weight(int j, std::size_t t, double sigma_n_mm) const;
};

// The closed-form fit for the given weights (weights[j][t] of point levels[j][t], >= 0).
[[nodiscard]] ParallelPlanesFit fit_parallel_planes_weighted(
    const std::vector<Eigen::Vector3d>& points, const std::vector<std::vector<std::size_t>>& levels,
    const std::vector<std::vector<double>>& weights, const Eigen::Vector3d& normal_hint);

// IRLS fit (options.loss); kNone is the plain least-squares fit.
[[nodiscard]] ParallelPlanesFit fit_parallel_planes(
    const std::vector<Eigen::Vector3d>& points, const std::vector<std::vector<std::size_t>>& levels,
    const Eigen::Vector3d& normal_hint, const ParallelPlanesOptions& options = {});

[[nodiscard]] Json to_json(const ParallelPlanesOptions& options);

}  // namespace tracemet
