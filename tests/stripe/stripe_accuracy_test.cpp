// Accuracy of the three stripe estimators on synthetic pixel-integrated Gaussian stripes with
// known sub-pixel truth: bias over the sub-pixel phase, efficiency against the Cramér-Rao bound
// of the 4-parameter model, honesty of the reported 1σ, saturation, noise-only columns, 8 and 16
// bit. Each image column is one trial (columns are independent except for Steger, whose filters
// span ~2σ columns; its scatter is still the per-point scatter).
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "stripe/stripe.h"
#include "stripe_synth.h"
#include "test_util.h"

namespace tracemet {
namespace {

using test::SynthStripe;

// Brief's acceptance bounds (tests/stripe contract).
constexpr double kBiasTolPx = 0.01;        // |mean error| for every method
constexpr double kGaussCrbRatioMax = 1.25;  // std / CRB of the Gaussian fit at SNR 50
constexpr double kCentroidCrbRatioMax = 2.5;
constexpr double kSigmaRatioMin = 0.8;      // mean(reported σ) / std(observed)
constexpr double kSigmaRatioMax = 1.2;
// The bias estimate must resolve kBiasTolPx: its own standard error is kept below a quarter.
constexpr double kMaxBiasStandardErrorPx = 0.25 * kBiasTolPx;
// Sanity check of the CRB computation: the position-only bound of a Gaussian sampled with unit
// pixels is σ_n/A · sqrt(2w/√π) = 1.062 · sqrt(w) σ_n/A (from the Fisher information
// A²/σ_n² ∫ (x/w²)² exp(-x²/w²) dx = A² √π / (2 w σ_n²)); pixel integration adds 1/12 px² to w²,
// 0.5 % at w = 2 px.
constexpr double kCrbSanityRelTol = 0.02;
// Fraction of columns with a stripe that must be found at SNR >= 10.
constexpr double kMinFoundFraction = 0.98;

const StripeMethod kMethods[] = {StripeMethod::kCentroid, StripeMethod::kGaussFit,
                                 StripeMethod::kSteger};

struct Stats {
  int n = 0;
  double mean_err = 0.0;   // px
  double std_err = 0.0;    // px, about the per-image (per-phase) means
  double mean_sigma = 0.0; // px, reported
  int found = 0, columns = 0, saturated = 0, border = 0;
};

// Runs `method` on `images` (truth row = stripe_centre at the point's u) and pools the errors.
// The scatter is taken about each image's own mean so that a phase-dependent bias does not
// count as noise.
Stats evaluate(const std::vector<SynthStripe>& specs, const std::vector<cv::Mat>& images,
               const StripeOptions& options) {
  Stats s;
  double sum = 0.0, sum_dev2 = 0.0, sum_sigma = 0.0;
  for (std::size_t i = 0; i < images.size(); ++i) {
    StripeSummary summary;
    const std::vector<StripePoint> pts = extract_stripe(images[i], options, &summary);
    s.found += summary.found;
    s.columns += summary.columns;
    s.saturated += summary.saturated;
    s.border += summary.rejected_border;
    if (pts.empty()) continue;
    std::vector<double> e;
    for (const StripePoint& p : pts) {
      e.push_back(p.v - test::stripe_centre(specs[i], p.u));
      sum_sigma += p.sigma_px;
    }
    double m = 0.0;
    for (double x : e) m += x;
    m /= e.size();
    for (double x : e) sum_dev2 += (x - m) * (x - m);
    sum += m * e.size();
    s.n += static_cast<int>(e.size());
  }
  if (s.n > 1) {
    s.mean_err = sum / s.n;
    s.std_err = std::sqrt(sum_dev2 / (s.n - static_cast<int>(images.size())));
    s.mean_sigma = sum_sigma / s.n;
  }
  return s;
}

// `phases` images of `spec` with the centre at v0 + k/phases, k = 0..phases-1.
std::vector<SynthStripe> phase_specs(const SynthStripe& spec, int phases) {
  std::vector<SynthStripe> out;
  for (int k = 0; k < phases; ++k) {
    SynthStripe s = spec;
    s.v0 = spec.v0 + static_cast<double>(k) / phases;
    out.push_back(s);
  }
  return out;
}
std::vector<cv::Mat> render_all(const std::vector<SynthStripe>& specs, Rng& rng) {
  std::vector<cv::Mat> out;
  for (const SynthStripe& s : specs) out.push_back(test::render_stripe(s, rng));
  return out;
}

TEST(StripeCrb, PositionBoundMatchesTheClosedFormAndDecouples) {
  for (double w : {2.0, 3.0, 4.0}) {
    const double a = 1000.0, sn = 20.0, mu = 40.3;
    const Eigen::Matrix4d f = test::fisher_information(a, mu, w, 80, sn);
    const double position_only = 1.0 / std::sqrt(f(1, 1));
    const double closed_form = std::sqrt(2.0 * w / std::sqrt(M_PI)) * sn / a;
    EXPECT_NEAR(position_only / closed_form, 1.0, kCrbSanityRelTol) << "w = " << w;
    // By symmetry the position decouples from amplitude, width and background.
    EXPECT_NEAR(test::crb_position_px(a, mu, w, 80, sn) / position_only, 1.0, 0.01);
  }
  EXPECT_NEAR(std::sqrt(2.0 / std::sqrt(M_PI)), 1.062, 5e-4);  // the "1.06" of the contract
}

// Noise-free, 16-bit (quantisation < 2e-4 px): the systematic error at every sub-pixel phase.
TEST(StripeAccuracy, NoiseFreeErrorBelowToleranceAtEveryPhase) {
  Rng rng(test::seed_from_test_name());
  for (double w : {1.0, 1.5, 2.0, 3.0, 4.0}) {
    SynthStripe spec;
    spec.rows = 72;
    spec.cols = 48;  // Steger needs neighbouring columns
    spec.v0 = 36.0;
    spec.width_px = w;
    spec.amplitude_dn = 3000;
    spec.background_dn = 200;
    spec.read_noise_dn = 0.0;
    for (StripeMethod m : kMethods) {
      StripeOptions o;
      o.method = m;
      o.noise.read_noise_dn = 0.0;
      double worst = 0.0;
      for (const SynthStripe& s : phase_specs(spec, 20)) {
        const std::vector<StripePoint> pts = extract_stripe(test::render_stripe(s, rng), o);
        ASSERT_FALSE(pts.empty()) << to_string(m) << " w = " << w << " v0 = " << s.v0;
        const StripePoint& p = pts[pts.size() / 2];
        worst = std::max(worst, std::fabs(p.v - s.v0));
      }
      EXPECT_LT(worst, kBiasTolPx) << to_string(m) << " w = " << w;
      RecordProperty(to_string(m) + "_w" + std::to_string(static_cast<int>(w * 10)) +
                         "_max_err_px",
                     std::to_string(worst));
    }
  }
}

// SNR 50 (A = 2000 DN, σ_n = 40 DN, background 300 DN), 20 phases x 200 columns per width.
class StripeSnr50 : public ::testing::TestWithParam<double> {};

TEST_P(StripeSnr50, BiasEfficiencyAndHonestSigma) {
  const double w = GetParam();
  Rng rng(test::seed_from_test_name());
  SynthStripe spec;
  spec.rows = 64;
  spec.cols = 200;
  spec.v0 = 32.0;
  spec.width_px = w;
  spec.amplitude_dn = 2000;
  spec.background_dn = 300;
  spec.read_noise_dn = 40;
  const std::vector<SynthStripe> specs = phase_specs(spec, 20);
  const std::vector<cv::Mat> images = render_all(specs, rng);
  double crb2 = 0.0;  // mean CRB² over the phases
  for (const SynthStripe& s : specs)
    crb2 += std::pow(test::crb_position_px(s.amplitude_dn, s.v0, w, s.rows, s.read_noise_dn), 2);
  const double crb = std::sqrt(crb2 / specs.size());

  for (StripeMethod m : kMethods) {
    for (bool known_noise : {true, false}) {
      StripeOptions o;
      o.method = m;
      o.noise.read_noise_dn = known_noise ? spec.read_noise_dn : -1.0;
      const Stats st = evaluate(specs, images, o);
      const std::string what = to_string(m) + (known_noise ? " (given noise)" : " (estimated)") +
                               " w = " + std::to_string(w);
      ASSERT_GT(st.n, 0) << what;
      // Steger's 2D filters cannot run on the first and last ~2σ+4 columns (border).
      EXPECT_GE(st.found, kMinFoundFraction * (st.columns - st.border)) << what;
      EXPECT_LT(st.border, m == StripeMethod::kSteger ? st.columns / 4 : 1) << what;
      ASSERT_LT(st.std_err / std::sqrt(st.n), kMaxBiasStandardErrorPx) << what;
      EXPECT_LT(std::fabs(st.mean_err), kBiasTolPx) << what;
      const double sigma_ratio = st.mean_sigma / st.std_err;
      EXPECT_GE(sigma_ratio, kSigmaRatioMin) << what;
      EXPECT_LE(sigma_ratio, kSigmaRatioMax) << what;
      if (m == StripeMethod::kGaussFit) {
        EXPECT_LE(st.std_err / crb, kGaussCrbRatioMax) << what;
      }
      if (m == StripeMethod::kCentroid) {
        EXPECT_LE(st.std_err / crb, kCentroidCrbRatioMax) << what;
      }
      if (known_noise) {
        const std::string key = to_string(m) + "_w" + std::to_string(static_cast<int>(w));
        RecordProperty(key + "_bias_px", std::to_string(st.mean_err));
        RecordProperty(key + "_std_over_crb", std::to_string(st.std_err / crb));
        RecordProperty(key + "_sigma_ratio", std::to_string(sigma_ratio));
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Widths, StripeSnr50, ::testing::Values(1.0, 2.0, 4.0),
                         [](const auto& info) {
                           return "w" + std::to_string(static_cast<int>(info.param));
                         });

// The reported σ stays honest over the SNR range 10..100 and with shot noise.
TEST(StripeAccuracy, ReportedSigmaMatchesScatterAcrossSnrAndShotNoise) {
  Rng rng(test::seed_from_test_name());
  struct Case {
    double snr, gain;
  };
  for (const Case c : {Case{10, 0.0}, Case{100, 0.0}, Case{50, 1.0}}) {
    SynthStripe spec;
    spec.rows = 64;
    spec.cols = 400;
    spec.v0 = 32.0;
    spec.width_px = 1.5;
    spec.amplitude_dn = 2000;
    spec.background_dn = 300;
    // With shot noise (1 DN/e-) the peak pixel's variance is read² + A: SNR defined at the peak.
    spec.dn_per_electron = c.gain;
    spec.read_noise_dn = c.gain > 0 ? 10.0 : spec.amplitude_dn / c.snr;
    const std::vector<SynthStripe> specs = phase_specs(spec, 5);
    const std::vector<cv::Mat> images = render_all(specs, rng);
    for (StripeMethod m : kMethods) {
      StripeOptions o;
      o.method = m;
      o.noise.read_noise_dn = spec.read_noise_dn;
      o.noise.dn_per_electron = c.gain;
      const Stats st = evaluate(specs, images, o);
      const std::string what = to_string(m) + " snr " + std::to_string(c.snr) + " gain " +
                               std::to_string(c.gain);
      ASSERT_GT(st.n, 100) << what;
      const double ratio = st.mean_sigma / st.std_err;
      EXPECT_GE(ratio, kSigmaRatioMin) << what;
      EXPECT_LE(ratio, kSigmaRatioMax) << what;
    }
  }
}

// A realistic 8-bit frame (peak 180 DN, read noise 2 DN, 1σ width 1.25 px, background 10 DN)
// and the same stripe in 16 bit: both work, unbiased, with an honest σ.
TEST(StripeAccuracy, EightAndSixteenBitImages) {
  Rng rng(test::seed_from_test_name());
  for (int depth : {CV_8U, CV_16U}) {
    SynthStripe spec;
    spec.rows = 48;
    spec.cols = 500;
    spec.v0 = 24.0;
    spec.width_px = 1.25;
    spec.depth = depth;
    const double scale = depth == CV_8U ? 1.0 : 16.0;  // 12-bit data in the 16-bit image
    spec.amplitude_dn = 180 * scale;
    spec.background_dn = 10 * scale;
    spec.read_noise_dn = 2 * scale;
    spec.max_dn = depth == CV_8U ? 255 : 4095;
    const std::vector<SynthStripe> specs = phase_specs(spec, 10);
    const std::vector<cv::Mat> images = render_all(specs, rng);
    for (StripeMethod m : kMethods) {
      StripeOptions o;  // noise estimated, bit depth from the type (16-bit: 12 given)
      o.method = m;
      if (depth == CV_16U) o.bit_depth = 12;
      const Stats st = evaluate(specs, images, o);
      const std::string what = to_string(m) + (depth == CV_8U ? " 8-bit" : " 16-bit");
      ASSERT_GT(st.n, 0) << what;
      EXPECT_EQ(st.saturated, 0) << what;
      ASSERT_LT(st.std_err / std::sqrt(st.n), kMaxBiasStandardErrorPx) << what;
      EXPECT_LT(std::fabs(st.mean_err), kBiasTolPx) << what;
      const double ratio = st.mean_sigma / st.std_err;
      EXPECT_GE(ratio, kSigmaRatioMin) << what;
      EXPECT_LE(ratio, kSigmaRatioMax) << what;
    }
  }
}

// A stripe clipped at 255 (A = 400 DN in 8 bit): every point is flagged, and the symmetric
// clipping leaves the position nearly unbiased (fit: clipped pixels left out).
TEST(StripeAccuracy, SaturatedStripesAreFlagged) {
  constexpr double kSaturatedBiasTolPx = 0.05;  // 8-bit, noise 2 DN: quantisation-limited
  Rng rng(test::seed_from_test_name());
  SynthStripe spec;
  spec.rows = 48;
  spec.cols = 300;
  spec.v0 = 24.3;
  spec.width_px = 2.0;
  spec.depth = CV_8U;
  spec.amplitude_dn = 400;
  spec.background_dn = 10;
  spec.read_noise_dn = 2;
  spec.max_dn = 255;
  const std::vector<SynthStripe> specs = {spec};
  const std::vector<cv::Mat> images = render_all(specs, rng);
  for (StripeMethod m : kMethods) {
    StripeOptions o;
    o.method = m;
    StripeSummary summary;
    const std::vector<StripePoint> pts = extract_stripe(images[0], o, &summary);
    ASSERT_GT(pts.size(), 200u) << to_string(m);
    EXPECT_EQ(summary.saturated, summary.found) << to_string(m);
    EXPECT_DOUBLE_EQ(summary.saturation_dn, 255.0);
    for (const StripePoint& p : pts) {
      ASSERT_TRUE(p.saturated) << to_string(m) << " u = " << p.u;
      EXPECT_LE(p.quality, 0.5) << to_string(m);
    }
    const Stats st = evaluate(specs, images, o);
    EXPECT_LT(std::fabs(st.mean_err), kSaturatedBiasTolPx) << to_string(m);
  }
}

// Columns without a stripe (pure noise over a background) return nothing.
TEST(StripeAccuracy, PureNoiseColumnsReturnNothing) {
  Rng rng(test::seed_from_test_name());
  SynthStripe spec;
  spec.rows = 128;
  spec.cols = 2000;
  spec.amplitude_dn = 0.0;
  spec.background_dn = 300;
  spec.read_noise_dn = 20;
  const cv::Mat img = test::render_stripe(spec, rng);
  for (StripeMethod m : kMethods) {
    for (double noise : {-1.0, 20.0}) {
      StripeOptions o;
      o.method = m;
      o.noise.read_noise_dn = noise;
      StripeSummary s;
      const std::vector<StripePoint> pts = extract_stripe(img, o, &s);
      EXPECT_EQ(pts.size(), 0u) << to_string(m) << " noise " << noise;
      EXPECT_EQ(s.found, 0);
      EXPECT_EQ(s.rejected_low_snr + s.rejected_border + s.rejected_width + s.rejected_fit,
                s.columns);
      if (noise < 0) {
        // The pooled estimate is the noise of the image (the pure-noise flanks).
        constexpr double kNoiseEstimateRelTol = 0.05;
        EXPECT_NEAR(s.read_noise_dn / spec.read_noise_dn, 1.0, kNoiseEstimateRelTol);
      }
    }
  }
}

}  // namespace
}  // namespace tracemet
