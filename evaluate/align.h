// Alignment of a scan to a CAD mesh (seed 004 section 3.6.2): a coarse start (given, or from
// principal axes with the ambiguous flips tried) and the fine alignment by point-to-plane ICP
// against the exact surface of the triangles (evaluate/mesh_distance.h), with a robust loss,
// trimming and the covariance of the pose.
//
// ICP iteration k: every scan point p_i, moved by the current pose T (cad_from_scan), q_i = T p_i,
// gets its closest surface point s_i with the unit pseudo-normal n_i; residual r_i = n_i·(q_i − s_i).
// The pose update is a left perturbation about the moved centroid c' = T c of the scan
// (evaluate/uncertain_transform.h pose_difference_about; the
// centroid is subtracted so that rotation and translation are decoupled and well scaled):
//   T ← [R(ω), c' − R(ω) c' + δ] ∘ T,   ∂r_i/∂(ω, δ) = ((q_i − c') × n_i, n_i),
// solved by one step per correspondence update: the IRLS step of the weighted normal equations
// Σ w JᵀJ x = −Σ w r J from a poor start, Newton's step (Hessian Σ ψ'(r) JᵀJ, quadratic
// convergence) once the previous step was shorter than 10 standard uncertainties of the pose
// (IRLS alone converges linearly, ~0.17 per iteration for Tukey). Weights: Huber or Tukey of
// r_i / (k σ), σ = 1.4826 · median |r_i| (the robust scale of this iteration, so that the first
// iterations of a poor start are tolerant and the last ones are not); points beyond
// max_distance_mm and the largest trim_fraction of |r| get weight 0.
// A 6×6 normal matrix is solved per iteration rather than handing 10⁵ residuals to Ceres: the
// correspondences change every iteration and each solve is one Gauss-Newton step anyway.
// Coarse to fine (IcpOptions::coarse_levels): the scan points are put in Morton order
// (geometry/spatial_order.h: neighbouring queries hit neighbouring cells and triangles) and the
// first levels iterate on every 64th, then every 8th of them, each to convergence; the last
// iterations are on all points. The closest points are exact on every level.
//
// Covariance of the pose (the 6 parameters (ω rad, δ mm) of the perturbation above, about the
// c' of the final full-data linearisation, i.e. the evaluation whose step met the convergence
// criterion, or the returned pose when it did not converge; a converged last step moves the
// pose by less than convergence_sigma_fraction of its standard uncertainty, so another pass at
// the returned pose would change the reported figures only by that order, and is saved):
// the M-estimator sandwich H⁻¹ B H⁻¹ · n/(n − 6) with H = Σ ψ'(r_i) J_iᵀJ_i and
// B = Σ ψ(r_i)² J_iᵀJ_i (Huber 1981, 7.6), i.e. the residual variance is estimated from the fit.
// It assumes independent residuals: on real scans, where the CAD differs from the part by form
// errors correlated over large areas, it is a lower bound (documented in the result).
//
// Units: mm, rad. Failure modes: InputError for invalid options, fewer than kMinIcpPoints
// finite points; NumericalError when fewer than kMinIcpPoints correspondences survive the
// rejection or the normal matrix is singular in every direction. A pose that slides along a
// symmetry (rank-deficient normal matrix: a plane, a cylinder) is solved in the least-norm sense
// and reported in IcpSummary::warnings and weak_directions.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "core/json_reader.h"
#include "evaluate/mesh_distance.h"
#include "evaluate/parallel_planes.h"
#include "evaluate/uncertain_transform.h"

namespace tracemet {

inline constexpr std::size_t kMinIcpPoints = 12;

struct IcpOptions {
  // Iterations per level (coarse levels and the full data each get up to this many).
  int max_iterations = 60;
  // Converged when a step rotates by less than rotation_tolerance_rad and translates (at the
  // centroid) by less than translation_tolerance_mm, or (convergence_sigma_fraction > 0) when
  // the step is shorter than convergence_sigma_fraction standard uncertainties of the pose:
  //   sqrt(xᵀ A x) / s < convergence_sigma_fraction,
  // x the step (ω rad, δ mm), A = Σ w J ᵀJ the iteration's normal matrix and
  // s² = Σ w r² / (Σ w − 6) its residual variance (mm²): the step's Mahalanobis length under
  // the Gauss-Newton covariance s² A⁻¹ (dimensionless). At 1e-3 the steps still to come change
  // the pose by a thousandth of its uncertainty. The absolute tolerances decide noise-free data
  // (s → 0). The reported covariance is not this one: it is the sandwich of the final
  // full-data linearisation (see above).
  double translation_tolerance_mm = 1e-8;
  double rotation_tolerance_rad = 1e-10;
  double convergence_sigma_fraction = 1e-3;  // >= 0; 0: the absolute tolerances only
  // Coarse to fine: up to coarse_levels levels before the full data, level l (0 the coarsest)
  // on every level_stride^(coarse_levels − l)-th point of the scan in Morton order (an even,
  // deterministic subsample), each iterated to convergence (the criterion above, with the
  // level's own s and A), as long as a level keeps >= min_level_points points. The last
  // iterations, the convergence decision and the covariance are always on all points. 0: all
  // iterations on all points.
  int coarse_levels = 2;               // in [0, 8]
  int level_stride = 8;                // >= 2
  std::size_t min_level_points = 1000; // >= kMinIcpPoints
  RobustLoss loss = RobustLoss::kTukey;  // the losses of evaluate/parallel_planes.h
  // k of the loss in units of the robust σ: Tukey 4.685, Huber 1.345 (95 % efficiency at the
  // normal distribution). <= 0: that default for the loss.
  double loss_k = 0.0;
  double trim_fraction = 0.0;  // in [0, 0.5): the largest |r| dropped every iteration
  // Points farther than this from the surface get weight 0, mm; +inf: no limit.
  double max_distance_mm = std::numeric_limits<double>::infinity();
  // Floor of σ, mm, so that noise-free data keeps finite weights (well below any real noise).
  double min_sigma_mm = 1e-9;
  int threads = 0;  // correspondence search; 0 = all cores, 1 = this thread only
  void validate() const;  // InputError "icp options: <field> ..."
};

struct IcpIteration {
  std::size_t points = 0;        // points evaluated (a subsample on the coarse levels)
  double rms_mm = 0.0;           // RMS of the weighted residuals of the used points
  double robust_sigma_mm = 0.0;  // σ of the weights
  std::size_t used = 0;          // points with weight > 0
  double step_rotation_rad = 0.0, step_translation_mm = 0.0;
  double step_sigmas = 0.0;  // the step's Mahalanobis length sqrt(xᵀAx)/s (IcpOptions)
};

struct IcpSummary {
  bool converged = false;
  std::string termination = "not run";  // "converged", "max_iterations"
  int iterations = 0;       // all levels (history has one entry per iteration)
  int full_iterations = 0;  // on all points
  std::size_t points = 0;   // finite scan points given
  // Statistics and covariance from the final full-data linearisation: the pose before the
  // last step when it converged (that step is below the tolerances, so below
  // convergence_sigma_fraction of the uncertainty), else the returned pose.
  std::size_t points_used = 0;  // weight > 0 at the final linearisation
  double rms_mm = 0.0;          // RMS of the residuals of the used points there
  double robust_sigma_mm = 0.0;
  // Pose covariance, (ω rad, δ mm) about covariance_centre_mm (the scan centroid moved by the
  // pose of the final linearisation).
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Vector3d covariance_centre_mm = Eigen::Vector3d::Zero();
  // Unit directions of (ω, δ) space with a normal-matrix eigenvalue below 1e-10 of the largest
  // (the pose is not determined along them; their variance is reported as +inf).
  std::vector<Eigen::Matrix<double, 6, 1>> weak_directions;
  std::vector<IcpIteration> history;
  std::vector<std::string> warnings;
};

struct IcpResult {
  Eigen::Isometry3d cad_from_scan = Eigen::Isometry3d::Identity();
  IcpSummary summary;
};

// Fine alignment of `scan_points` (mm, scan frame) to `cad`, from `initial_cad_from_scan`.
// Non-finite points are skipped (counted out of IcpSummary::points).
[[nodiscard]] IcpResult align_icp(const std::vector<Eigen::Vector3d>& scan_points,
                                  const MeshDistance& cad,
                                  const Eigen::Isometry3d& initial_cad_from_scan,
                                  const IcpOptions& options = {});

// Coarse alignment without a start: the scan's and the mesh surface's centroids and principal
// axes (area-weighted for the mesh) matched, for each of the 4 proper sign flips of the axes
// (the principal axes fix a frame only up to them); each candidate is refined by a few ICP
// iterations and the one with the smallest 90th percentile of the point-to-surface distances
// wins (robust to 10 % outliers; not the ICP's σ, which a wrong flip of a nearly symmetric part
// can make small). Ambiguous when two principal moments are nearly equal (a warning is added
// then: supply --init or datums). The principal axes of a partial scan differ from the whole
// CAD's: give a start (--init) for scans that see a small part of the model.
struct CoarseAlignment {
  Eigen::Isometry3d cad_from_scan = Eigen::Isometry3d::Identity();
  std::vector<double> candidate_score_mm;  // per flip: the 90th percentile distance, mm
  int chosen = -1;
  std::vector<std::string> warnings;
};
[[nodiscard]] CoarseAlignment coarse_align_principal_axes(
    const std::vector<Eigen::Vector3d>& scan_points, const MeshDistance& cad,
    const IcpOptions& refine_options = {}, int refine_iterations = 8);

// The result as cad_from_scan with its covariance in the convention of
// evaluate/uncertain_transform.h (rotation about the scan origin), e.g. as an lts_from_element
// input of the master-piece chain (evaluate/frame_chain.h). Undetermined directions give an
// infinite covariance there too.
[[nodiscard]] UncertainTransform to_uncertain_transform(const IcpResult& result);

[[nodiscard]] Json to_json(const IcpOptions& options);
[[nodiscard]] Json to_json(const IcpSummary& summary);

}  // namespace tracemet
