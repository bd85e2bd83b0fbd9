// kGaussFit: weighted least squares of the pixel-integrated Gaussian, θ = (A, μ, w, B):
//   m_k(θ) = B + A √(2π) w [Φ((k + 1/2 - μ)/w) - Φ((k - 1/2 - μ)/w)]
// (the simulator and real sensors integrate the irradiance over the pixel area; a sampled
// Gaussian model would be biased for w ≲ 1 px). Weights 1/σ_k² with σ_k² = read² + gain ·
// (m_k - B) from the current model, so the fit is the maximum-likelihood estimate for Gaussian
// pixel noise and reaches the Cramér-Rao bound; cov(θ) = (JᵀΣ⁻¹J)⁻¹ at the solution.
//
// Why a hand-written 4x4 Levenberg-Marquardt and not Ceres: this is a ~20-residual, 4-parameter
// problem solved once per column, thousands of times per frame. Ceres' per-problem cost
// (Problem and residual-block construction, heap allocations, solver set-up and the Summary)
// is larger than the whole fit; a fixed-size Eigen normal-equation solve on the stack with the
// analytic Jacobian below needs no allocation and converges in a handful of iterations from the
// centroid initialisation.
#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "stripe/stripe_internal.h"

namespace tracemet::stripe_detail {

namespace {

constexpr int kMaxPixels = 512;

struct Model {
  int n = 0;
  const double* x = nullptr;  // row of each used pixel
  const double* y = nullptr;  // its value, DN
  double read_var = 0.0, gain = 0.0;
  bool unit_weights = false;  // noise-free model: plain least squares

  // Cost (χ²), and optionally J^T W J, J^T W r at θ. False if θ is not admissible.
  bool eval(const Eigen::Vector4d& th, double* cost, Eigen::Matrix4d* jtj,
            Eigen::Vector4d* jtr) const {
    const double A = th[0], mu = th[1], w = th[2], B = th[3];
    if (!(w > 0.0) || !std::isfinite(A) || !std::isfinite(mu) || !std::isfinite(B)) return false;
    const double s2pi = std::sqrt(2.0 * M_PI);
    const double inv_w = 1.0 / w;
    double c = 0.0;
    if (jtj) jtj->setZero();
    if (jtr) jtr->setZero();
    // Edge values at e = x - 1/2 of the first pixel, reused by the next pixel when adjacent.
    double prev_x = 1e300, za = 0, Pa = 0, Qa = 0, pa = 0;
    for (int k = 0; k < n; ++k) {
      auto edge = [&](double e, double* z, double* P, double* Q, double* p) {
        *z = (e - mu) * inv_w;
        // One erfc per edge, on the side where it does not cancel.
        if (*z < 0.0) {
          *P = 0.5 * std::erfc(-*z / std::sqrt(2.0));
          *Q = 1.0 - *P;
        } else {
          *Q = 0.5 * std::erfc(*z / std::sqrt(2.0));
          *P = 1.0 - *Q;
        }
        *p = std::exp(-0.5 * *z * *z) / s2pi;
      };
      if (x[k] != prev_x + 1.0) edge(x[k] - 0.5, &za, &Pa, &Qa, &pa);
      double zb, Pb, Qb, pb;
      edge(x[k] + 0.5, &zb, &Pb, &Qb, &pb);
      const double D = za >= 0.0 ? Qa - Qb : (zb <= 0.0 ? Pb - Pa : 1.0 - Pa - Qb);
      const double sig = A * s2pi * w * D;
      const double m = B + sig;
      const double r = y[k] - m;
      double wk = 1.0;
      if (!unit_weights) wk = 1.0 / std::max(read_var + gain * std::max(sig, 0.0), 1e-12);
      c += wk * r * r;
      if (jtj) {
        Eigen::Vector4d j;
        j[0] = s2pi * w * D;
        j[1] = -A * s2pi * (pb - pa);
        j[2] = A * s2pi * (D - (zb * pb - za * pa));
        j[3] = 1.0;
        jtj->noalias() += wk * j * j.transpose();
        jtr->noalias() += wk * r * j;
      }
      prev_x = x[k];
      za = zb;
      Pa = Pb;
      Qa = Qb;
      pa = pb;
    }
    *cost = c;
    return std::isfinite(c);
  }
};

}  // namespace

StripeRejection gauss_fit_column(const PlaneView& im, int u, const ColumnEstimate& est,
                                 const Context& ctx, double read_var, double gain,
                                 StripePoint* out, double* chi2_per_dof) {
  const StripeOptions& o = ctx.options;
  // The centroid window plus its background flanks (inside the image: checked by the centroid).
  const int r0 = std::max(0, est.lo - ctx.flank);
  const int r1 = std::min(im.rows - 1, est.hi + ctx.flank);
  double xs[kMaxPixels], ys[kMaxPixels];
  int n = 0;
  for (int r = r0; r <= r1 && n < kMaxPixels; ++r) {
    const double val = im.at(r, u);
    if (val >= ctx.saturation_dn) continue;  // censored: the model does not clip
    xs[n] = r;
    ys[n] = val;
    ++n;
  }
  if (n < 6) return StripeRejection::kFit;

  Model model;
  model.n = n;
  model.x = xs;
  model.y = ys;
  model.read_var = read_var;
  model.gain = gain;
  model.unit_weights = read_var <= 0.0 && gain <= 0.0;

  const double sqrt_2pi = std::sqrt(2.0 * M_PI);
  const double w0 = std::max<double>(est.width_px, 0.5);
  Eigen::Vector4d th(est.flux_dn / (est.flux_fraction * sqrt_2pi * w0), est.v, w0,
                     est.background_dn);
  double cost = 0.0;
  Eigen::Matrix4d jtj;
  Eigen::Vector4d jtr;
  if (!model.eval(th, &cost, &jtj, &jtr)) return StripeRejection::kFit;
  double lambda = 1e-3;
  bool converged = false;
  for (int it = 0; it < o.gauss_max_iterations && !converged; ++it) {
    for (;;) {
      Eigen::Matrix4d a = jtj;
      for (int i = 0; i < 4; ++i) a(i, i) *= 1.0 + lambda;  // Marquardt scaling
      const Eigen::Vector4d delta = a.ldlt().solve(jtr);
      const Eigen::Vector4d cand = th + delta;
      double c_new = 0.0;
      const bool ok = delta.allFinite() && cand[2] > 0.05 && cand[2] < 3.0 * o.max_width_px &&
                      model.eval(cand, &c_new, nullptr, nullptr);
      if (ok && c_new <= cost) {
        const bool small = std::fabs(delta[1]) < 1e-7 && std::fabs(delta[2]) < 1e-7 * cand[2] &&
                           cost - c_new <= 1e-12 * (1.0 + cost);
        th = cand;
        cost = c_new;
        model.eval(th, &cost, &jtj, &jtr);
        lambda = std::max(lambda * 0.3, 1e-12);
        converged = small;
        break;
      }
      lambda *= 10.0;
      if (lambda > 1e10) {  // no descent direction left: θ is a minimum to working precision
        converged = true;
        break;
      }
    }
  }
  if (!converged) return StripeRejection::kFit;

  const double A = th[0], mu = th[1], w = th[2], B = th[3];
  if (!(A > 0.0) || mu < r0 - 0.5 || mu > r1 + 0.5 || std::fabs(mu - est.v) > std::max(2.0, w0))
    return StripeRejection::kFit;
  if (w < o.min_width_px || w > o.max_width_px) return StripeRejection::kWidth;

  double var_mu = 0.0;
  if (!model.unit_weights) {
    Eigen::LDLT<Eigen::Matrix4d> ldlt(jtj);
    if (ldlt.info() != Eigen::Success) return StripeRejection::kFit;
    const Eigen::Matrix4d cov = ldlt.solve(Eigen::Matrix4d::Identity());
    var_mu = cov(1, 1);
    if (!(var_mu >= 0.0) || !std::isfinite(var_mu)) return StripeRejection::kFit;
  }
  out->u = u;
  out->v = mu;
  out->sigma_px = std::sqrt(var_mu);
  out->width_px = w;
  out->peak_dn = A;
  out->background_dn = B;
  *chi2_per_dof = model.unit_weights ? 1.0 : cost / std::max(1, n - 4);
  return StripeRejection::kNone;
}

}  // namespace tracemet::stripe_detail
