// The VDI/VDE 2634-2 flatness measurement error F (evaluate/flatness_error.h): the simulated
// flat's certificate against the simulator's surface, F and U(F) on synthetic flats of known
// form and noise (repeats against the Monte Carlo u), the verdict, and bad input (wrong
// certificate type, too few points, an aperture the cloud does not cover, no covariances).
#include "evaluate/flatness_error.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "acquire/sim/artefact_flat.h"
#include "acquire/sim/sim_config.h"
#include "core/error.h"
#include "core/random.h"
#include "geometry/plane.h"
#include "test_util.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;

ArtefactCertificate flat_certificate() {
  return read_artefact_certificate(
      (fs::path(TRACEMET_SOURCE_DIR) / "artefacts/certificates/sim_optical_flat_r5mm_bow0p5um.json")
          .string());
}

// Form of the synthetic flats: the simulated flat's paraboloid z = b (1 − r²/R²), b = 0.5 µm,
// R = 5 mm, whose flatness over the 5 mm aperture is b (2.5/5)² = 0.125 µm.
constexpr double kBowMm = 0.5e-3, kFlatRadiusMm = 5.0;
constexpr double kNoiseSigmaMm = 0.3e-3;  // per point, along z (the simulated sensor's ~0.33 µm)

// A square grid of `spacing_mm` over |x|, |y| <= half_mm on the paraboloid, z noise N(0, σ²)
// from `rng` (σ = 0: none), covariance diag(0, 0, σ_cov²).
PointCloud synthetic_flat(double spacing_mm, double half_mm, double sigma_mm, double sigma_cov_mm,
                          Rng& rng) {
  PointCloud c;
  const Eigen::Matrix3d cov = Eigen::Vector3d(0.0, 0.0, sigma_cov_mm * sigma_cov_mm).asDiagonal();
  const double curvature = kBowMm / (kFlatRadiusMm * kFlatRadiusMm);
  for (double x = -half_mm; x <= half_mm + 1e-9; x += spacing_mm)
    for (double y = -half_mm; y <= half_mm + 1e-9; y += spacing_mm) {
      c.xyz.emplace_back(x, y, kBowMm - curvature * (x * x + y * y) + sigma_mm * rng.normal());
      c.covariance_mm2.push_back(pack_covariance(cov));
    }
  return c;
}

// The certificate is the simulator's truth: the preset's flat, sampled on a polar grid over the
// certificate's aperture (centred on the flat and off centre: for a paraboloid the offset only
// tilts the LS plane), has an LS range equal to the certified flatness. Golden: the analytic
// b·(a/2)²/R² in the certificate; tolerance: rounding of ~1e5 doubles of ~1e-4 mm.
TEST(FlatnessErrorCertificate, HoldsTheSimulatorsFormFlatnessOverTheAperture) {
  constexpr double kTruthToleranceMm = 1e-12;
  const ArtefactCertificate cert = flat_certificate();
  const sim::SimConfig preset = sim::preset_sim_config("default_flat");
  ASSERT_EQ(preset.artefact.type, sim::ArtefactType::kFlat);
  EXPECT_EQ(cert.id, preset.artefact.id);
  EXPECT_EQ(cert.type, ArtefactType::kOpticalFlat);
  const sim::OpticalFlat flat(preset.artefact.flat);
  const double a = 0.5 * cert.aperture_mm;
  for (const Eigen::Vector2d& centre : {Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(0.6, -0.4)}) {
    std::vector<Eigen::Vector3d> pts;
    for (int i = 0; i <= 200; ++i)
      for (int k = 0; k < 360; ++k) {
        const double r = a * i / 200.0, t = 2.0 * M_PI * k / 360.0;
        const double x = centre.x() + r * std::cos(t), y = centre.y() + r * std::sin(t);
        pts.emplace_back(x, y, flat.top_z(x, y));
      }
    const PlaneFit f = fit_plane(pts);
    EXPECT_NEAR(f.residual_max_mm - f.residual_min_mm, cert.certified->calibrated_mm,
                kTruthToleranceMm)
        << centre.transpose();
  }
  // The scan covers the aperture on the top surface: the ROI's line (768 px at 123.74 px/mm)
  // and the stage travel both exceed the aperture, and their corner stays inside the flat.
  ASSERT_TRUE(preset.camera.is_telecentric());
  const double line_mm = preset.roi.width / preset.camera.params[0];  // m_px_per_mm
  const double travel_mm = (preset.stage.frames - 1) * preset.stage.pitch_mm;
  EXPECT_GT(line_mm, cert.aperture_mm);
  EXPECT_GT(travel_mm, cert.aperture_mm);
  EXPECT_LT(std::hypot(0.5 * line_mm, 0.5 * travel_mm), preset.artefact.flat.radius_mm);
}

// F and U(F) on flats of known form and noise. Expected F: the range inequality
// |range(form + noise) − range(noise)| <= range(form) bounds F by the 0.3 %-trimmed range of
// the noise alone, 2·z·σ with z = Φ⁻¹(1 − 0.003/2) = 2.9677 (|r| beyond z·σ has probability
// 0.003), ± the form's 0.125 µm (+ the trimmed range's own scatter, kRangeScatterMm). U: over
// kRepeats noise draws the standard deviation s of F is compared with the Monte Carlo u, which
// sees √2× the noise (flatness_error.h: u ≈ √2·s for a noise-dominated F); the bounds allow
// the ~16 % sampling error of s from 20 repeats at 3σ. A Monte Carlo that did not repeat the
// 0.3 % removal (the untrimmed range of fresh noise: u ~ 8× larger) or ignored the covariances
// (u = 0) fails them.
TEST(FlatnessError, FAndUOfAKnownFormWithNoise) {
  constexpr int kRepeats = 20;
  constexpr double kTrimmedZ = 2.9677;
  constexpr double kRangeScatterMm = 0.03e-3;
  constexpr double kMinRatio = 1.41 / 1.5, kMaxRatio = 1.41 * 1.5;
  const ArtefactCertificate cert = flat_certificate();
  Rng rng(test::seed_from_test_name());
  FlatnessErrorOptions options;
  options.monte_carlo_trials = 40;
  std::vector<double> values;
  double sum_u = 0.0;
  for (int i = 0; i < kRepeats; ++i) {
    const PointCloud cloud = synthetic_flat(0.045, 2.6, kNoiseSigmaMm, kNoiseSigmaMm, rng);
    options.seed = static_cast<std::uint64_t>(i) + 1;
    const FlatnessErrorEvaluation ev = evaluate_flatness_error(cloud, cert, nullptr, options);
    ASSERT_TRUE(ev.summary.valid);
    EXPECT_EQ(ev.summary.random_source, "ply_covariance");
    EXPECT_NEAR(ev.value_mm, 2.0 * kTrimmedZ * kNoiseSigmaMm,
                cert.certified->calibrated_mm + kRangeScatterMm);
    // The rule removed 0.3 % of the area's points, and the minimum zone of the rest is <= F.
    EXPECT_EQ(ev.flatness.points_removed,
              static_cast<std::size_t>(std::floor(0.003 * ev.points_in_area + 1e-9)));
    EXPECT_LE(ev.minimum_zone_mm, ev.value_mm);
    EXPECT_GT(ev.flatness.uncertainty.ls_peak_to_valley.noise_bias_mm, 0.0);
    values.push_back(ev.value_mm);
    sum_u += ev.u_random_mm;
  }
  const double s = test::sample_stddev(values);
  const double ratio = (sum_u / kRepeats) / s;
  EXPECT_GT(ratio, kMinRatio) << "u_MC " << sum_u / kRepeats << " s " << s;
  EXPECT_LT(ratio, kMaxRatio) << "u_MC " << sum_u / kRepeats << " s " << s;
}

// The budget and the verdict on a nearly noise-free flat (σ = 2 nm: an exactly convex cloud
// would make every point a hull vertex and the diagnostic minimum zone slow): F is the form's
// flatness over the aperture within the noise's range (kNoiseRangeMm = 10σ, above the ~9σ
// range of 1e4 normal draws; golden: the LS range of the same grid without noise, a little
// less than 0.125 µm since the grid does not reach the rim), u_random tiny, u of the artefact
// √(F_c² + u_c²)/√3, U = 2u; against an MPE above F + U: pass, inside F ± U: inconclusive.
TEST(FlatnessError, BudgetAndVerdictOnANearlyNoiseFreeFlat) {
  constexpr double kSigmaMm = 2e-6, kNoiseRangeMm = 10.0 * kSigmaMm;
  const ArtefactCertificate cert = flat_certificate();
  Rng rng(test::seed_from_test_name());
  const PointCloud cloud = synthetic_flat(0.04, 2.6, kSigmaMm, kSigmaMm, rng);
  Rng unused(0);
  const PointCloud exact = synthetic_flat(0.04, 2.6, 0.0, kSigmaMm, unused);
  std::vector<Eigen::Vector3d> disc;
  for (const Eigen::Vector3d& p : exact.xyz)
    if (p.head<2>().norm() <= 2.5) disc.push_back(p);
  const PlaneFit form = fit_plane(disc);
  const double form_mm = form.residual_max_mm - form.residual_min_mm;
  EXPECT_LT(form_mm, cert.certified->calibrated_mm);
  EXPECT_GT(form_mm, 0.125e-3 * std::pow((2.5 - 0.04) / 2.5, 2));

  FlatnessErrorOptions options;
  options.outlier_fraction = 0.0;
  options.mpe_mm = 1e-3;
  FlatnessErrorEvaluation ev = evaluate_flatness_error(cloud, cert, nullptr, options);
  EXPECT_NEAR(ev.value_mm, form_mm, kNoiseRangeMm);
  EXPECT_EQ(ev.flatness.points_removed, 0u);
  const double u_c = cert.certified->standard_uncertainty_mm();
  EXPECT_DOUBLE_EQ(ev.u_artefact_mm, std::sqrt((0.125e-3 * 0.125e-3 + u_c * u_c) / 3.0));
  EXPECT_LT(ev.u_random_mm, 0.1 * ev.u_artefact_mm);
  EXPECT_DOUBLE_EQ(ev.U_value_mm, 2.0 * std::hypot(ev.u_random_mm, ev.u_artefact_mm));
  ASSERT_TRUE(ev.decision.has_value());
  EXPECT_EQ(*ev.summary.verdict, Verdict::kPass);
  EXPECT_EQ(ev.decision->tolerance.lower, 0.0);
  // An MPE of 0.05 µm lies inside F ± U (F ≈ 0.12 µm, U ≈ 0.145 µm): inconclusive.
  options.mpe_mm = 0.05e-3;
  ev = evaluate_flatness_error(cloud, cert, nullptr, options);
  EXPECT_EQ(*ev.summary.verdict, Verdict::kInconclusive);
  const Json j = to_json(ev);
  EXPECT_EQ(j["result"]["quantity"], "flatness_measurement_error");
  EXPECT_EQ(j["summary"]["verdict"], "inconclusive");
  EXPECT_EQ(j["area"]["coverage"], 1.0);
}

TEST(FlatnessError, BadInputIsAnInputError) {
  Rng rng(test::seed_from_test_name());
  const ArtefactCertificate cert = flat_certificate();
  const PointCloud good = synthetic_flat(0.05, 2.6, kNoiseSigmaMm, kNoiseSigmaMm, rng);
  FlatnessErrorOptions options;
  options.monte_carlo_trials = 20;
  auto expect_error = [&](const PointCloud& cloud, const ArtefactCertificate& c,
                          const std::string& text) {
    try {
      (void)evaluate_flatness_error(cloud, c, nullptr, options);
      ADD_FAILURE() << "no error, expected " << text;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
    }
  };
  // A step master's certificate.
  const ArtefactCertificate step = read_artefact_certificate(
      (fs::path(TRACEMET_SOURCE_DIR) / "artefacts/certificates/sim_step_master_20_50_100_300um.json")
          .string());
  expect_error(good, step, "not an optical_flat");
  // Too few points: a 0.2 mm grid has ~490 points in the 5 mm disc.
  expect_error(synthetic_flat(0.2, 2.6, kNoiseSigmaMm, kNoiseSigmaMm, rng), cert,
               "fewer than 1000");
  // Half of the aperture without data (y > 0 removed, and the centroid moves with it).
  PointCloud half;
  for (std::size_t i = 0; i < good.size(); ++i)
    if (good.xyz[i].y() < 0.0 || good.xyz[i].x() < -1.5) {
      half.xyz.push_back(good.xyz[i]);
      half.covariance_mm2.push_back(good.covariance_mm2[i]);
    }
  expect_error(half, cert, "of the evaluated area");
  // No covariances and no calibration.
  PointCloud bare = good;
  bare.covariance_mm2.clear();
  expect_error(bare, cert, "no per-point covariance");
  // A non-finite vertex, named.
  PointCloud nan = good;
  nan.xyz[7].z() = std::nan("");
  expect_error(nan, cert, "vertex 7");
  // Options.
  options.monte_carlo_trials = 0;
  expect_error(good, cert, "monte_carlo_trials");
}

}  // namespace
}  // namespace tracemet
