// Per-point covariance of reconstructed scans (lib/triangulate/point_uncertainty.h, point_model.h).
//
// Golden values: (1) the GUM engine (lib/uncertainty: ceres::Jet autodiff of an independent
// forward camera model, Newton undistortion and ray-plane intersection) for the direct analytic
// Jacobian used in reconstruction; (2) Monte Carlo (JCGM 101) for the first-order GUM result,
// with seed 000 Table 1 values; (3) Monte Carlo with exactly unit vectors drawn on the sphere
// for the rank-2 covariances of n_p and n_d.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "point_test_util.h"
#include "test_util.h"
#include "triangulate/point_model.h"
#include "triangulate/point_uncertainty.h"
#include "uncertainty/gum.h"
#include "uncertainty/monte_carlo.h"

namespace tracemet {
namespace {

using ::testing::HasSubstr;

// Engine vs direct: both are exact derivatives (AD / analytic), evaluated at points whose
// Newton undistortion stopped at 1e-10 px; differences are rounding, ~1e-12 relative. 1e-8
// relative to √(V_ii·V_jj) leaves room for the 3x3 inversion's conditioning (~1e2).
constexpr double kEngineDirectRelTol = 1e-8;
// The same points from the engine's own forward model and from camera.h's back-projection.
constexpr double kPointTolMm = 1e-9;
// Issue 4 acceptance: GUM and Monte Carlo covariances of the seed 000 eq 18 model within 5 %.
constexpr double kGumMcRelTol = 0.05;

double max_relative_difference(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  double worst = 0;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) {
      const double scale = std::sqrt(std::max(a(i, i) * a(k, k), 1e-300));
      worst = std::max(worst, std::abs(a(i, k) - b(i, k)) / scale);
    }
  return worst;
}

std::vector<Eigen::Vector2d> test_pixels(const SheetOfLightSensor& sensor, Rng& rng) {
  std::vector<Eigen::Vector2d> px;
  if (sensor.camera.is_telecentric()) {
    // The default simulator ROI (716..1740 x 949..1109) and beyond, to the sensor's corners.
    px = {{716, 949}, {1740, 1109}, {1227.5, 1028.5}, {10, 10}, {2440, 2040}};
  } else {
    px = {{20, 20}, {2430, 30}, {1230, 1027}, {40, 2030}, {2400, 2000}};
  }
  for (int k = 0; k < 5; ++k)
    px.emplace_back(100 + 2200 * rng.uniform(), 100 + 1800 * rng.uniform());
  return px;
}

class PerModel : public ::testing::TestWithParam<CameraModel> {};

TEST_P(PerModel, EngineModelGivesTheTriangulatedPoint) {
  SheetOfLightSensor sensor = test::test_sensor(GetParam());
  Rng rng(test::seed_from_test_name());
  const uncertainty::Model model = point_model(sensor.camera.model);
  const Eigen::VectorXd theta = sensor_parameter_vector(sensor);
  for (const Eigen::Vector2d& uv : test_pixels(sensor, rng)) {
    const double d = -3.0 + 6.0 * rng.uniform();
    const auto j = point_jacobian(sensor, uv, d, {}, false);
    ASSERT_TRUE(j) << uv.transpose();
    Eigen::VectorXd x(3 + theta.size());
    x << uv, d, theta;
    const Eigen::VectorXd p = model.evaluate(x);
    EXPECT_LT((p - j->p_in_scan).norm(), kPointTolMm) << to_string(GetParam()) << " " << uv.transpose();
  }
}

TEST_P(PerModel, DirectCovarianceEqualsTheEngine) {
  SheetOfLightSensor sensor = test::test_sensor(GetParam());
  Rng rng(test::seed_from_test_name());
  sensor.covariance = test::test_sensor_covariance(sensor, rng);
  const uncertainty::Model model = point_model(sensor.camera.model);
  PointUncertaintyOptions options;
  options.stage_position_u_mm = 0.5e-3;
  double worst = 0;
  for (const Eigen::Vector2d& uv : test_pixels(sensor, rng)) {
    PointObservation o;
    o.uv_px = uv;
    o.stage_position_mm = -3.0 + 6.0 * rng.uniform();
    // A general stripe covariance (Steger-like: along a tilted normal), not only diag(0, σ²).
    o.uv_covariance_px2 << 0.01, 0.004, 0.004, 0.04;
    const auto direct = point_covariance(sensor, o, options);
    ASSERT_TRUE(direct);
    EXPECT_TRUE(direct->calibration_known);
    const uncertainty::GumResult gum = uncertainty::propagate(model, point_inputs(sensor, o, options));
    const Eigen::Matrix3d engine_total = gum.output_covariance;
    const double diff = max_relative_difference(engine_total, direct->total());
    worst = std::max(worst, diff);
    EXPECT_LT(diff, kEngineDirectRelTol) << to_string(GetParam()) << " at " << uv.transpose();

    // Each term alone: calibration off gives stripe + stage; the random part the reconstruction
    // stores is the same.
    PointUncertaintyOptions random_only = options;
    random_only.calibration = false;
    const uncertainty::GumResult gum_random =
        uncertainty::propagate(model, point_inputs(sensor, o, random_only));
    EXPECT_LT(max_relative_difference(gum_random.output_covariance, direct->random()),
              kEngineDirectRelTol);
    EXPECT_LT(max_relative_difference(engine_total - gum_random.output_covariance,
                                      direct->calibration),
              kEngineDirectRelTol);

    // The hot path (σ along v only) against the general one.
    const auto p_cam = triangulate_pixel(sensor, uv);
    ASSERT_TRUE(p_cam);
    Eigen::Matrix3d hot;
    ASSERT_TRUE(random_point_covariance_at(sensor, *p_cam, 0.2, options.stage_position_u_mm, &hot));
    const PointObservation column = PointObservation::from_stripe(uv, o.stage_position_mm, 0.2);
    const auto general = point_covariance(sensor, column, random_only);
    ASSERT_TRUE(general);
    EXPECT_LT(max_relative_difference(hot, general->random()), kEngineDirectRelTol);
  }
  std::printf("[%s] engine vs direct: largest relative covariance difference %.2e\n",
              to_string(GetParam()).c_str(), worst);
}

TEST_P(PerModel, PairDirectEqualsTheEngine) {
  SheetOfLightSensor sensor = test::test_sensor(GetParam());
  Rng rng(test::seed_from_test_name());
  sensor.covariance = test::test_sensor_covariance(sensor, rng);
  const uncertainty::Model model = point_pair_model(sensor.camera.model);
  PointUncertaintyOptions options;
  options.stage_position_u_mm = 1e-3;
  const auto px = test_pixels(sensor, rng);
  for (bool same_frame : {false, true}) {
    const PointObservation a = PointObservation::from_stripe(px[0], 1.0, 0.1, 3);
    const PointObservation b =
        PointObservation::from_stripe(px[1], same_frame ? 1.0 : 4.0, 0.2, same_frame ? 3 : 7);
    const PointPairUncertainty direct = point_pair_uncertainty(sensor, a, b, options);
    const uncertainty::GumResult gum =
        uncertainty::propagate(model, point_pair_inputs(sensor, a, b, options));
    const Eigen::Matrix3d engine = gum.output_covariance.topLeftCorner<3, 3>();
    EXPECT_LT(max_relative_difference(engine, direct.covariance()), kEngineDirectRelTol)
        << "same frame " << same_frame;
    EXPECT_NEAR(gum.output_estimates[3], direct.distance_mm, kPointTolMm);
    EXPECT_NEAR(gum.budgets[3].standard_uncertainty, direct.u_distance_mm(),
                kEngineDirectRelTol * direct.u_distance_mm());
    // Same frame: d₁ − d₂ is exact, the stage term cancels in the difference.
    if (same_frame) {
      PointUncertaintyOptions no_stage = options;
      no_stage.stage_position_u_mm = 0;
      EXPECT_LT(max_relative_difference(
                    point_pair_uncertainty(sensor, a, b, no_stage).covariance(), direct.covariance()),
                kEngineDirectRelTol);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(AllCameraModels, PerModel,
                         ::testing::Values(CameraModel::kTelecentric, CameraModel::kPinhole,
                                           CameraModel::kScheimpflug),
                         [](const auto& info) { return to_string(info.param); });

// Seed 000 §5.1: the eq 18 model with the Table 1 calibration. m = M/δu with δu = 3.45 µm,
// u(m) = u(M)/δu; (u0, v0) the image centre, exact (eq 18 has no term for them); the laser
// plane through the origin (eq 15); u(d) = 0.017 µm ("decided by the equipment design
// resolution", 0.033 µm); u(u, v) = (0, 0.01) px. The unit-vector covariances are rank 2:
// Table 1's σ of the first two components, independent, the third derived from n·δn = 0
// (test::unit_vector_covariance); the test checks the derived σ₃ against Table 1's.
SheetOfLightSensor seed000_sensor() {
  SheetOfLightSensor s;
  s.id = "seed000-table1";
  s.camera = make_telecentric_camera(2456, 2058, 0.426920 / 0.00345, 1227.5, 1028.5);
  s.laser_plane_in_cam.normal = Eigen::Vector3d(-0.00982, -0.86241, 0.50612).normalized();
  s.laser_plane_in_cam.d = 0.0;
  s.stage_direction_in_cam = Eigen::Vector3d(-0.02641, -0.86659, 0.49832).normalized();
  const int n_cam = 7;
  s.covariance = Eigen::MatrixXd::Zero(n_cam + 7, n_cam + 7);
  const double u_m = 0.000002 / 0.00345;
  s.covariance(0, 0) = u_m * u_m;
  s.covariance.block<3, 3>(n_cam, n_cam) =
      test::unit_vector_covariance(s.laser_plane_in_cam.normal, 0.00002, 0.00035);
  s.covariance.block<3, 3>(n_cam + 4, n_cam + 4) =
      test::unit_vector_covariance(s.stage_direction_in_cam, 0.00005, 0.00005);
  return s;
}

constexpr double kSeed000StageUMm = 0.017e-3;
constexpr double kSeed000SigmaVPx = 0.01;

TEST(PointUncertaintySeed000, GumAgreesWithMonteCarloForEq18AndEq19) {
  const SheetOfLightSensor sensor = seed000_sensor();
  // Table 1's three σ's per unit vector are not exactly those of a unit vector (for n_p,
  // n·δn = 0 with σ₁, σ₂ as given needs σ₃ = 0.000596, the table says 0.00059): the derived σ₃
  // must agree with the table to within this relative difference (measured: 1.1 % and 3.3 %).
  constexpr double kTable1Sigma3RelTol = 0.05;
  EXPECT_NEAR(std::sqrt(sensor.covariance(9, 9)) / 0.00059, 1.0, kTable1Sigma3RelTol);
  EXPECT_NEAR(std::sqrt(sensor.covariance(13, 13)) / 0.00009, 1.0, kTable1Sigma3RelTol);
  std::printf("[seed000 Table 1] derived sigma(n_p3) %.6f (table 0.00059), sigma(n_d3) %.6f "
              "(table 0.00009)\n",
              std::sqrt(sensor.covariance(9, 9)), std::sqrt(sensor.covariance(13, 13)));
  PointUncertaintyOptions options;
  options.stage_position_u_mm = kSeed000StageUMm;
  // Corners of seed 000's 20 x 40 x 1 mm region (Width = stage direction, 40 mm): pixel offsets
  // of ±10 mm at m = 123.7 px/mm and stage readings 0 and 40 mm.
  const double m = sensor.camera.params[0];
  const PointObservation a =
      PointObservation::from_stripe({1227.5 - 10 * m, 1028.5 - 40}, 0.0, kSeed000SigmaVPx, 0);
  const PointObservation b =
      PointObservation::from_stripe({1227.5 + 10 * m, 1028.5 + 60}, 40.0, kSeed000SigmaVPx, 4000);

  uncertainty::MonteCarloOptions mc;
  mc.seed = test::seed_from_test_name();
  mc.adaptive = false;
  // 2·10⁵ trials: the relative standard error of a sample variance is √(2/M) = 0.3 %, of a
  // correlation coefficient ≤ 1/√M = 0.2 %, far inside the 5 % acceptance.
  mc.trials = 200000;
  mc.shortest_interval = false;

  for (const PointObservation* o : {&a, &b}) {
    const uncertainty::Model model = point_model(CameraModel::kTelecentric);
    const uncertainty::InputSet inputs = point_inputs(sensor, *o, options);
    const uncertainty::GumResult gum = uncertainty::propagate(model, inputs);
    const uncertainty::MonteCarloResult res = uncertainty::run_monte_carlo(model, inputs, mc);
    const double diff = max_relative_difference(gum.output_covariance, res.output_covariance);
    std::printf("[seed000 eq 18] d = %.0f mm: u(x, y, z) GUM %.4f %.4f %.4f um, MC %.4f %.4f "
                "%.4f um; largest relative covariance difference %.4f\n",
                o->stage_position_mm, 1e3 * std::sqrt(gum.output_covariance(0, 0)),
                1e3 * std::sqrt(gum.output_covariance(1, 1)),
                1e3 * std::sqrt(gum.output_covariance(2, 2)),
                1e3 * std::sqrt(res.output_covariance(0, 0)),
                1e3 * std::sqrt(res.output_covariance(1, 1)),
                1e3 * std::sqrt(res.output_covariance(2, 2)), diff);
    EXPECT_LT(diff, kGumMcRelTol);
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(res.output_covariance(k, k) / gum.output_covariance(k, k), 1.0, kGumMcRelTol);
    // The direct path gives the engine's GUM covariance.
    const auto direct = point_covariance(sensor, *o, options);
    ASSERT_TRUE(direct);
    EXPECT_LT(max_relative_difference(gum.output_covariance, direct->total()), kEngineDirectRelTol);
  }

  // Eq 19-20: the difference and the distance of the two corners.
  const uncertainty::Model pair = point_pair_model(CameraModel::kTelecentric);
  const uncertainty::InputSet inputs = point_pair_inputs(sensor, a, b, options);
  const uncertainty::GumResult gum = uncertainty::propagate(pair, inputs);
  const uncertainty::MonteCarloResult res = uncertainty::run_monte_carlo(pair, inputs, mc);
  const Eigen::Matrix3d g3 = gum.output_covariance.topLeftCorner<3, 3>();
  const Eigen::Matrix3d m3 = res.output_covariance.topLeftCorner<3, 3>();
  const double diff = max_relative_difference(g3, m3);
  const double u_d_gum = gum.budgets[3].standard_uncertainty;
  const double u_d_mc = res.outputs[3].standard_uncertainty;
  std::printf("[seed000 eq 19-20] D = %.4f mm: u(D) GUM %.4f um, MC %.4f um (U95 %.3f um); "
              "largest relative covariance difference of dP %.4f\n",
              gum.output_estimates[3], 1e3 * u_d_gum, 1e3 * u_d_mc, 2e3 * u_d_gum, diff);
  EXPECT_LT(diff, kGumMcRelTol);
  EXPECT_NEAR(u_d_mc / u_d_gum, 1.0, kGumMcRelTol);
}

// n_p and n_d have rank-2 covariances. Golden: Monte Carlo that draws exactly unit vectors,
// n = normalise(n₀ + B·a), a ~ N(0, S), and triangulates with camera.h (not the engine's
// functor). The GUM with the rank-2 blocks must give its output covariance including the
// off-diagonal terms; a covariance that ignores the unit-vector correlation (the diagonal of the
// same block) must not — so the test can tell the two apart.
TEST(PointUncertaintyUnitVectors, RankTwoCovariancePropagatesLikeUnitVectorsOnTheSphere) {
  SheetOfLightSensor sensor = seed000_sensor();
  const int n_cam = 7;
  // Larger σ's than Table 1 so that the unit-vector terms dominate the output and its
  // off-diagonal entries.
  const Eigen::Matrix3d v_np =
      test::unit_vector_covariance(sensor.laser_plane_in_cam.normal, 2e-4, 3.5e-3);
  const Eigen::Matrix3d v_nd = test::unit_vector_covariance(sensor.stage_direction_in_cam, 5e-4, 5e-4);
  ASSERT_LT((v_np * sensor.laser_plane_in_cam.normal).norm(), 1e-15);
  sensor.covariance.setZero();
  sensor.covariance.block<3, 3>(n_cam, n_cam) = v_np;
  sensor.covariance.block<3, 3>(n_cam + 4, n_cam + 4) = v_nd;
  const PointObservation o = PointObservation::from_stripe({1227.5 + 1000, 1028.5 + 80}, 20.0, 0.0);
  const uncertainty::GumResult gum =
      uncertainty::propagate(point_model(CameraModel::kTelecentric), point_inputs(sensor, o));
  const auto direct = point_covariance(sensor, o);
  ASSERT_TRUE(direct);

  // Monte Carlo on the sphere.
  constexpr int kTrials = 200000;
  // Sampling error of a covariance entry relative to √(V_ii V_jj): ≤ √2/√M ≈ 0.3 %; 2 %
  // is > 6 standard errors.
  constexpr double kMcRelTol = 0.02;
  Rng rng(test::seed_from_test_name());
  auto tangent_sampler = [](const Eigen::Matrix3d& v, const Eigen::Vector3d& n) {
    const Eigen::Matrix<double, 3, 2> b = test::tangent_basis(n);
    const Eigen::Matrix2d s = b.transpose() * v * b;
    return std::make_pair(b, Eigen::Matrix2d(s.llt().matrixL()));
  };
  const auto [b_p, l_p] = tangent_sampler(v_np, sensor.laser_plane_in_cam.normal);
  const auto [b_d, l_d] = tangent_sampler(v_nd, sensor.stage_direction_in_cam);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
  SheetOfLightSensor trial = sensor;
  for (int t = 0; t < kTrials; ++t) {
    const Eigen::Vector2d zp(rng.normal(), rng.normal()), zd(rng.normal(), rng.normal());
    trial.laser_plane_in_cam.normal = (sensor.laser_plane_in_cam.normal + b_p * (l_p * zp)).normalized();
    trial.stage_direction_in_cam = (sensor.stage_direction_in_cam + b_d * (l_d * zd)).normalized();
    const auto p = triangulate_pixel(trial, o.uv_px);
    ASSERT_TRUE(p);
    const Eigen::Vector3d q = scan_from_cam_at(trial, *p, o.stage_position_mm);
    mean += q;
    second += q * q.transpose();
  }
  mean /= kTrials;
  const Eigen::Matrix3d mc = (second - kTrials * mean * mean.transpose()) / (kTrials - 1);
  const double diff = max_relative_difference(gum.output_covariance, mc);
  std::printf("[unit vectors] GUM (rank-2 blocks) vs MC on the sphere: largest relative "
              "difference %.4f; correlations GUM r_xy %.3f r_yz %.3f, MC %.3f %.3f\n",
              diff, gum.output_correlation(0, 1), gum.output_correlation(1, 2),
              mc(0, 1) / std::sqrt(mc(0, 0) * mc(1, 1)), mc(1, 2) / std::sqrt(mc(1, 1) * mc(2, 2)));
  EXPECT_LT(diff, kMcRelTol);
  EXPECT_LT(max_relative_difference(direct->total(), mc), kMcRelTol);

  // Dropping the correlations of the unit-vector blocks (keeping their diagonal) is wrong.
  SheetOfLightSensor naive = sensor;
  naive.covariance.block<3, 3>(n_cam, n_cam) = v_np.diagonal().asDiagonal();
  naive.covariance.block<3, 3>(n_cam + 4, n_cam + 4) = v_nd.diagonal().asDiagonal();
  const auto naive_cov = point_covariance(naive, o);
  ASSERT_TRUE(naive_cov);
  EXPECT_GT(max_relative_difference(naive_cov->total(), mc), 10 * kMcRelTol);
}

TEST(PointUncertainty, BadInputIsAnError) {
  SheetOfLightSensor sensor = test::test_sensor(CameraModel::kTelecentric);
  PointUncertaintyOptions options;
  options.stage_position_u_mm = -1e-3;
  const PointObservation o = PointObservation::from_stripe({1200, 1000}, 0.0, 0.1);
  EXPECT_THAT([&] { (void)point_covariance(sensor, o, options); },
              ::testing::ThrowsMessage<InputError>(HasSubstr("stage_position_u_mm")));
  PointObservation bad = o;
  bad.uv_covariance_px2 << 1.0, 2.0, 2.0, 1.0;  // indefinite
  EXPECT_THAT([&] { (void)point_covariance(sensor, bad); },
              ::testing::ThrowsMessage<InputError>(HasSubstr("positive semi-definite")));
  EXPECT_THAT([&] { (void)point_pair_uncertainty(sensor, o, o); },
              ::testing::ThrowsMessage<NumericalError>(HasSubstr("coincide")));
  PointObservation far = o;
  far.uv_px = {1e9, 0};  // back-projection fails far outside the distortion's valid region
  EXPECT_THAT([&] { (void)point_pair_uncertainty(sensor, o, far); },
              ::testing::ThrowsMessage<InputError>(HasSubstr("point 2")));
  // A sensor without covariance: calibration term unknown, zero.
  const auto c = point_covariance(sensor, o);
  ASSERT_TRUE(c);
  EXPECT_FALSE(c->calibration_known);
  EXPECT_EQ(c->calibration.norm(), 0.0);
}

}  // namespace
}  // namespace tracemet
