#include "evaluate/align.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

#include "core/error.h"
#include "geometry/spatial_order.h"

namespace tracemet {

using Eigen::Isometry3d;
using Eigen::Matrix3d;
using Eigen::Vector3d;

void IcpOptions::validate() const {
  const std::string c = "icp options";
  require(max_iterations >= 1, c, "max_iterations must be >= 1");
  require(translation_tolerance_mm > 0.0 && std::isfinite(translation_tolerance_mm), c,
          "translation_tolerance_mm must be finite and > 0");
  require(rotation_tolerance_rad > 0.0 && std::isfinite(rotation_tolerance_rad), c,
          "rotation_tolerance_rad must be finite and > 0");
  require(convergence_sigma_fraction >= 0.0 && std::isfinite(convergence_sigma_fraction), c,
          "convergence_sigma_fraction must be finite and >= 0");
  require(coarse_levels >= 0 && coarse_levels <= 8, c, "coarse_levels must be in [0, 8]");
  require(level_stride >= 2, c, "level_stride must be >= 2");
  require(min_level_points >= kMinIcpPoints, c,
          "min_level_points must be >= " + std::to_string(kMinIcpPoints));
  require(std::isfinite(loss_k), c, "loss_k must be finite");
  require(trim_fraction >= 0.0 && trim_fraction < 0.5, c, "trim_fraction must be in [0, 0.5)");
  require(max_distance_mm > 0.0, c, "max_distance_mm must be > 0");
  require(min_sigma_mm > 0.0 && std::isfinite(min_sigma_mm), c,
          "min_sigma_mm must be finite and > 0");
  require(threads >= 0, c, "threads must be >= 0");
}

UncertainTransform to_uncertain_transform(const IcpResult& result) {
  UncertainTransform t;
  t.value = result.cad_from_scan;
  t.covariance = covariance_about_origin(result.summary.covariance, result.cad_from_scan,
                                         result.summary.covariance_centre_mm);
  return t;
}

namespace {

double loss_k_of(const IcpOptions& o) {
  if (o.loss_k > 0.0) return o.loss_k;
  return o.loss == RobustLoss::kHuber ? 1.345 : 4.685;
}

// IRLS weight w(u) = ψ(u)/u and ψ'(u) of the loss, u = r / (k σ).
struct Weight {
  double w, dpsi;
};
Weight weight_of(RobustLoss loss, double u) {
  const double a = std::abs(u);
  switch (loss) {
    case RobustLoss::kNone: return {1.0, 1.0};
    case RobustLoss::kHuber: return a <= 1.0 ? Weight{1.0, 1.0} : Weight{1.0 / a, 0.0};
    case RobustLoss::kTukey: {
      if (a >= 1.0) return {0.0, 0.0};
      const double s = 1.0 - a * a;
      return {s * s, s * (1.0 - 5.0 * a * a)};
    }
  }
  return {1.0, 1.0};
}

// k-th smallest of a copy (k in [0, n)).
double nth_value(std::vector<double> v, std::size_t k) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

// One correspondence pass at pose T: residuals, their Jacobian rows and the weights.
struct Correspondences {
  std::vector<double> r, w, dpsi;
  std::vector<Vector6d> J;
  double sigma = 0.0;
  std::size_t used = 0;
};

class IcpProblem {
 public:
  IcpProblem(const std::vector<Vector3d>& points, const MeshDistance& cad, const IcpOptions& o)
      : points_(points), cad_(cad), o_(o), k_(loss_k_of(o)) {
    centroid_.setZero();
    for (const Vector3d& p : points_) centroid_ += p;
    centroid_ /= static_cast<double>(points_.size());
  }

  const Vector3d& centroid() const { return centroid_; }

  void evaluate(const Isometry3d& T, Correspondences* c) const {
    const std::size_t n = points_.size();
    c->r.resize(n);
    c->w.resize(n);
    c->dpsi.resize(n);
    c->J.resize(n);
    const Vector3d centre = T * centroid_;
    std::vector<char> eligible(n, 0);
    auto body = [&](const tbb::blocked_range<std::size_t>& range) {
      for (std::size_t i = range.begin(); i != range.end(); ++i) {
        const Vector3d q = T * points_[i];
        const SurfacePoint s = cad_.closest(q);
        const Vector3d& nrm = s.normal;
        c->r[i] = nrm.dot(q - s.point);
        c->J[i].head<3>() = (q - centre).cross(nrm);
        c->J[i].tail<3>() = nrm;
        eligible[i] = s.distance_mm <= o_.max_distance_mm ? 1 : 0;
      }
    };
    const tbb::blocked_range<std::size_t> all(0, n, 1024);
    if (o_.threads == 1) {
      body(all);
    } else {
      tbb::task_arena arena(o_.threads > 0 ? o_.threads : tbb::task_arena::automatic);
      arena.execute([&] { tbb::parallel_for(all, body); });
    }
    // Robust scale and trimming threshold from the eligible |r|.
    std::vector<double> abs_r;
    abs_r.reserve(n);
    for (std::size_t i = 0; i < n; ++i)
      if (eligible[i]) abs_r.push_back(std::abs(c->r[i]));
    if (abs_r.size() < kMinIcpPoints)
      throw NumericalError("icp: only " + std::to_string(abs_r.size()) + " of " +
                           std::to_string(n) + " points within max_distance_mm = " +
                           std::to_string(o_.max_distance_mm) + " mm of the CAD surface");
    const double median = nth_value(abs_r, abs_r.size() / 2);
    c->sigma = std::max(1.4826 * median, o_.min_sigma_mm);
    double trim_above = std::numeric_limits<double>::infinity();
    if (o_.trim_fraction > 0.0) {
      const auto keep = static_cast<std::size_t>(
          std::ceil((1.0 - o_.trim_fraction) * static_cast<double>(abs_r.size())));
      trim_above = nth_value(abs_r, std::min(abs_r.size() - 1, keep > 0 ? keep - 1 : 0));
    }
    c->used = 0;
    for (std::size_t i = 0; i < n; ++i) {
      Weight wt{0.0, 0.0};
      if (eligible[i] && std::abs(c->r[i]) <= trim_above)
        wt = weight_of(o_.loss, c->r[i] / (k_ * c->sigma));
      c->w[i] = wt.w;
      c->dpsi[i] = wt.dpsi;
      if (wt.w > 0.0) ++c->used;
    }
  }

 private:
  const std::vector<Vector3d>& points_;
  const MeshDistance& cad_;
  const IcpOptions& o_;
  const double k_;
  Vector3d centroid_;
};

// A = Σ w JᵀJ (IRLS), H = Σ ψ'(r) JᵀJ (the M-estimator's Hessian, up to the constant k σ
// that cancels in the step) and g = Σ w r J (its gradient, likewise).
void normal_equations(const Correspondences& c, Matrix6d* A, Matrix6d* H, Vector6d* g) {
  A->setZero();
  H->setZero();
  g->setZero();
  for (std::size_t i = 0; i < c.r.size(); ++i) {
    if (c.w[i] <= 0.0) continue;
    A->selfadjointView<Eigen::Lower>().rankUpdate(c.J[i], c.w[i]);
    H->selfadjointView<Eigen::Lower>().rankUpdate(c.J[i], c.dpsi[i]);
    *g += c.w[i] * c.r[i] * c.J[i];
  }
  *A = A->selfadjointView<Eigen::Lower>();
  *H = H->selfadjointView<Eigen::Lower>();
}

Isometry3d apply_step(const Vector6d& x, const Vector3d& centre, const Isometry3d& T) {
  const double angle = x.head<3>().norm();
  const Matrix3d R = angle > 0.0
                         ? Eigen::AngleAxisd(angle, x.head<3>() / angle).toRotationMatrix()
                         : Matrix3d::Identity();
  Isometry3d step = Isometry3d::Identity();
  step.linear() = R;
  step.translation() = centre - R * centre + x.tail<3>();
  Isometry3d out = step * T;
  // Re-orthonormalise: hundreds of composed steps must not drift off SO(3).
  const Eigen::JacobiSVD<Matrix3d> svd(out.linear(), Eigen::ComputeFullU | Eigen::ComputeFullV);
  out.linear() = svd.matrixU() * svd.matrixV().transpose();
  return out;
}

constexpr double kWeakEigenRatio = 1e-10;

}  // namespace

namespace {

// One step from the correspondences and its length in standard uncertainties of the pose
// (IcpOptions::convergence_sigma_fraction).
struct Step {
  Vector6d x = Vector6d::Zero();
  double sigmas = 0.0;
};
// Σ w r² and Σ w.
std::pair<double, double> weighted_sums(const Correspondences& c) {
  double ss = 0.0, sw = 0.0;
  for (std::size_t i = 0; i < c.r.size(); ++i) {
    ss += c.w[i] * c.r[i] * c.r[i];
    sw += c.w[i];
  }
  return {ss, sw};
}
// The least-norm solution of M x = −g over the eigen-directions of M above kWeakEigenRatio of
// its largest eigenvalue (the data do not constrain the others: no move along them). False if
// M is not positive semi-definite to that ratio or is zero.
bool least_norm_solve(const Matrix6d& M, const Vector6d& g, Vector6d* x) {
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(M);
  const double top = eig.eigenvalues().maxCoeff();
  if (!(top > 0.0) || eig.eigenvalues().minCoeff() < -kWeakEigenRatio * top) return false;
  x->setZero();
  for (int k = 0; k < 6; ++k) {
    const double lambda = eig.eigenvalues()[k];
    if (lambda > kWeakEigenRatio * top)
      *x -= eig.eigenvectors().col(k) * (eig.eigenvectors().col(k).dot(g) / lambda);
  }
  return true;
}

// Near the solution, Newton's step on the robust objective (Hessian H = Σ ψ' JᵀJ, when it is
// positive semi-definite): quadratic convergence. Else the IRLS step (A = Σ w JᵀJ), a descent
// direction that is safe from a poor start but alone converges linearly, at 1 − E[ψ']/E[w] ≈
// 0.17 per iteration for Tukey at 4.685 on normal residuals (bench_align: 6 instead of 3
// iterations on all points). Far off, the residuals are misfit rather than noise, H
// under-weights them and its steps overshoot (bench_align diverges from 3°, 2 mm).
// "Near": the previous step was shorter than kNewtonBelowSigmas standard uncertainties of the
// pose; it then moves a residual by ~kNewtonBelowSigmas/√n of its σ, within the quadratic
// region of the loss for n >= min_level_points. A Newton step that is long again hands the
// next iteration back to IRLS.
constexpr double kNewtonBelowSigmas = 10.0;

Step robust_step(const Correspondences& c, bool newton) {
  Matrix6d A, H;
  Vector6d g;
  normal_equations(c, &A, &H, &g);
  Step s;
  if (!(newton && least_norm_solve(H, g, &s.x)) && !least_norm_solve(A, g, &s.x))
    throw NumericalError("icp: the normal matrix is zero (no usable point)");
  const auto [ss, sw] = weighted_sums(c);
  const double s2 = ss / std::max(sw - 6.0, 1.0);
  s.sigmas = s2 > 0.0 ? std::sqrt(std::max(s.x.dot(A * s.x), 0.0) / s2)
                      : std::numeric_limits<double>::infinity();
  return s;
}

IcpIteration iteration_record(const Correspondences& c, const Step& step) {
  IcpIteration h;
  const auto [ss, sw] = weighted_sums(c);
  h.points = c.r.size();
  h.rms_mm = sw > 0.0 ? std::sqrt(ss / sw) : 0.0;
  h.robust_sigma_mm = c.sigma;
  h.used = c.used;
  h.step_rotation_rad = step.x.head<3>().norm();
  h.step_translation_mm = step.x.tail<3>().norm();
  h.step_sigmas = step.sigmas;
  return h;
}

bool is_converged(const IcpIteration& h, const IcpOptions& o) {
  return (h.step_rotation_rad < o.rotation_tolerance_rad &&
          h.step_translation_mm < o.translation_tolerance_mm) ||
         (o.convergence_sigma_fraction > 0.0 && h.step_sigmas < o.convergence_sigma_fraction);
}

}  // namespace

IcpResult align_icp(const std::vector<Vector3d>& scan_points, const MeshDistance& cad,
                    const Isometry3d& initial_cad_from_scan, const IcpOptions& options) {
  options.validate();
  std::vector<Vector3d> finite;
  finite.reserve(scan_points.size());
  for (const Vector3d& p : scan_points)
    if (p.allFinite()) finite.push_back(p);
  if (finite.size() < kMinIcpPoints)
    throw InputError("icp: " + std::to_string(finite.size()) + " finite scan points, need >= " +
                     std::to_string(kMinIcpPoints));
  // Morton order: consecutive queries hit neighbouring grid cells and triangles (a scan in
  // random order costs cache misses per query), and every k-th point is an even subsample.
  std::vector<Vector3d> points;
  points.reserve(finite.size());
  for (std::size_t k : morton_order(finite)) points.push_back(finite[k]);

  // Levels, coarsest first, the full data last.
  std::vector<std::vector<Vector3d>> subsamples;
  std::size_t stride = 1;
  for (int l = 0; l < options.coarse_levels; ++l) {
    stride *= static_cast<std::size_t>(options.level_stride);
    if (points.size() / stride < options.min_level_points) break;
    std::vector<Vector3d> sub;
    for (std::size_t i = 0; i < points.size(); i += stride) sub.push_back(points[i]);
    subsamples.insert(subsamples.begin(), std::move(sub));
  }

  IcpResult result;
  IcpSummary& s = result.summary;
  s.points = points.size();
  Isometry3d T = initial_cad_from_scan;
  Correspondences c;
  bool newton = false;  // the previous step was short (robust_step)
  auto iterate = [&](const IcpProblem& level) {
    level.evaluate(T, &c);
    const Vector3d centre = T * level.centroid();
    const Step step = robust_step(c, newton);
    T = apply_step(step.x, centre, T);
    s.history.push_back(iteration_record(c, step));
    ++s.iterations;
    newton = step.sigmas < kNewtonBelowSigmas;
    return centre;
  };
  for (const std::vector<Vector3d>& sub : subsamples) {
    const IcpProblem level(sub, cad, options);
    for (int it = 0; it < options.max_iterations; ++it) {
      iterate(level);
      if (is_converged(s.history.back(), options)) break;
    }
  }

  const IcpProblem problem(points, cad, options);
  Vector3d linearised_at = T * problem.centroid();
  for (int it = 0; it < options.max_iterations; ++it) {
    linearised_at = iterate(problem);
    ++s.full_iterations;
    if (is_converged(s.history.back(), options)) {
      s.converged = true;
      break;
    }
  }
  s.termination = s.converged ? "converged" : "max_iterations";
  if (!s.converged) {
    s.warnings.push_back("ICP did not converge in " + std::to_string(options.max_iterations) +
                         " iterations on all points (last step " +
                         std::to_string(s.history.back().step_translation_mm) + " mm, " +
                         std::to_string(s.history.back().step_rotation_rad) + " rad)");
    // Not converged: the statistics at the pose returned.
    problem.evaluate(T, &c);
    linearised_at = T * problem.centroid();
  }
  // Converged: the last full-data evaluation is the final linearisation (the step taken from
  // it is below the tolerances); its residuals, statistics and the sandwich covariance.
  Matrix6d H = Matrix6d::Zero(), B = Matrix6d::Zero();
  double ss = 0.0;
  for (std::size_t i = 0; i < c.r.size(); ++i) {
    if (c.w[i] <= 0.0) continue;
    const double psi = c.w[i] * c.r[i];  // ψ(r) up to the constant k σ, which cancels
    H.selfadjointView<Eigen::Lower>().rankUpdate(c.J[i], c.dpsi[i]);
    B.selfadjointView<Eigen::Lower>().rankUpdate(c.J[i], psi * psi);
    ss += c.r[i] * c.r[i];
  }
  H = H.selfadjointView<Eigen::Lower>();
  B = B.selfadjointView<Eigen::Lower>();
  s.points_used = c.used;
  s.rms_mm = c.used > 0 ? std::sqrt(ss / static_cast<double>(c.used)) : 0.0;
  s.robust_sigma_mm = c.sigma;
  s.covariance_centre_mm = linearised_at;
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(H);
  const double top = eig.eigenvalues().maxCoeff();
  Matrix6d H_inv = Matrix6d::Zero();
  for (int k = 0; k < 6; ++k) {
    const double lambda = eig.eigenvalues()[k];
    if (top > 0.0 && lambda > kWeakEigenRatio * top) {
      H_inv += eig.eigenvectors().col(k) * eig.eigenvectors().col(k).transpose() / lambda;
    } else {
      s.weak_directions.push_back(eig.eigenvectors().col(k));
    }
  }
  const double dof_factor =
      c.used > 6 ? static_cast<double>(c.used) / static_cast<double>(c.used - 6) : 1.0;
  s.covariance = dof_factor * H_inv * B * H_inv;
  for (const Vector6d& d : s.weak_directions) {
    for (int k = 0; k < 6; ++k)
      if (std::abs(d[k]) > 1e-3) s.covariance(k, k) = std::numeric_limits<double>::infinity();
  }
  // From the final normal matrix only: an early iteration may be weak where the converged one
  // is not.
  if (!s.weak_directions.empty())
    s.warnings.push_back("the pose is not determined in " +
                         std::to_string(s.weak_directions.size()) +
                         " direction(s) (the CAD surface slides along itself there, e.g. a "
                         "plane or a cylinder): those components are least-norm, their variance "
                         "is reported as infinite");
  result.cad_from_scan = T;
  return result;
}

namespace {

// Area-weighted centroid and second-moment matrix of the mesh surface (exact per triangle).
void surface_moments(const TriangleMesh& mesh, Vector3d* centroid, Matrix3d* scatter) {
  double area = 0.0;
  Vector3d sum = Vector3d::Zero();
  Matrix3d second = Matrix3d::Zero();
  for (const auto& f : mesh.faces) {
    const Vector3d &a = mesh.vertices[f[0]], &b = mesh.vertices[f[1]], &c = mesh.vertices[f[2]];
    const double w = 0.5 * (b - a).cross(c - a).norm();
    if (!(w > 0.0)) continue;
    area += w;
    sum += w * (a + b + c) / 3.0;
    // ∫ x xᵀ dA over a triangle = A/12 (Σ v vᵀ + (Σ v)(Σ v)ᵀ).
    const Vector3d s3 = a + b + c;
    second += w / 12.0 * (a * a.transpose() + b * b.transpose() + c * c.transpose() +
                          s3 * s3.transpose());
  }
  if (!(area > 0.0)) throw InputError("mesh: zero surface area");
  *centroid = sum / area;
  *scatter = second / area - *centroid * centroid->transpose();
}

void point_moments(const std::vector<Vector3d>& points, Vector3d* centroid, Matrix3d* scatter) {
  Vector3d sum = Vector3d::Zero();
  std::size_t n = 0;
  for (const Vector3d& p : points)
    if (p.allFinite()) {
      sum += p;
      ++n;
    }
  if (n < kMinIcpPoints)
    throw InputError("coarse alignment: " + std::to_string(n) + " finite scan points, need >= " +
                     std::to_string(kMinIcpPoints));
  *centroid = sum / static_cast<double>(n);
  Matrix3d m = Matrix3d::Zero();
  for (const Vector3d& p : points)
    if (p.allFinite()) m += (p - *centroid) * (p - *centroid).transpose();
  *scatter = m / static_cast<double>(n);
}

// The flips are compared by a high quantile of the unsigned distances of all points, not by the
// ICP's robust σ: a wrong flip that lays the large faces of a part onto each other fits the
// majority of the points exactly (σ → 0) while the features that break the symmetry are far
// off; the quantile sees them, and still ignores up to 10 % of outliers.
constexpr double kCoarseScoreQuantile = 0.9;

double distance_quantile(const std::vector<Vector3d>& points, const MeshDistance& cad,
                         const Isometry3d& cad_from_scan, double q) {
  std::vector<double> d;
  d.reserve(points.size());
  for (const Vector3d& p : points)
    if (p.allFinite()) d.push_back(cad.closest(cad_from_scan * p).distance_mm);
  const auto k = static_cast<std::size_t>(q * static_cast<double>(d.size() - 1));
  return nth_value(std::move(d), k);
}

// Right-handed principal axes (columns), largest moment first.
Matrix3d principal_axes(const Matrix3d& scatter, Eigen::Vector3d* moments) {
  const Eigen::SelfAdjointEigenSolver<Matrix3d> eig(scatter);
  Matrix3d axes;
  for (int k = 0; k < 3; ++k) axes.col(k) = eig.eigenvectors().col(2 - k);
  *moments = eig.eigenvalues().reverse();
  if (axes.determinant() < 0.0) axes.col(2) = -axes.col(2);
  return axes;
}

}  // namespace

CoarseAlignment coarse_align_principal_axes(const std::vector<Vector3d>& scan_points,
                                            const MeshDistance& cad,
                                            const IcpOptions& refine_options,
                                            int refine_iterations) {
  require(refine_iterations >= 1, "coarse alignment", "refine_iterations must be >= 1");
  Vector3d c_scan, c_cad, m_scan, m_cad;
  Matrix3d s_scan, s_cad;
  point_moments(scan_points, &c_scan, &s_scan);
  surface_moments(cad.mesh(), &c_cad, &s_cad);
  const Matrix3d a_scan = principal_axes(s_scan, &m_scan);
  const Matrix3d a_cad = principal_axes(s_cad, &m_cad);
  CoarseAlignment out;
  for (int k = 0; k < 2; ++k) {
    if (m_scan[k + 1] > 0.9 * m_scan[k])
      out.warnings.push_back("principal moments " + std::to_string(k + 1) + " and " +
                             std::to_string(k + 2) +
                             " of the scan are within 10 %: its axes are ambiguous, the coarse "
                             "alignment may pick a wrong rotation (give --init)");
  }
  IcpOptions o = refine_options;
  o.max_iterations = refine_iterations;
  double best = std::numeric_limits<double>::infinity();
  const std::array<Vector3d, 4> flips = {Vector3d(1, 1, 1), Vector3d(-1, -1, 1),
                                         Vector3d(-1, 1, -1), Vector3d(1, -1, -1)};
  for (int f = 0; f < 4; ++f) {
    Isometry3d T = Isometry3d::Identity();
    T.linear() = a_cad * flips[f].asDiagonal() * a_scan.transpose();
    T.translation() = c_cad - T.linear() * c_scan;
    double score = std::numeric_limits<double>::infinity();
    Isometry3d refined = T;
    try {
      refined = align_icp(scan_points, cad, T, o).cad_from_scan;
      score = distance_quantile(scan_points, cad, refined, kCoarseScoreQuantile);
    } catch (const NumericalError&) {
      // This flip leaves too few points near the surface: not the right one.
    }
    out.candidate_score_mm.push_back(score);
    if (score < best) {
      best = score;
      out.chosen = f;
      out.cad_from_scan = refined;
    }
  }
  if (out.chosen < 0) throw NumericalError("coarse alignment: no flip of the principal axes "
                                           "brings enough scan points near the CAD surface");
  return out;
}

Json to_json(const IcpOptions& o) {
  return {{"max_iterations", o.max_iterations},
          {"translation_tolerance_mm", o.translation_tolerance_mm},
          {"rotation_tolerance_rad", o.rotation_tolerance_rad},
          {"convergence_sigma_fraction", o.convergence_sigma_fraction},
          {"coarse_levels", o.coarse_levels},
          {"level_stride", o.level_stride},
          {"min_level_points", o.min_level_points},
          {"loss", to_string(o.loss)},
          {"loss_k", loss_k_of(o)},
          {"trim_fraction", o.trim_fraction},
          {"max_distance_mm",
           std::isfinite(o.max_distance_mm) ? Json(o.max_distance_mm) : Json(nullptr)},
          {"min_sigma_mm", o.min_sigma_mm}};
}

Json to_json(const IcpSummary& s) {
  Json history = Json::array();
  for (const IcpIteration& h : s.history)
    history.push_back({{"points", h.points},
                       {"rms_mm", h.rms_mm},
                       {"robust_sigma_mm", h.robust_sigma_mm},
                       {"used", h.used},
                       {"step_rotation_rad", h.step_rotation_rad},
                       {"step_translation_mm", h.step_translation_mm},
                       {"step_sigmas", h.step_sigmas}});
  // JSON has no infinity: undetermined components are null.
  Json cov = Json::array();
  for (int i = 0; i < 6; ++i) {
    Json row = Json::array();
    for (int j = 0; j < 6; ++j)
      row.push_back(std::isfinite(s.covariance(i, j)) ? Json(s.covariance(i, j)) : Json(nullptr));
    cov.push_back(row);
  }
  Json weak = Json::array();
  for (const auto& d : s.weak_directions) weak.push_back(matrix_to_json(d.transpose()));
  return {{"converged", s.converged},
          {"termination", s.termination},
          {"iterations", s.iterations},
          {"full_iterations", s.full_iterations},
          {"points", s.points},
          {"points_used", s.points_used},
          {"rms_mm", s.rms_mm},
          {"robust_sigma_mm", s.robust_sigma_mm},
          {"pose_covariance",
           {{"parameters", {"omega_x_rad", "omega_y_rad", "omega_z_rad", "delta_x_mm",
                            "delta_y_mm", "delta_z_mm"}},
            {"about_mm", to_json(s.covariance_centre_mm)},
            {"matrix", cov},
            {"note",
             "left perturbation about the moved scan centroid; assumes independent "
             "residuals, so it is a lower bound when the part's form deviates from the CAD"}}},
          {"weak_directions", weak},
          {"history", history},
          {"warnings", s.warnings}};
}

}  // namespace tracemet
