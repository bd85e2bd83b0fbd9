// Flatness Monte Carlo uncertainty (evaluate/flatness.h) against analytic expectations: the
// statistical checks with 2000 trials or 40 realisations, which re-evaluate the exact minimum
// zone ~8000 times (~3 min of CPU): label "slow", not in the default run. The small Monte Carlo
// cases (seeding, threads, JSON) are in flatness_test.cpp (label unit).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

#include "core/random.h"
#include "evaluate/flatness.h"
#include "flatness_test_util.h"
#include "test_util.h"

namespace tracemet {
namespace {

using namespace flatness_test;
// Acceptance (issue 5): minimum zone of the constructed sets to 1e-9 relative.
constexpr double kKnownWidthRelTol = 1e-9;

// Form-dominated (3 + 1) zone of width 0.1 mm, noise σ = 1 µm isotropic, every other point at
// >= 20σ from both planes: to first order δF = Σλ_i·δz_ti − δz_b (λ the barycentric
// coordinates of the bottom point in the top triangle), so u(F) = σ·√(1 + Σλ_i²) and the bias
// is zero (second order ~σ²/L). The MC standard deviation has a relative standard error of
// 1/√(2(M − 1)); the tolerance is 4 of them.
TEST(FlatnessMonteCarlo, FormDominatedZoneMatchesFirstOrder) {
  Rng rng(test::seed_from_test_name());
  const double w = 0.1, sigma = 1e-3;
  Points local = known_zone_local(rng, w, Certificate::kFaceVertex, 0, 0);
  for (int i = 0; i < 2000; ++i)
    local.push_back({uniform(rng, -45, 45), uniform(rng, -45, 45), w * uniform(rng, 0.2, 0.8)});
  // Barycentric coordinates of the bottom point (index 3) in the top triangle (0, 1, 2).
  Eigen::Matrix3d m;
  m << local[0].x(), local[1].x(), local[2].x(), local[0].y(), local[1].y(), local[2].y(), 1, 1,
      1;
  const Eigen::Vector3d lambda = m.inverse() * Eigen::Vector3d(local[3].x(), local[3].y(), 1);
  const double u_expected = sigma * std::sqrt(1.0 + lambda.squaredNorm());
  const Points pts = place(local, random_rotation(rng), Eigen::Vector3d(900, 600, -800));
  const std::vector<Eigen::Matrix3d> cov(pts.size(), sigma * sigma * Eigen::Matrix3d::Identity());
  FlatnessOptions o;
  o.monte_carlo_trials = 2000;
  o.seed = 7;
  const FlatnessResult r = evaluate_flatness(pts, cov, o);
  ASSERT_TRUE(r.uncertainty.evaluated);
  const FlatnessUncertainty& u = r.uncertainty.minimum_zone;
  const double m_trials = o.monte_carlo_trials;
  const double sd_rel_tol = 4.0 / std::sqrt(2.0 * (m_trials - 1));
  EXPECT_NEAR(u.u_mm, u_expected, sd_rel_tol * u_expected);
  EXPECT_NEAR(u.noise_bias_mm, 0.0, 4.0 * u_expected / std::sqrt(m_trials));
  EXPECT_NEAR(u.value_mm, w, kKnownWidthRelTol * w);
  EXPECT_LT(u.interval_low_mm, u.value_mm);
  EXPECT_GT(u.interval_high_mm, u.value_mm);
  // 95 % interval of a normal distribution: ±1.96 u (within the MC error of the quantiles,
  // taken as the same relative tolerance).
  EXPECT_NEAR(u.interval_high_mm - u.interval_low_mm, 2 * 1.96 * u.u_mm,
              2 * sd_rel_tol * 2 * 1.96 * u.u_mm);
}

// LS peak-to-valley with one top and one bottom spike (±0.2 mm) far above the noise of the
// other points (|z| <= 10 µm): δPV = δz_top − δz_bot (the LS plane moves by O(σ/√n)), so
// u(PV) = σ·√2.
TEST(FlatnessMonteCarlo, LsPeakToValleyOfTwoSpikesMatchesFirstOrder) {
  Rng rng(test::seed_from_test_name());
  const double sigma = 1e-3;
  Points local;
  for (int i = 0; i < 3000; ++i)
    local.push_back({uniform(rng, -40, 40), uniform(rng, -40, 40), uniform(rng, -0.01, 0.01)});
  local.push_back({10, 5, 0.2});
  local.push_back({-15, 20, -0.2});
  const Points pts = place(local, random_rotation(rng), Eigen::Vector3d(-700, 900, 600));
  const std::vector<Eigen::Matrix3d> cov(pts.size(), sigma * sigma * Eigen::Matrix3d::Identity());
  FlatnessOptions o;
  o.monte_carlo_trials = 2000;
  const FlatnessResult r = evaluate_flatness(pts, cov, o);
  const double u_expected = sigma * std::sqrt(2.0);
  const double sd_rel_tol = 4.0 / std::sqrt(2.0 * (o.monte_carlo_trials - 1));
  EXPECT_NEAR(r.uncertainty.ls_peak_to_valley.u_mm, u_expected, sd_rel_tol * u_expected);
  EXPECT_NEAR(r.uncertainty.ls_peak_to_valley.noise_bias_mm, 0.0,
              4.0 * u_expected / std::sqrt(o.monte_carlo_trials));
}

// A perfect plane measured with noise σ: the flatness F of a realisation is pure noise
// (true flatness 0, so E[F] is its bias), and F is positively homogeneous in the noise, so a
// trial (measured + σ noise = truth + √2σ noise) has E[F_MC] = √2·E[F]. Over realisations x:
//   E_x[E[F_MC | x] − F(x)] = (√2 − 1)·E[F]   (> 0: the MC sees the upward bias,
// but only 41 % of it — flatness.h says so). Checked for MZ and LS PV, with a tolerance of
// 4 standard errors of the ratio estimated from the realisations themselves.
TEST(FlatnessMonteCarlo, NoiseBiasOfPerfectPlaneIsPositiveAndAsExpected) {
  Rng rng(test::seed_from_test_name());
  const double sigma = 1e-3;
  const int realisations = 40, n = 400;
  FlatnessOptions o;
  o.monte_carlo_trials = 100;
  std::vector<double> f_mz, b_mz, f_pv, b_pv;
  for (int k = 0; k < realisations; ++k) {
    Points local;
    for (int i = 0; i < n; ++i)
      local.push_back(Eigen::Vector3d(uniform(rng, -25, 25), uniform(rng, -25, 25), 0.0) +
                      sigma * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()));
    const Points pts = place(local, random_rotation(rng), Eigen::Vector3d(600, 700, 800));
    const std::vector<Eigen::Matrix3d> cov(pts.size(), sigma * sigma * Eigen::Matrix3d::Identity());
    o.seed = 100 + k;
    const FlatnessResult r = evaluate_flatness(pts, cov, o);
    EXPECT_GT(r.uncertainty.minimum_zone.noise_bias_mm, 0.0);
    EXPECT_GT(r.uncertainty.ls_peak_to_valley.noise_bias_mm, 0.0);
    f_mz.push_back(r.minimum_zone.width_mm);
    b_mz.push_back(r.uncertainty.minimum_zone.noise_bias_mm);
    f_pv.push_back(r.ls_peak_to_valley_mm);
    b_pv.push_back(r.uncertainty.ls_peak_to_valley.noise_bias_mm);
  }
  auto check = [&](const std::vector<double>& f, const std::vector<double>& b, const char* what) {
    const double nr = static_cast<double>(f.size());
    double mf = 0, mb = 0;
    for (std::size_t i = 0; i < f.size(); ++i) mf += f[i] / nr, mb += b[i] / nr;
    // Delta-method standard error of mb/mf from the per-realisation residuals b − ratio·f.
    const double ratio = mb / mf;
    double ss = 0;
    for (std::size_t i = 0; i < f.size(); ++i) ss += std::pow(b[i] - ratio * f[i], 2);
    const double se = std::sqrt(ss / (nr - 1) / nr) / mf;
    SCOPED_TRACE(what);
    EXPECT_NEAR(ratio, std::sqrt(2.0) - 1.0, 4.0 * se);
    EXPECT_LT(se, 0.05);  // the check is informative
  };
  check(f_mz, b_mz, "minimum zone");
  check(f_pv, b_pv, "LS peak-to-valley");
}

}  // namespace
}  // namespace tracemet
