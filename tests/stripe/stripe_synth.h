// Synthetic laser stripes with known sub-pixel truth for the stripe tests, and the Cramér-Rao
// bound of the pixel-integrated Gaussian model.
#pragma once

#include <cmath>
#include <cstdint>

#include <Eigen/Dense>
#include <opencv2/core.hpp>

#include "core/random.h"

namespace tracemet::test {

struct SynthStripe {
  int rows = 64;
  int cols = 400;
  double v0 = 32.0;            // stripe centre row at column 0
  double slope = 0.0;          // dv/du (tilted stripe)
  double width_px = 2.0;       // 1σ of the Gaussian before pixel integration
  double amplitude_dn = 1000;  // peak of that Gaussian above background
  double background_dn = 100;
  double read_noise_dn = 20;   // additive Gaussian, DN rms
  double dn_per_electron = 0;  // shot noise: var += dn_per_electron · signal
  int depth = CV_16U;          // CV_8U or CV_16U
  double max_dn = 65535;       // clip level (saturation)
};

// ∫_{k-1/2}^{k+1/2} A exp(-(x-μ)²/(2w²)) dx, the pixel-integrated Gaussian (erf differences).
inline double integrated_gaussian(double k, double mu, double w, double a) {
  const double s = std::sqrt(2.0) * w;
  return a * std::sqrt(M_PI / 2.0) * w * (std::erf((k + 0.5 - mu) / s) - std::erf((k - 0.5 - mu) / s));
}

// True centre row of the stripe at column u.
inline double stripe_centre(const SynthStripe& s, double u) { return s.v0 + s.slope * u; }

// Renders the stripe with Gaussian noise, rounding and clipping to [0, max_dn].
inline cv::Mat render_stripe(const SynthStripe& s, Rng& rng) {
  cv::Mat img(s.rows, s.cols, s.depth == CV_8U ? CV_8UC1 : CV_16UC1);
  for (int u = 0; u < s.cols; ++u) {
    const double mu = stripe_centre(s, u);
    for (int v = 0; v < s.rows; ++v) {
      const double sig = integrated_gaussian(v, mu, s.width_px, s.amplitude_dn);
      const double sd =
          std::sqrt(s.read_noise_dn * s.read_noise_dn + s.dn_per_electron * std::max(sig, 0.0));
      double val = s.background_dn + sig + sd * rng.normal();
      val = std::min(std::max(std::round(val), 0.0), s.max_dn);
      if (s.depth == CV_8U)
        img.at<std::uint8_t>(v, u) = static_cast<std::uint8_t>(val);
      else
        img.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(val);
    }
  }
  return img;
}

// 4x4 Fisher information of θ = (A, μ, w, B) for the pixel-integrated model over rows
// 0..rows-1 with white Gaussian noise σ_n (the model of gauss_fit.cpp, derived independently
// here by central differences of integrated_gaussian).
inline Eigen::Matrix4d fisher_information(double a, double mu, double w, int rows,
                                          double sigma_n) {
  Eigen::Matrix4d f = Eigen::Matrix4d::Zero();
  const double h = 1e-5;
  for (int k = 0; k < rows; ++k) {
    Eigen::Vector4d j;
    j[0] = integrated_gaussian(k, mu, w, 1.0);
    j[1] = (integrated_gaussian(k, mu + h, w, a) - integrated_gaussian(k, mu - h, w, a)) / (2 * h);
    j[2] = (integrated_gaussian(k, mu, w + h, a) - integrated_gaussian(k, mu, w - h, a)) / (2 * h);
    j[3] = 1.0;
    f += j * j.transpose() / (sigma_n * sigma_n);
  }
  return f;
}

// Cramér-Rao bound of the position (1σ, px) with all four parameters unknown.
inline double crb_position_px(double a, double mu, double w, int rows, double sigma_n) {
  const Eigen::Matrix4d f = fisher_information(a, mu, w, rows, sigma_n);
  return std::sqrt(f.inverse()(1, 1));
}

}  // namespace tracemet::test
