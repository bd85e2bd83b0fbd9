// Sphere fit (geometry/sphere_fit.h) and the ball bar / sphere evaluation
// (evaluate/sphere_evaluation.h): synthetic caps with known truth and noise (the fit and its
// covariance), and the virtual scanner's default ball bar reconstructed with the true
// calibration (the sphere-spacing error against the simulator's exact centre distance, and the
// calibration term against a re-reconstruction with a perturbed calibration).
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <algorithm>
#include <filesystem>

#include "acquire/sim/sim_config.h"
#include "acquire/sim/virtual_scanner.h"
#include "core/random.h"
#include "evaluate/artefact_certificate.h"
#include "evaluate/sphere_evaluation.h"
#include "geometry/sphere_fit.h"
#include "io/scan_dir.h"
#include "test_util.h"
#include "triangulate/point_model.h"
#include "triangulate/point_test_util.h"
#include "triangulate/reconstruct.h"
#include "triangulate/sensor.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;

// A normalised error (estimate − truth) / σ_predicted over many draws must have a standard
// deviation of 1: with 300 draws its estimate scatters by 1/√600 ≈ 4 %, so [0.85, 1.15] is a
// ~3.7σ band.
constexpr int kDraws = 300;
constexpr double kNormalisedStdMin = 0.85, kNormalisedStdMax = 1.15;
// Finite-difference step of the gradient check, mm, and its tolerance (central differences of
// a smooth fit: O(h²) plus the fit's convergence, ~1e-8 relative).
constexpr double kFdStepMm = 1e-5;
constexpr double kFdTol = 1e-6;
// The fitted ball diameters of the simulated ball bar are biased by the stripe extraction on
// the curved surface (+0.32 and +0.21 µm measured, seed of SphereEvaluation.ball_bar, while
// U(D) from the fit and calibration is 0.08 µm; the 3 mm sphere +0.1 µm): the sensor's own
// size error, which the probing size error P_S shows and U(P_S) does not contain
// (sphere_evaluation.h). Bounded here at 1 µm (0.12 object pixel, the default plan's P_S MPE)
// so that a regression shows; the centre distance is not affected (both balls carry the same
// bias) and is asserted against its U.
constexpr double kDiameterBiasMaxMm = 1.0e-3;
// Linear prediction S·δθ against the re-evaluated change (first order; as in
// step_evaluation_test): 5 % plus 0.02 µm for the stripe positions' scatter between
// reconstructions.
constexpr double kPredictionRelTol = 0.05;
constexpr double kPredictionAbsTolMm = 0.02e-3;

// Points on the cap of half-angle `half_angle` around +z of a sphere, with normal noise along
// the radius.
std::vector<Eigen::Vector3d> cap(const Sphere& s, double half_angle, int n, double sigma_mm,
                                 Rng& rng) {
  std::vector<Eigen::Vector3d> pts;
  const double zmin = std::cos(half_angle);
  while (static_cast<int>(pts.size()) < n) {
    const Eigen::Vector3d d(rng.normal(), rng.normal(), rng.normal());
    const Eigen::Vector3d u = d.normalized();
    if (u.z() < zmin) continue;
    pts.push_back(s.centre + (s.radius + sigma_mm * rng.normal()) * u);
  }
  return pts;
}

double uniform(Rng& rng, double lo, double hi) { return lo + (hi - lo) * rng.uniform(); }

std::vector<std::size_t> all(std::size_t n) {
  std::vector<std::size_t> i(n);
  for (std::size_t k = 0; k < n; ++k) i[k] = k;
  return i;
}

TEST(SphereFit, RecoversTheSphereAndItsCovarianceOnNoisyCaps) {
  Rng rng(test::seed_from_test_name());
  const Sphere truth{Eigen::Vector3d(0.3, -0.2, 1.1), 1.0};
  constexpr double kSigmaMm = 0.5e-3;
  Eigen::Vector4d sum2 = Eigen::Vector4d::Zero();
  for (int d = 0; d < kDraws; ++d) {
    const std::vector<Eigen::Vector3d> pts = cap(truth, 60.0 * M_PI / 180.0, 1500, kSigmaMm, rng);
    const auto start = fit_sphere_algebraic(pts, all(pts.size()));
    ASSERT_TRUE(start);
    const SphereFit fit = fit_sphere(pts, all(pts.size()), *start);
    ASSERT_TRUE(fit.converged);
    const Eigen::Matrix4d cov = fit.type_a_covariance();
    Eigen::Vector4d err;
    err << fit.sphere.centre - truth.centre, fit.sphere.radius - truth.radius;
    for (int k = 0; k < 4; ++k) sum2[k] += err[k] * err[k] / cov(k, k);
    if (d == 0) {
      EXPECT_NEAR(std::sqrt(fit.residual_variance_mm2), kSigmaMm, 0.1 * kSigmaMm);
    }
  }
  for (int k = 0; k < 4; ++k) {
    const double s = std::sqrt(sum2[k] / kDraws);
    std::printf("parameter %d: std of the normalised error %.3f\n", k, s);
    EXPECT_GE(s, kNormalisedStdMin) << k;
    EXPECT_LE(s, kNormalisedStdMax) << k;
  }
}

TEST(SphereFit, ParameterGradientMatchesFiniteDifferences) {
  Rng rng(test::seed_from_test_name());
  const Sphere truth{Eigen::Vector3d(1.0, 2.0, 3.0), 1.5};
  // Noise-free points: with zero residuals the Gauss–Newton influence N⁻¹[n; 1]nᵀ is the exact
  // derivative (the residual-curvature term of the full Hessian vanishes).
  std::vector<Eigen::Vector3d> pts = cap(truth, 50.0 * M_PI / 180.0, 200, 0.0, rng);
  const SphereFit fit = fit_sphere(pts, all(pts.size()), truth);
  for (std::size_t k : {std::size_t{0}, std::size_t{57}, std::size_t{199}}) {
    const Eigen::Matrix<double, 4, 3> g = fit.parameter_gradient(pts, k);
    for (int axis = 0; axis < 3; ++axis) {
      std::vector<Eigen::Vector3d> plus = pts, minus = pts;
      plus[k][axis] += kFdStepMm;
      minus[k][axis] -= kFdStepMm;
      const SphereFit fp = fit_sphere(plus, all(pts.size()), fit.sphere);
      const SphereFit fm = fit_sphere(minus, all(pts.size()), fit.sphere);
      Eigen::Vector4d fd;
      fd << fp.sphere.centre - fm.sphere.centre, fp.sphere.radius - fm.sphere.radius;
      fd /= 2.0 * kFdStepMm;
      EXPECT_LT((fd - g.col(axis)).norm(), kFdTol)
          << "point " << k << " axis " << axis;
    }
  }
}

TEST(SphereFit, DegeneratePointsAreAnError) {
  std::vector<Eigen::Vector3d> plane;
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j) plane.emplace_back(0.1 * i, 0.1 * j, 0.0);
  EXPECT_FALSE(fit_sphere_algebraic(plane, all(plane.size())));
  EXPECT_THROW((void)fit_sphere(plane, all(plane.size()), Sphere{Eigen::Vector3d(0.5, 0.5, 1.0), 1.0}),
               NumericalError);
  EXPECT_THROW((void)fit_sphere(plane, {0, 1, 2}, Sphere{}), NumericalError);
}

TEST(SphereDetection, FindsTwoBallsAmongClutterAndNotAWrongRadius) {
  Rng rng(test::seed_from_test_name());
  const Sphere a{Eigen::Vector3d(0.0, 0.0, 0.0), 1.0}, b{Eigen::Vector3d(5.0, 1.0, 2.0), 1.0};
  std::vector<Eigen::Vector3d> pts = cap(a, 1.0, 3000, 0.5e-3, rng);
  const std::vector<Eigen::Vector3d> pb = cap(b, 1.0, 2000, 0.5e-3, rng);
  pts.insert(pts.end(), pb.begin(), pb.end());
  for (int i = 0; i < 2000; ++i)  // a plane under them and scattered outliers
    pts.emplace_back(uniform(rng, -2.0, 7.0), uniform(rng, -2.0, 3.0), -1.5);
  for (int i = 0; i < 100; ++i)
    pts.emplace_back(uniform(rng, -2.0, 7.0), uniform(rng, -2.0, 3.0), uniform(rng, -1.0, 3.0));
  SphereDetectionOptions o;
  o.nominal_radius_mm = 1.0;
  const std::vector<SphereFit> found = detect_spheres(pts, 2, o);
  ASSERT_EQ(found.size(), 2u);
  EXPECT_LT((found[0].sphere.centre - a.centre).norm(), 1e-4);  // the larger cap first
  EXPECT_LT((found[1].sphere.centre - b.centre).norm(), 1e-4);
  EXPECT_NEAR(found[0].indices.size(), 3000.0, 10.0);  // + the few outliers that lie on it
  EXPECT_NEAR(found[1].indices.size(), 2000.0, 10.0);
  for (std::size_t i : found[0].indices)
    EXPECT_FALSE(std::binary_search(found[1].indices.begin(), found[1].indices.end(), i));
  // A nominal radius 20 % off finds nothing (tolerance 10 %).
  o.nominal_radius_mm = 1.2;
  EXPECT_TRUE(detect_spheres(pts, 2, o).empty());
}

// The default ball bar, simulated once, reconstructed with the true calibration.
struct BallBarScan {
  fs::path dir;
  SheetOfLightSensor truth_sensor;
};
const BallBarScan& ball_bar_scan() {
  static const BallBarScan scan = [] {
    const fs::path dir = test::binary_dir() / "test-scratch" / "SphereEvaluation.ball_bar";
    fs::remove_all(dir);
    fs::create_directories(dir);
    (void)sim::simulate_scan(sim::preset_sim_config("default_ball_bar"),
                             seed_from_name("SphereEvaluation.ball_bar"), dir / "scan");
    return BallBarScan{dir, read_sensor_calibration((dir / "scan" / "truth.json").string())};
  }();
  return scan;
}
PointCloud reconstruct(const SheetOfLightSensor& sensor) {
  return reconstruct_scan(ScanDirectory(ball_bar_scan().dir / "scan"), sensor, ReconstructOptions{});
}
fs::path certificate_path() {
  return fs::path(TRACEMET_SOURCE_DIR) / "artefacts" / "certificates" / "sim_ball_bar_8p85mm.json";
}
SphereEvaluationOptions default_options() {
  SphereEvaluationOptions o;
  o.temperature_c = 20.0;  // the simulator's environment
  o.u_temperature_k = 0.1;
  return o;
}

void print(const SphereEvaluation& ev, const char* what) {
  for (const EvaluatedSphere& s : ev.spheres)
    std::printf("[%s] sphere %s: centre (%.5f %.5f %.5f) D %.5f mm (U %.3f um) points %zu RMS "
                "%.3f um range %.3f um\n",
                what, s.name.c_str(), s.centre_mm.x(), s.centre_mm.y(), s.centre_mm.z(),
                s.diameter_mm, s.U_diameter_mm * 1e3, s.points, s.residual_rms_mm * 1e3,
                s.residual_range_mm * 1e3);
  const EvaluatedSphereQuantity& q = ev.result;
  std::printf("[%s] L %.5f mm SD %+.3f um U %.3f um (random %.3f, type A %.3f, propagated %.3f, "
              "calibration %.3f) E_n %.2f\n",
              what, q.value_mm, q.error_mm * 1e3, q.U_error_mm * 1e3, q.u_random_mm * 1e3,
              q.u_random_type_a_mm * 1e3, q.u_random_propagated_mm * 1e3,
              q.u_calibration_mm * 1e3, q.en);
}

TEST(SphereEvaluation, CertificateIsTheSimulatedBallBar) {
  const ArtefactCertificate cert = read_artefact_certificate(certificate_path().string());
  const sim::SimConfig config = sim::preset_sim_config("default_ball_bar");
  ASSERT_EQ(cert.type, ArtefactType::kBallBar);
  EXPECT_EQ(cert.id, config.artefact.id);
  EXPECT_DOUBLE_EQ(cert.certified->calibrated_mm, config.artefact.ball_bar.centre_distance_mm());
  EXPECT_DOUBLE_EQ(cert.ball_diameter_mm, 2.0 * config.artefact.ball_bar.radius_mm);
}

TEST(SphereEvaluation, SimulatedBallBarAgreesWithTheCertificate) {
  const ArtefactCertificate cert = read_artefact_certificate(certificate_path().string());
  const SheetOfLightSensor& sensor = ball_bar_scan().truth_sensor;
  const SphereEvaluation ev = evaluate_spheres(reconstruct(sensor), cert, &sensor, default_options());
  print(ev, "truth");
  ASSERT_EQ(ev.spheres.size(), 2u);
  EXPECT_TRUE(ev.summary.valid);
  EXPECT_EQ(ev.summary.random_source, "ply_covariance");
  const sim::BallBarParams truth = sim::preset_sim_config("default_ball_bar").artefact.ball_bar;
  // The balls in the scan frame are the artefact's through the unknown artefact pose, so the
  // frame-free quantities are compared: the distance (the certified value) and the diameters.
  // E_n <= 1: the error lies within the uncertainty of the comparison (ISO 13528).
  EXPECT_LE(ev.result.en, 1.0);
  EXPECT_LE(std::abs(ev.result.error_mm), ev.result.U_error_mm);
  for (const EvaluatedSphere& s : ev.spheres) {
    EXPECT_LT(std::abs(s.diameter_mm - 2.0 * truth.radius_mm), kDiameterBiasMaxMm) << s.name;
    EXPECT_GT(s.points, 1000u) << s.name;
  }
  // A is the ball first along the scan.
  EXPECT_LT(ev.spheres[0].centre_mm.x(), ev.spheres[1].centre_mm.x());
  ASSERT_TRUE(ev.summary.stripe_mismatch_px >= 0.0);
}

TEST(SphereEvaluation, CalibrationTermPredictsThePerturbedReconstruction) {
  const ArtefactCertificate cert = read_artefact_certificate(certificate_path().string());
  SheetOfLightSensor sensor = ball_bar_scan().truth_sensor;
  Rng rng(seed_from_name("SphereEvaluation.calibration_covariance"));
  sensor.covariance = test::test_sensor_covariance(sensor, rng);
  sensor.id += "+test-covariance";
  const SphereEvaluation ev = evaluate_spheres(reconstruct(sensor), cert, &sensor, default_options());
  print(ev, "with covariance");
  ASSERT_TRUE(ev.summary.calibration_term);
  EXPECT_GT(ev.result.u_calibration_mm, 0.0);
  // δθ = 3·V·sᵀ/√(s·V·sᵀ), s = ∂L/∂θ (then ΔL = 3·u_cal): reconstruct with it, re-evaluate.
  const auto& names = ev.gum.input_names;
  const std::vector<std::string> params = sensor_parameter_names(sensor.camera.model);
  Eigen::RowVectorXd s(params.size());
  for (std::size_t t = 0; t < params.size(); ++t) {
    const auto col = std::find(names.begin(), names.end(), params[t]) - names.begin();
    ASSERT_LT(col, static_cast<long>(names.size())) << params[t];
    s(t) = ev.gum.jacobian(0, col);
  }
  const Eigen::VectorXd delta =
      3.0 * sensor.covariance * s.transpose() / std::sqrt((s * sensor.covariance * s.transpose())(0, 0));
  const SheetOfLightSensor perturbed = test::perturbed_sensor(sensor, delta);
  const SphereEvaluation ev2 =
      evaluate_spheres(reconstruct(perturbed), cert, &perturbed, default_options());
  const double predicted = s.dot(delta);
  const double actual = ev2.result.value_mm - ev.result.value_mm;
  std::printf("[perturbed] L change %+.4f um, predicted %+.4f um, 3u_cal %.4f um\n", actual * 1e3,
              predicted * 1e3, 3 * ev.result.u_calibration_mm * 1e3);
  EXPECT_NEAR(actual, predicted, kPredictionRelTol * std::abs(predicted) + kPredictionAbsTolMm);
}

TEST(SphereEvaluation, WrongArtefactOrMissingBallIsAnError) {
  const SheetOfLightSensor& sensor = ball_bar_scan().truth_sensor;
  const PointCloud cloud = reconstruct(sensor);
  const ArtefactCertificate step = read_artefact_certificate(
      (fs::path(TRACEMET_SOURCE_DIR) / "artefacts/certificates/sim_step_master_20_50_100_300um.json")
          .string());
  EXPECT_NE(test::input_error_message([&] { (void)evaluate_spheres(cloud, step, &sensor); })
                .find("not a ball_bar or sphere"),
            std::string::npos);
  // Only the points of the first ball along x: one of two spheres found.
  ArtefactCertificate cert = read_artefact_certificate(certificate_path().string());
  PointCloud half;
  const double mid_x = 0.5 * (cloud.xyz.front().x() + cloud.xyz.back().x());
  for (const auto& p : cloud.xyz)
    if ((p.x() - mid_x) * (cloud.xyz.front().x() - mid_x) > 0) half.xyz.push_back(p);
  const std::string msg = test::input_error_message([&] { (void)evaluate_spheres(half, cert, nullptr); });
  EXPECT_NE(msg.find("found 1 of the 2 spheres"), std::string::npos) << msg;
  // A ball diameter 30 % off: no sphere within the 10 % radius tolerance.
  cert.ball_diameter_mm = 2.6;
  EXPECT_NE(test::input_error_message([&] { (void)evaluate_spheres(cloud, cert, nullptr); })
                .find("found 0 of the 2 spheres"),
            std::string::npos);
}

fs::path sphere_certificate_path() {
  return fs::path(TRACEMET_SOURCE_DIR) / "artefacts" / "certificates" / "sim_sphere_3mm.json";
}

TEST(SphereEvaluation, CertificateIsTheSimulatedSphere) {
  const ArtefactCertificate cert = read_artefact_certificate(sphere_certificate_path().string());
  const sim::SimConfig config = sim::preset_sim_config("default_sphere");
  ASSERT_EQ(cert.type, ArtefactType::kSphere);
  ASSERT_EQ(config.artefact.type, sim::ArtefactType::kSphere);
  EXPECT_EQ(cert.id, config.artefact.id);
  EXPECT_DOUBLE_EQ(cert.certified->calibrated_mm, 2.0 * config.artefact.sphere.radius_mm);
  EXPECT_EQ(config.artefact.sphere.plate_half_size_mm, 0.0);  // nothing but the sphere
  ASSERT_TRUE(cert.form.has_value());
  EXPECT_EQ(cert.form->calibrated_mm, 0.0);  // the simulator's sphere is exact
  // The form survives the certificate's JSON round trip.
  const ArtefactCertificate back = artefact_certificate_from_json(to_json(cert), "round trip");
  ASSERT_TRUE(back.form.has_value());
  EXPECT_EQ(back.form->expanded_uncertainty_mm, cert.form->expanded_uncertainty_mm);
}

// A synthetic sphere cap without per-point covariances and without a calibration: P_S is
// evaluated (Type A random term), P_F has no Monte Carlo, so it is not valid and its verdict
// (and the summary's, the worse of the two) is inconclusive, never a pass; a certificate without
// a form gives no P_F at all and says so; points beyond the inlier distance but near the sphere
// (a stem, or a form error larger than the inlier distance) are counted and warned about once
// they exceed the 0.3 % the rule may remove.
TEST(SphereEvaluation, SphereWithoutCovarianceOrFormIsNeverAPassingFormError) {
  const Sphere truth{Eigen::Vector3d(0.0, 0.0, 1.0), 1.5};
  Rng rng(test::seed_from_test_name());
  PointCloud cloud;
  cloud.xyz = cap(truth, 1.2, 4000, 0.3e-3, rng);
  ArtefactCertificate cert = read_artefact_certificate(sphere_certificate_path().string());
  SphereEvaluationOptions options;
  options.mpe_mm = 1e-3;
  options.form_mpe_mm = 10e-3;
  const SphereEvaluation ev = evaluate_spheres(cloud, cert, nullptr, options);
  EXPECT_TRUE(ev.summary.valid);
  EXPECT_EQ(ev.summary.random_source, "none");
  EXPECT_EQ(ev.result.decision->verdict, Verdict::kPass);
  ASSERT_TRUE(ev.probing_form.has_value());
  EXPECT_FALSE(ev.probing_form->evaluated);
  EXPECT_FALSE(ev.probing_form->valid);
  EXPECT_EQ(ev.probing_form->decision->verdict, Verdict::kInconclusive);
  EXPECT_EQ(ev.summary.verdict, Verdict::kInconclusive);
  EXPECT_EQ(ev.summary.near_shell_points, 0u);

  // 40 points (1 %) 50 µm outside the sphere: beyond the 20 µm inlier distance, within 5 times it.
  PointCloud stem = cloud;
  for (int i = 0; i < 40; ++i)
    stem.xyz.push_back(truth.centre +
                       (truth.radius + 0.05) * Eigen::Vector3d(std::cos(0.1 * i), std::sin(0.1 * i), 0.4).normalized());
  cert.form.reset();
  const SphereEvaluation no_form = evaluate_spheres(stem, cert, nullptr, options);
  EXPECT_FALSE(no_form.probing_form.has_value());
  EXPECT_EQ(no_form.summary.near_shell_points, 40u);
  auto warned = [&](const std::string& text) {
    for (const std::string& w : no_form.summary.warnings)
      if (w.find(text) != std::string::npos) return true;
    return false;
  };
  EXPECT_TRUE(warned("states no form deviation")) << no_form.summary.warnings.size();
  EXPECT_TRUE(warned("40 points lie beyond the inlier distance"));
  // Still trimmed the VDI/VDE 2634-2 way for P_S: ⌊0.3 %⌋ of the 4000 sphere points removed.
  EXPECT_EQ(no_form.spheres[0].points, 4000u - 12u);
  EXPECT_EQ(no_form.summary.verdict, Verdict::kPass);  // P_S alone
}

// The sphere's points are a subset of the cloud: the same sphere with 2000 other points before
// it in the cloud (a plane 3 mm below) must give the same P_S, u and P_F as the sphere alone, and
// name the same removed points shifted by 2000 (the trimmed fit's indices are mapped back to the
// cloud; without the mapping the propagated u and the removed points would be the plane's).
TEST(SphereEvaluation, SphereAmongOtherPointsGivesTheSameProbingErrors) {
  constexpr double kSigmaMm = 0.3e-3, kSameTolMm = 1e-9;
  constexpr std::size_t kOther = 2000;
  const Sphere truth{Eigen::Vector3d(0.0, 0.0, 1.0), 1.5};
  Rng rng(test::seed_from_test_name());
  const auto sphere_points = cap(truth, 1.2, 3000, kSigmaMm, rng);
  const auto cov = pack_covariance(kSigmaMm * kSigmaMm * Eigen::Matrix3d::Identity());
  PointCloud alone, among;
  for (std::size_t i = 0; i < kOther; ++i)
    among.xyz.push_back(Eigen::Vector3d(uniform(rng, -3, 3), uniform(rng, -3, 3), -2.0));
  for (const auto& p : sphere_points) {
    alone.xyz.push_back(p);
    among.xyz.push_back(p);
  }
  alone.covariance_mm2.assign(alone.xyz.size(), cov);
  among.covariance_mm2.assign(among.xyz.size(), cov);
  const ArtefactCertificate cert = read_artefact_certificate(sphere_certificate_path().string());
  SphereEvaluationOptions options;
  options.probing_form.monte_carlo_trials = 40;
  const SphereEvaluation a = evaluate_spheres(alone, cert, nullptr, options);
  const SphereEvaluation b = evaluate_spheres(among, cert, nullptr, options);
  ASSERT_TRUE(a.probing_form && b.probing_form);
  ASSERT_TRUE(a.probing_form->valid && b.probing_form->valid);
  EXPECT_EQ(a.summary.random_source, "ply_covariance");
  EXPECT_NEAR(b.result.value_mm, a.result.value_mm, kSameTolMm);
  EXPECT_NEAR(b.result.u_random_propagated_mm, a.result.u_random_propagated_mm, kSameTolMm);
  EXPECT_NEAR(b.result.u_random_type_a_mm, a.result.u_random_type_a_mm, kSameTolMm);
  EXPECT_NEAR(b.probing_form->value_mm, a.probing_form->value_mm, kSameTolMm);
  EXPECT_NEAR(b.probing_form->u_random_mm, a.probing_form->u_random_mm, kSameTolMm);
  ASSERT_EQ(b.probing_form->removed.size(), a.probing_form->removed.size());
  for (std::size_t k = 0; k < a.probing_form->removed.size(); ++k)
    EXPECT_EQ(b.probing_form->removed[k], a.probing_form->removed[k] + kOther);
  EXPECT_EQ(b.summary.unused_points, kOther + a.summary.unused_points);
}

// P_F's calibration term (a Monte Carlo of the calibration alone, first order per point, exact
// in the removal and the range) against the spread of P_F over kCalibrationDraws
// re-reconstructions of the same simulated frames with calibrations drawn from the covariance
// (θ = θ̂ + L·z): the same noise in every one, so only the calibration varies. With 10 draws the
// spread scatters by ~24 %, so the band is [0.5, 2]. A first-order propagation through the two
// points that bound the range predicted a 3σ change of +0.38 µm where the reconstruction moved
// P_F by +0.03 µm: the range's extremes are removed or replaced as the points move. Without a
// covariance the term is 0.
TEST(SphereEvaluation, ProbingFormCalibrationTermAgainstRedrawnCalibrations) {
  constexpr int kCalibrationDraws = 10;
  constexpr double kMinRatio = 0.5, kMaxRatio = 2.0;
  const ArtefactCertificate cert = read_artefact_certificate(sphere_certificate_path().string());
  const fs::path dir = test::binary_dir() / "test-scratch" / "SphereEvaluation.sphere_calibration";
  fs::remove_all(dir);
  fs::create_directories(dir);
  (void)sim::simulate_scan(sim::preset_sim_config("default_sphere"),
                           seed_from_name("SphereEvaluation.sphere_calibration"), dir / "scan");
  SheetOfLightSensor sensor = read_sensor_calibration((dir / "scan" / "truth.json").string());
  auto evaluate = [&](const SheetOfLightSensor& s, int trials) {
    SphereEvaluationOptions o = default_options();
    o.probing_form.monte_carlo_trials = trials;
    return evaluate_spheres(reconstruct_scan(ScanDirectory(dir / "scan"), s, ReconstructOptions{}),
                            cert, &s, o);
  };
  const SphereEvaluation plain = evaluate(sensor, 20);
  EXPECT_FALSE(plain.probing_form->calibration_evaluated);
  EXPECT_EQ(plain.probing_form->u_calibration_mm, 0.0);
  Rng rng(seed_from_name("SphereEvaluation.sphere_calibration_covariance"));
  sensor.covariance = test::test_sensor_covariance(sensor, rng);
  sensor.id += "+test-covariance";
  const SphereEvaluation ev = evaluate(sensor, 100);
  const ProbingFormResult& pf = *ev.probing_form;
  ASSERT_TRUE(pf.valid) << pf.status;
  ASSERT_TRUE(pf.calibration_evaluated);
  EXPECT_NEAR(pf.U_value_mm,
              2.0 * std::sqrt(pf.u_random_mm * pf.u_random_mm + pf.u_artefact_mm * pf.u_artefact_mm +
                              pf.u_calibration_mm * pf.u_calibration_mm),
              1e-15);
  const Eigen::MatrixXd l = Eigen::LLT<Eigen::MatrixXd>(sensor.covariance).matrixL();
  std::vector<double> values;
  for (int k = 0; k < kCalibrationDraws; ++k) {
    Eigen::VectorXd z(l.cols());
    for (Eigen::Index i = 0; i < z.size(); ++i) z[i] = rng.normal();
    const SheetOfLightSensor drawn = test::perturbed_sensor(sensor, l * z);
    values.push_back(evaluate(drawn, 20).probing_form->value_mm);
  }
  const double spread = test::sample_stddev(values);
  std::printf("[sphere calibration] P_F %.4f um: u_cal %.4f um (Monte Carlo), spread over %d "
              "redrawn calibrations %.4f um; u_random %.4f um\n",
              pf.value_mm * 1e3, pf.u_calibration_mm * 1e3, kCalibrationDraws, spread * 1e3,
              pf.u_random_mm * 1e3);
  EXPECT_GT(pf.u_calibration_mm / spread, kMinRatio);
  EXPECT_LT(pf.u_calibration_mm / spread, kMaxRatio);
  fs::remove_all(dir);
}

// The simulated 3 mm sphere (preset default_sphere) over kSphereRepeats seeds, reconstructed
// with the true calibration: every evaluation valid, the VDI/VDE 2634-2 trimming applied (⌊0.3 %⌋
// removed from the fit of P_S and P_F), P_S within kDiameterBiasMaxMm, P_F evaluated with its
// Monte Carlo. The repeats check the uncertainties' random parts against their scatter: the
// standard deviation s_D of the diameters against the mean random u(D), and s_F of P_F against
// the mean Monte Carlo u(P_F) (≈ √2·s_F, probing_form.h). With 10 repeats s scatters by ~24 %
// (1/√(2·9)), so these bands (about 3 of those around the expected ratio, 1 for D and √2 for
// P_F) catch a u missing the scatter's main term or off by a large factor only; the synthetic
// ProbingForm test checks u(P_F) to 25 % over 100 repeats. Measured: 1.00 and 1.22.
TEST(SphereEvaluation, SimulatedSphereProbingErrorsAndTheirRandomUncertainty) {
  constexpr int kSphereRepeats = 10;
  constexpr double kMinDiameterRatio = 0.5, kMaxDiameterRatio = 2.0;
  constexpr double kMinFormRatio = 1.41 / 2.0, kMaxFormRatio = 1.41 * 2.0;
  const ArtefactCertificate cert = read_artefact_certificate(sphere_certificate_path().string());
  const fs::path dir = test::binary_dir() / "test-scratch" / "SphereEvaluation.sphere";
  SphereEvaluationOptions options = default_options();
  options.mpe_mm = 1e-3;
  options.form_mpe_mm = 10e-3;
  options.probing_form.monte_carlo_trials = 50;
  std::vector<double> d, f;
  double sum_u_d = 0.0, sum_u_f = 0.0;
  for (int i = 0; i < kSphereRepeats; ++i) {
    fs::remove_all(dir);
    fs::create_directories(dir);
    (void)sim::simulate_scan(sim::preset_sim_config("default_sphere"),
                             seed_from_name("SphereEvaluation.sphere") + i, dir / "scan");
    const SheetOfLightSensor sensor = read_sensor_calibration((dir / "scan" / "truth.json").string());
    const PointCloud cloud =
        reconstruct_scan(ScanDirectory(dir / "scan"), sensor, ReconstructOptions{});
    options.probing_form.seed = static_cast<std::uint64_t>(i) + 1;
    const SphereEvaluation ev = evaluate_spheres(cloud, cert, &sensor, options);
    ASSERT_TRUE(ev.summary.valid);
    ASSERT_EQ(ev.spheres.size(), 1u);
    ASSERT_TRUE(ev.probing_form.has_value());
    const ProbingFormResult& pf = *ev.probing_form;
    ASSERT_TRUE(pf.valid) << pf.status;
    EXPECT_EQ(pf.points_removed,
              static_cast<std::size_t>(std::floor(0.003 * static_cast<double>(pf.points_given))));
    EXPECT_EQ(ev.spheres[0].points, pf.points_used);
    EXPECT_EQ(ev.summary.near_shell_points, 0u);
    EXPECT_LT(std::abs(ev.result.error_mm), kDiameterBiasMaxMm);
    EXPECT_EQ(ev.result.error_name, "probing_size_error");
    // Both verdicts pass on the nominal sensor, so the summary's does.
    EXPECT_EQ(ev.result.decision->verdict, Verdict::kPass);
    EXPECT_EQ(pf.decision->verdict, Verdict::kPass);
    EXPECT_EQ(ev.summary.verdict, Verdict::kPass);
    std::printf("[sphere %d] D %.5f mm P_S %+.3f um (u random %.3f, U %.3f) P_F %.3f um (u MC %.3f, "
                "noise bias %+.3f) points %zu\n",
                i, ev.result.value_mm, ev.result.error_mm * 1e3, ev.result.u_random_mm * 1e3,
                ev.result.U_error_mm * 1e3, pf.value_mm * 1e3, pf.u_random_mm * 1e3,
                pf.monte_carlo.noise_bias_mm * 1e3, pf.points_given);
    d.push_back(ev.result.value_mm);
    f.push_back(pf.value_mm);
    sum_u_d += ev.result.u_random_mm;
    sum_u_f += pf.u_random_mm;
  }
  const double ratio_d = sum_u_d / kSphereRepeats / test::sample_stddev(d);
  const double ratio_f = sum_u_f / kSphereRepeats / test::sample_stddev(f);
  std::printf("u(D)/s_D %.2f (s_D %.4f um), u(P_F)/s_F %.2f (s_F %.4f um)\n", ratio_d,
              test::sample_stddev(d) * 1e3, ratio_f, test::sample_stddev(f) * 1e3);
  EXPECT_GT(ratio_d, kMinDiameterRatio);
  EXPECT_LT(ratio_d, kMaxDiameterRatio);
  EXPECT_GT(ratio_f, kMinFormRatio);
  EXPECT_LT(ratio_f, kMaxFormRatio);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace tracemet
