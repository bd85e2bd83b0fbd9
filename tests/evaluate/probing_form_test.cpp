// The VDI/VDE 2634-2 probing form error P_F (evaluate/probing_form.h) on synthetic spheres with
// a known form and known noise: the range of a known form, U(P_F) against the scatter of
// repeats, the budget and verdicts, and bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "core/random.h"
#include "evaluate/probing_form.h"
#include "test_util.h"

namespace tracemet {
namespace {

constexpr double kRadiusMm = 1.5;  // as the simulated reference sphere (preset default_sphere)

// n points of a Fibonacci grid on the sphere's cap of polar half-angle `half_angle` (rad)
// around +z, at radius r + form(θ, φ).
template <typename Form>
std::vector<Eigen::Vector3d> grid_cap(const Sphere& s, double half_angle, int n, Form form) {
  std::vector<Eigen::Vector3d> pts;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  const double zmin = std::cos(half_angle);
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - (1.0 - zmin) * (i + 0.5) / n;
    const double theta = std::acos(z), phi = golden * i;
    const Eigen::Vector3d u(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), z);
    pts.push_back(s.centre + (s.radius + form(theta, phi)) * u);
  }
  return pts;
}

CertifiedValue form_certificate(double form_mm, double U_mm) {
  CertifiedValue c;
  c.name = "form";
  c.calibrated_mm = form_mm;
  c.expanded_uncertainty_mm = U_mm;
  c.coverage_factor = 2.0;
  return c;
}

// A noise-free full sphere with the form f = a·cos(4φ)·sin⁴θ (a spherical harmonic of degree 4,
// orthogonal to the centre and radius, so the LS sphere is the true one and the residuals are f):
// without the 0.3 % removal P_F is the range of f over the grid's points (golden: computed from
// the grid, a little under 2a), to the fit's rounding (kFitTolMm). With the removal it drops by
// what the extreme 0.3 % of the points span, to at most 2a and, for this smooth form, at least
// 0.9·2a. No Monte Carlo (no covariances): not evaluated, and a verdict is inconclusive.
TEST(ProbingForm, RangeOfAKnownFormOnANoiseFreeSphere) {
  constexpr double kA = 2e-3, kFitTolMm = 1e-9;
  const Sphere truth{Eigen::Vector3d(0.3, -0.2, 5.0), kRadiusMm};
  auto form = [&](double theta, double phi) {
    return kA * std::cos(4.0 * phi) * std::pow(std::sin(theta), 4);
  };
  const auto pts = grid_cap(truth, M_PI, 20000, form);
  double lo = 1e9, hi = -1e9;
  for (const auto& p : pts) {
    const double e = (p - truth.centre).norm() - truth.radius;
    lo = std::min(lo, e);
    hi = std::max(hi, e);
  }
  const Sphere start{truth.centre + Eigen::Vector3d(0.01, 0.0, -0.01), 1.49};
  ProbingFormOptions options;
  options.outlier_fraction = 0.0;
  options.monte_carlo_trials = 0;
  ProbingFormResult r =
      evaluate_probing_form(pts, {}, start, form_certificate(0.0, 0.05e-3), options);
  finish_probing_form(r, 10e-3, DecisionRule::kGuardBanded);
  EXPECT_NEAR(r.value_mm, hi - lo, kFitTolMm);
  EXPECT_LT(hi - lo, 2.0 * kA);
  EXPECT_GT(hi - lo, 0.999 * 2.0 * kA);
  EXPECT_LT((r.fit.sphere.centre - truth.centre).norm(), kFitTolMm);
  EXPECT_EQ(r.points_removed, 0u);
  EXPECT_FALSE(r.evaluated);
  EXPECT_FALSE(r.valid);
  EXPECT_NE(r.status.find("monte_carlo_trials = 0"), std::string::npos) << r.status;
  ASSERT_TRUE(r.decision.has_value());
  EXPECT_EQ(r.decision->verdict, Verdict::kInconclusive);

  options.outlier_fraction = kVdi2634OutlierFraction;
  const ProbingFormResult t =
      evaluate_probing_form(pts, {}, start, form_certificate(0.0, 0.05e-3), options);
  EXPECT_EQ(t.points_removed, 60u);  // ⌊0.003·20000⌋
  EXPECT_EQ(t.points_used, 20000u - 60u);
  ASSERT_EQ(t.removed.size(), 60u);
  EXPECT_TRUE(std::is_sorted(t.removed.begin(), t.removed.end()));
  // The removed points are the 60 with the largest |f| (the residuals of the untrimmed fit are
  // f to kFitTolMm): none kept has a larger one.
  std::vector<bool> is_removed(pts.size(), false);
  double smallest_removed = 1e9, largest_kept = 0.0;
  for (std::size_t i : t.removed) is_removed[i] = true;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const double e = std::abs((pts[i] - truth.centre).norm() - truth.radius);
    if (is_removed[i]) smallest_removed = std::min(smallest_removed, e);
    else largest_kept = std::max(largest_kept, e);
  }
  EXPECT_GE(smallest_removed, largest_kept - kFitTolMm);
  EXPECT_LT(t.value_mm, r.value_mm);
  EXPECT_GT(t.value_mm, 0.9 * 2.0 * kA);
}

// Noise only (σ = 0.5 µm, isotropic) on a 70° cap of 5000 points, as the simulated sphere's lit
// cap: P_F is the range of the kept residuals, ≈ 2·z·σ with z = 2.9677 the two-sided 0.3 %
// point of the normal (the removal takes the ⌊0.003·n⌋ largest |e|, and the kept extremes on
// both sides lie just inside ±z·σ), within 3 standard deviations of that order statistic:
// sd(2zσ) = 2σ·√(p(1 − p)/n) / (2φ(z)), p = 0.003 (0.079 µm here). Over kRepeats
// noise draws the standard deviation s of P_F is compared with the Monte Carlo u, which sees
// √2× the noise (probing_form.h: u ≈ √2·s for a noise-dominated P_F); the bounds allow 3 times
// the sampling error of s from 100 repeats (1/√198 = 7 %) and of the mean u from 40 trials each.
// A Monte Carlo that did not repeat the removal (the untrimmed range of fresh noise scatters
// several times more), ignored the covariances (u = 0) or sampled them at the wrong scale (a
// factor 2 on the noise's σ) fails them.
TEST(ProbingForm, MonteCarloUncertaintyAgainstTheScatterOfRepeats) {
  constexpr int kRepeats = 100, kPoints = 5000;
  constexpr double kSigmaMm = 0.5e-3, kTrimmedZ = 2.9677, kP = 0.003;
  const double density = 2.0 * std::exp(-0.5 * kTrimmedZ * kTrimmedZ) / std::sqrt(2.0 * M_PI);
  const double kRangeScatterMm = 3.0 * 2.0 * kSigmaMm * std::sqrt(kP * (1 - kP) / kPoints) / density;
  constexpr double kMinRatio = 1.41 / 1.25, kMaxRatio = 1.41 * 1.25;
  const Sphere truth{Eigen::Vector3d(0.0, 0.0, 0.0), kRadiusMm};
  Rng rng(test::seed_from_test_name());
  const std::vector<Eigen::Matrix3d> cov(kPoints,
                                         kSigmaMm * kSigmaMm * Eigen::Matrix3d::Identity());
  ProbingFormOptions options;
  options.monte_carlo_trials = 40;
  std::vector<double> values;
  double sum_u = 0.0;
  for (int i = 0; i < kRepeats; ++i) {
    auto pts = grid_cap(truth, 70.0 * M_PI / 180.0, kPoints, [](double, double) { return 0.0; });
    for (auto& p : pts) p += kSigmaMm * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
    options.seed = static_cast<std::uint64_t>(i) + 1;
    const ProbingFormResult r =
        evaluate_probing_form(pts, cov, truth, form_certificate(0.0, 0.01e-3), options);
    ASSERT_TRUE(r.valid) << r.status;
    EXPECT_EQ(r.points_removed, 15u);  // ⌊0.003·5000⌋
    EXPECT_NEAR(r.value_mm, 2.0 * kTrimmedZ * kSigmaMm, kRangeScatterMm);
    EXPECT_GT(r.monte_carlo.noise_bias_mm, 0.0);
    EXPECT_LE(r.monte_carlo.interval_low_mm, r.monte_carlo.mc_mean_mm);
    EXPECT_GE(r.monte_carlo.interval_high_mm, r.monte_carlo.mc_mean_mm);
    values.push_back(r.value_mm);
    sum_u += r.u_random_mm;
  }
  double mean = 0.0;
  for (double v : values) mean += v / kRepeats;
  const double s = test::sample_stddev(values);
  const double ratio = (sum_u / kRepeats) / s;
  EXPECT_GT(ratio, kMinRatio) << "u_MC " << sum_u / kRepeats << " s " << s;
  EXPECT_LT(ratio, kMaxRatio) << "u_MC " << sum_u / kRepeats << " s " << s;
  std::printf("P_F mean %.4f um, s %.4f um (order-statistic sd %.4f um), u_MC %.4f um\n",
              mean * 1e3, s * 1e3, kRangeScatterMm / 3.0 * 1e3, sum_u / kRepeats * 1e3);
}

// The budget: u_artefact = √((F_s² + u_s²)/3) from the certified form (F_s = 1 µm, U_s = 0.1 µm
// at k = 2), U = 2·√(u_random² + u_artefact² + u_calibration²) with the calibration's Monte Carlo
// blind to a shift (the fit absorbs it) and not to a scale; a pass against an MPE above
// P_F + U, inconclusive within P_F ± U, fail below P_F − U; the same seed the same result on 1
// and on 2 threads (this machine's TBB runs 2).
TEST(ProbingForm, BudgetVerdictsAndReproducibility) {
  constexpr double kSigmaMm = 0.3e-3;
  const Sphere truth{Eigen::Vector3d(1.0, 2.0, 3.0), kRadiusMm};
  Rng rng(test::seed_from_test_name());
  auto pts = grid_cap(truth, 1.2, 3000, [](double, double) { return 0.0; });
  for (auto& p : pts) p += kSigmaMm * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
  const std::vector<Eigen::Matrix3d> cov(pts.size(), kSigmaMm * kSigmaMm * Eigen::Matrix3d::Identity());
  const CertifiedValue cert = form_certificate(1e-3, 0.1e-3);
  ProbingFormOptions options;
  options.monte_carlo_trials = 50;
  options.threads = 1;
  ProbingFormResult r = evaluate_probing_form(pts, cov, truth, cert, options);
  ASSERT_TRUE(r.valid) << r.status;
  const double u_cert = 0.05e-3;
  EXPECT_NEAR(r.u_artefact_mm, std::sqrt((1e-6 + u_cert * u_cert) / 3.0), 1e-15);
  EXPECT_NEAR(r.U_value_mm, 2.0 * std::hypot(r.u_random_mm, r.u_artefact_mm), 1e-15);
  EXPECT_GT(r.u_random_mm, 0.0);
  EXPECT_EQ(r.u_random_mm, r.monte_carlo.u_mm);
  EXPECT_FALSE(r.calibration_evaluated);
  EXPECT_EQ(r.u_calibration_mm, 0.0);
  // A calibration that moves every point along z by θ (one parameter, u = 0.2 µm): it shifts the
  // sphere, which the fit absorbs, so P_F does not change and u_calibration is 0 to rounding; one
  // that scales z by (1 + θ) (u = 1e-3) makes the cap an ellipsoid cap and gives u_calibration > 0.
  ProbingFormCalibration shift, scale;
  shift.covariance = scale.covariance = Eigen::MatrixXd::Identity(1, 1);
  shift.covariance(0, 0) = 0.2e-3 * 0.2e-3;
  scale.covariance(0, 0) = 1e-6;
  for (const auto& p : pts) {
    shift.point_jacobians.push_back(Eigen::Vector3d::UnitZ());
    scale.point_jacobians.push_back(Eigen::Vector3d(0.0, 0.0, p.z() - truth.centre.z()));
  }
  const ProbingFormResult shifted = evaluate_probing_form(pts, cov, truth, cert, options, {}, &shift);
  ASSERT_TRUE(shifted.calibration_evaluated);
  EXPECT_LT(shifted.u_calibration_mm, 1e-9);
  const ProbingFormResult scaled = evaluate_probing_form(pts, cov, truth, cert, options, {}, &scale);
  EXPECT_GT(scaled.u_calibration_mm, 1e-6);
  EXPECT_EQ(scaled.u_random_mm, r.u_random_mm);  // the noise trials are the same
  EXPECT_NEAR(scaled.U_value_mm,
              2.0 * std::sqrt(r.u_random_mm * r.u_random_mm + r.u_artefact_mm * r.u_artefact_mm +
                              scaled.u_calibration_mm * scaled.u_calibration_mm),
              1e-15);
  options.threads = 2;
  const ProbingFormResult again = evaluate_probing_form(pts, cov, truth, cert, options);
  EXPECT_EQ(again.u_random_mm, r.u_random_mm);
  EXPECT_EQ(again.value_mm, r.value_mm);

  struct Case {
    double mpe_mm;
    Verdict verdict;
  };
  for (const Case& c : {Case{r.value_mm + r.U_value_mm + 1e-6, Verdict::kPass},
                        Case{r.value_mm, Verdict::kInconclusive},
                        Case{r.value_mm - r.U_value_mm - 1e-6, Verdict::kFail}}) {
    ProbingFormResult d = r;
    finish_probing_form(d, c.mpe_mm, DecisionRule::kGuardBanded);
    ASSERT_TRUE(d.decision.has_value());
    EXPECT_EQ(d.decision->verdict, c.verdict) << c.mpe_mm;
    // Not valid: never a pass, whatever the MPE.
    d.valid = false;
    finish_probing_form(d, c.mpe_mm, DecisionRule::kGuardBanded);
    EXPECT_EQ(d.decision->verdict, Verdict::kInconclusive) << c.mpe_mm;
  }
  const Json j = to_json(r);
  EXPECT_EQ(j["quantity"], "probing_form_error");
  EXPECT_EQ(j["value_mm"].get<double>(), r.value_mm);
  EXPECT_EQ(j["valid"], true);
}

TEST(ProbingForm, BadInputIsAnInputError) {
  const Sphere truth{Eigen::Vector3d::Zero(), kRadiusMm};
  const auto pts = grid_cap(truth, 1.2, 2000, [](double, double) { return 0.0; });
  const CertifiedValue cert = form_certificate(0.0, 0.05e-3);
  auto message = [&](const std::vector<Eigen::Vector3d>& p, const std::vector<Eigen::Matrix3d>& c,
                     const ProbingFormOptions& o) {
    return test::input_error_message([&] { (void)evaluate_probing_form(p, c, truth, cert, o); });
  };
  std::vector<Eigen::Matrix3d> cov(pts.size(), 1e-7 * Eigen::Matrix3d::Identity());
  // Too few points for a surface: evaluated, but not valid (the reason says why).
  const std::vector<Eigen::Vector3d> few(pts.begin(), pts.begin() + 999);
  const ProbingFormResult f = evaluate_probing_form(
      few, std::vector<Eigen::Matrix3d>(cov.begin(), cov.begin() + 999), truth, cert);
  EXPECT_FALSE(f.valid);
  EXPECT_NE(f.status.find("999 points, fewer than 1000"), std::string::npos) << f.status;
  EXPECT_NE(message(pts, std::vector<Eigen::Matrix3d>(cov.begin(), cov.end() - 1), {})
                .find("1999 covariances for 2000 points"),
            std::string::npos);
  cov[7] = -1e-7 * Eigen::Matrix3d::Identity();
  EXPECT_NE(message(pts, cov, {}).find("point 7: covariance is not positive semi-definite"),
            std::string::npos);
  // With vertex ids the cloud's vertex is named.
  std::vector<std::size_t> ids(pts.size());
  for (std::size_t i = 0; i < ids.size(); ++i) ids[i] = 1000 + i;
  EXPECT_NE(test::input_error_message(
                [&] { (void)evaluate_probing_form(pts, cov, truth, cert, {}, ids); })
                .find("cloud vertex 1007: covariance is not positive semi-definite"),
            std::string::npos);
  auto nan_pts = pts;
  nan_pts[3].y() = std::nan("");
  EXPECT_NE(message(nan_pts, {}, {}).find("point 3 has a non-finite coordinate"), std::string::npos);
  ProbingFormOptions o;
  o.monte_carlo_trials = 5;
  EXPECT_NE(message(pts, {}, o).find("monte_carlo_trials"), std::string::npos);
  o = {};
  o.coverage_probability = 1.0;
  EXPECT_NE(message(pts, {}, o).find("coverage_probability"), std::string::npos);
}

}  // namespace
}  // namespace tracemet
