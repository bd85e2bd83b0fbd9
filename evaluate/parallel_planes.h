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
// Sensitivity (for uncertainty propagation, weights held at their converged values): for a point
// p_i of level j with weight w_i, by first-order perturbation of the eigenvector,
//   ∂h_ab/∂p_i = w_i [ −r_i·q − (q·(p_i − m_j))·n + (δ_ja/W_a − δ_jb/W_b)·n ],
//   q = A·(m_a − m_b),  A = Σ_{e=2,3} v_e v_eᵀ/(λ_e − λ₁)  (S's eigenpairs),  W_j = Σ_{i∈j} w_i.
// tests/evaluate/parallel_planes_test.cpp checks it against central differences.
//
// Failure modes (NumericalError with the reason): a level with fewer than 3 points or zero
// total weight, all points collinear (λ₂ ≤ 1e-12·λ₃), or a normal that the data do not determine
// (λ₂ < 4·λ₁: the patches are too narrow for their scatter).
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
  double rms_mm = 0.0;            // RMS of the residuals of all its points (weights ignored)
  double pv_mm = 0.0;             // peak-to-valley (max − min) of those residuals
};

struct ParallelPlanesFit {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit, n·normal_hint >= 0
  std::vector<ParallelPlaneLevel> levels;
  std::vector<std::vector<double>> weights;  // per level, per point (the order given)
  Eigen::Vector3d eigenvalues = Eigen::Vector3d::Zero();  // of S, ascending
  Eigen::Matrix3d tangent_inverse = Eigen::Matrix3d::Zero();  // A
  int iterations = 0;        // IRLS iterations done (0 for a fixed-weight fit)
  bool converged = false;    // true for a fixed-weight fit
  std::string termination = "not run";

  // h_ab = c_a − c_b, mm.
  [[nodiscard]] double height(int a, int b) const {
    return levels[a].offset_mm - levels[b].offset_mm;
  }
  // ∂h_ab/∂p (see above) for a point p of level j with weight w.
  [[nodiscard]] Eigen::Vector3d height_gradient(int a, int b, int j, double w,
                                                const Eigen::Vector3d& p) const;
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
