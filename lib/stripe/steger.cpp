// kSteger: Hessian line detector (C. Steger, "An unbiased detector of curvilinear structures",
// IEEE PAMI 20(2), 1998) evaluated only near the column's centroid.
//
// r(x, y) = Σ_ij I_ij g(x - i) g(y - j) with the sampled Gaussian g of scale σ; its derivatives
// use g' and g'' in place of g, so they can be evaluated at any sub-pixel point. At the pixel
// centres of rows v0-1..v0+1 (v0 = rounded centroid) the Hessian gives the normal n (eigenvector
// of the most negative eigenvalue) and t = -(n·∇r)/(nᵀHn). That Taylor step is biased on
// Gaussian profiles (by ≈ d³/s² for a pixel at distance d from the centre, s² = w² + σ² + 1/12:
// ~0.05 px at d = 0.4, s² = 1.3), so the point of the strongest ridge pixel is refined by Newton
// steps along n with the filters evaluated at the sub-pixel point itself; the result is the
// exact zero of the smoothed directional derivative, unbiased for symmetric profiles. Steger's
// line-pixel test (|t n_x| <= 1/2, |t n_y| <= 1/2) is applied to that refined offset.
//
// σ along n: at the final point n·∇r = 0, so δs = -δ(n·∇r)/(nᵀHn) and
//   var(s) = Σ_ij [(n_x g'(x-i) g(y-j) + n_y g(x-i) g'(y-j)) / (nᵀHn)]² σ_ij²
// (the noise of n itself is second order for a straight line).
#include <algorithm>
#include <array>
#include <cmath>

#include "stripe/stripe_internal.h"

namespace tracemet::stripe_detail {

namespace {

constexpr int kMaxRadius = 64;

struct Response {
  double r = 0, rx = 0, ry = 0, rxx = 0, rxy = 0, ryy = 0;
};

struct Kernels {
  int first = 0;  // index of the first tap
  int n = 0;
  std::array<double, 2 * kMaxRadius + 2> g0{}, g1{}, g2{};
};

// Taps g(p - i), g'(p - i), g''(p - i) for i = floor(p) - R .. floor(p) + R + 1.
void make_kernels(double p, double sigma, int radius, Kernels* k) {
  k->first = static_cast<int>(std::floor(p)) - radius;
  k->n = 2 * radius + 2;
  const double inv_s2 = 1.0 / (sigma * sigma);
  const double norm = 1.0 / (std::sqrt(2.0 * M_PI) * sigma);
  for (int t = 0; t < k->n; ++t) {
    const double d = p - (k->first + t);
    const double g = norm * std::exp(-0.5 * d * d * inv_s2);
    k->g0[t] = g;
    k->g1[t] = -d * inv_s2 * g;
    k->g2[t] = (d * d * inv_s2 - 1.0) * inv_s2 * g;
  }
}

struct Evaluator {
  const PlaneView* im;
  double sigma;
  int radius;
  bool one_d;  // single column: no filtering or derivative along u

  [[nodiscard]] Response eval(double x, double y) const {
    Kernels ky;
    make_kernels(y, sigma, radius, &ky);
    Response out;
    if (one_d) {
      const int u = static_cast<int>(std::lround(x));
      for (int t = 0; t < ky.n; ++t) {
        const double v = im->at(ky.first + t, u);
        out.r += ky.g0[t] * v;
        out.ry += ky.g1[t] * v;
        out.ryy += ky.g2[t] * v;
      }
      return out;
    }
    Kernels kx;
    make_kernels(x, sigma, radius, &kx);
    for (int t = 0; t < ky.n; ++t) {
      const int row = ky.first + t;
      double h0 = 0, h1 = 0, h2 = 0;
      for (int s = 0; s < kx.n; ++s) {
        const double v = im->at(row, kx.first + s);
        h0 += kx.g0[s] * v;
        h1 += kx.g1[s] * v;
        h2 += kx.g2[s] * v;
      }
      out.r += ky.g0[t] * h0;
      out.rx += ky.g0[t] * h1;
      out.rxx += ky.g0[t] * h2;
      out.ry += ky.g1[t] * h0;
      out.rxy += ky.g1[t] * h1;
      out.ryy += ky.g2[t] * h0;
    }
    return out;
  }

  // Σ a_ij² σ_ij² for a_ij = n·∇g_ij / lambda at (x, y).
  [[nodiscard]] double variance(double x, double y, double nx, double ny, double lambda,
                                double read_var, double gain, double background) const {
    Kernels ky;
    make_kernels(y, sigma, radius, &ky);
    double var = 0.0;
    auto pix_var = [&](double v) { return read_var + gain * std::max(v - background, 0.0); };
    if (one_d) {
      const int u = static_cast<int>(std::lround(x));
      for (int t = 0; t < ky.n; ++t) {
        const double a = ny * ky.g1[t] / lambda;
        var += a * a * pix_var(im->at(ky.first + t, u));
      }
      return var;
    }
    Kernels kx;
    make_kernels(x, sigma, radius, &kx);
    for (int t = 0; t < ky.n; ++t) {
      for (int s = 0; s < kx.n; ++s) {
        const double a = (nx * kx.g1[s] * ky.g0[t] + ny * kx.g0[s] * ky.g1[t]) / lambda;
        var += a * a * pix_var(im->at(ky.first + t, kx.first + s));
      }
    }
    return var;
  }
};

// Most negative eigenvalue of the Hessian and its unit eigenvector (n_y >= 0).
void normal_of(const Response& r, bool one_d, double* lambda, double* nx, double* ny) {
  if (one_d) {
    *lambda = r.ryy;
    *nx = 0.0;
    *ny = 1.0;
    return;
  }
  const double a = r.rxx, b = r.rxy, c = r.ryy;
  const double mean = 0.5 * (a + c), rad = std::hypot(0.5 * (a - c), b);
  const double l = mean - rad;
  // (H - l I) n = 0: pick the better conditioned of the two row equations.
  double x, y;
  if (std::fabs(a - l) >= std::fabs(c - l)) {
    x = -b;
    y = a - l;
  } else {
    x = c - l;
    y = -b;
  }
  double norm = std::hypot(x, y);
  if (!(norm > 0.0)) {  // isotropic Hessian: take the search direction
    x = 0.0;
    y = 1.0;
    norm = 1.0;
  }
  x /= norm;
  y /= norm;
  if (y < 0.0) {
    x = -x;
    y = -y;
  }
  *lambda = l;
  *nx = x;
  *ny = y;
}

}  // namespace

StripeRejection steger_column(const PlaneView& im, int u, const ColumnEstimate& est,
                              const Context& ctx, double read_var, double gain,
                              StripePoint* out) {
  const double sigma = ctx.options.steger_sigma_px > 0.0
                           ? ctx.options.steger_sigma_px
                           : std::min(std::max<double>(est.width_px, 1.0), 5.0);
  const int radius = std::min(kMaxRadius, static_cast<int>(std::ceil(3.5 * sigma)) + 1);
  const bool one_d = im.cols == 1;
  const int v0 = static_cast<int>(std::lround(est.v));
  // Support of every evaluation below (candidates v0 ± 1, refinement within ±1 px of them).
  const int reach = radius + 3;
  if (v0 - reach < 0 || v0 + reach >= im.rows) return StripeRejection::kBorder;
  if (!one_d && (u - reach < 0 || u + reach >= im.cols)) return StripeRejection::kBorder;
  const Evaluator ev{&im, sigma, radius, one_d};

  // Candidate line pixels: Steger's test |t n_x|, |t n_y| <= 1/2 is applied to the refined
  // offset below, because the Taylor step overshoots on Gaussian profiles (|t| = d/(1 - d²/s²)
  // for a pixel at distance d), so a line half-way between two pixel centres would fail it in
  // both. Here a pixel needs a ridge (λ < 0) and a Taylor step of at most one pixel; the
  // strongest one is refined.
  bool found = false;
  int pv = v0;
  double best_lambda = 0.0, px = 0.0, py = 0.0;
  for (int v = v0 - 1; v <= v0 + 1; ++v) {
    const Response r = ev.eval(u, v);
    double lambda, nx, ny;
    normal_of(r, one_d, &lambda, &nx, &ny);
    if (!(lambda < 0.0)) continue;
    const double t = -(r.rx * nx + r.ry * ny) / lambda;
    if (std::fabs(t * nx) <= 1.0 && std::fabs(t * ny) <= 1.0 && (!found || lambda < best_lambda)) {
      found = true;
      best_lambda = lambda;
      pv = v;
      px = u + t * nx;
      py = v + t * ny;
    }
  }
  if (!found) return StripeRejection::kFit;

  // Newton refinement along the normal at the sub-pixel point.
  const double x0 = px, y0 = py;
  double lambda = best_lambda, nx = 0.0, ny = 1.0;
  bool converged = false;
  for (int it = 0; it < 8; ++it) {
    const Response r = ev.eval(px, py);
    normal_of(r, one_d, &lambda, &nx, &ny);
    const double lnn = r.rxx * nx * nx + 2.0 * r.rxy * nx * ny + r.ryy * ny * ny;
    if (!(lnn < 0.0)) return StripeRejection::kFit;
    const double s = -(r.rx * nx + r.ry * ny) / lnn;
    px += s * nx;
    py += s * ny;
    lambda = lnn;
    // Stay within the support checked above (a line point moves < 0.5 px here).
    if (std::fabs(px - x0) > 1.0 || std::fabs(py - y0) > 1.0) return StripeRejection::kFit;
    if (std::fabs(s) < 1e-6) {
      converged = true;
      break;
    }
  }
  if (!converged) return StripeRejection::kFit;
  // Steger's criterion on the refined point: inside this column's pixel along u, and inside
  // the searched rows (the refined point may belong to the neighbour of the candidate pixel).
  constexpr double kHalfPixel = 0.5 + 1e-9;
  if (std::fabs(px - u) > kHalfPixel || std::fabs(py - pv) > 1.0 + kHalfPixel)
    return StripeRejection::kFit;

  out->u = px;
  out->v = py;
  out->sigma_px =
      std::sqrt(ev.variance(px, py, nx, ny, lambda, read_var, gain, est.background_dn));
  return StripeRejection::kNone;
}

}  // namespace tracemet::stripe_detail
