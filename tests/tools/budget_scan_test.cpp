// tracemet budget --scan end to end: a small simulated scan, reconstructed with its true
// calibration, gives per point and per pair of points a GUM budget whose u_c equals the direct
// path of lib/triangulate/point_uncertainty.h (point_covariance, point_pair_uncertainty), whose
// estimates are the cloud's points, whose recovered stage readings are stage.csv's, and whose
// stage term follows the closed form u²(P) = u_d²·n_d² (shared within one frame, cancelling in
// a difference); --mc adds a reproducible Monte Carlo validation; bad input is a clear error
// with its documented exit code and no output file.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "../triangulate/point_test_util.h"
#include "acquire/sim/sim_config.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "core/sha256.h"
#include "io/ply.h"
#include "io/scan_dir.h"
#include "test_util.h"
#include "tools/cli_run.h"
#include "triangulate/point_uncertainty.h"
#include "triangulate/sensor.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;
using test::RunResult;
using ::testing::HasSubstr;
using ::testing::Not;

// The engine (ceres::Jet through point_model's own camera model and Newton undistortion) and the
// direct path (camera.h's analytic Jacobians) compute the same first-order covariance; the
// library test measured 2e-15 relative (docs/uncertainty.md). 1e-9 leaves room for the JSON's
// 17-digit round trip and the undistortion's 1e-10 px convergence.
constexpr double kEngineVsDirectRelTol = 1e-9;
// The budget's estimate of P is the model at the recovered inputs; the cloud's x, y, z the
// reconstruction's: both triangulate the same pixel to Newton convergence (1e-10 px ~ 1e-12 mm).
constexpr double kEstimateTolMm = 1e-9;
// stage.csv's reading against the one recovered from the cloud's double x, y, z (exact up to
// rounding, ~1e-13 mm).
constexpr double kStageReadingTolMm = 1e-9;
// The PLY stores u, v as float (half an ulp ≤ 1.2e-4 px below 4096 px); the budget uses the
// calibration's image of the point, which must be within the command's own 1e-3 px of them.
constexpr double kFloatUvTolPx = 1.22e-4;
// The PLY's random covariance cxx, cyy, czz is float (relative rounding 6e-8).
constexpr double kPlyFloatRelTol = 1e-6;
// u_d of the stage-term tests, mm (seed 000 states 0.017 µm; larger here so the term shows).
constexpr double kStageUMm = 0.001;

RunResult run(const std::string& args, const fs::path& scratch) {
  return test::run_tracemet(args, scratch);
}

double rel_diff(double a, double b) { return std::abs(a - b) / std::max(std::abs(b), 1e-300); }

// The engine against the direct path, recording the largest relative difference for the log.
double g_max_engine_vs_direct = 0.0;
double engine_vs_direct(double engine, double direct) {
  const double d = rel_diff(engine, direct);
  g_max_engine_vs_direct = std::max(g_max_engine_vs_direct, d);
  return d;
}

// A stated calibration covariance for the true sensor: telecentric camera m 5e-3 px/mm, u0, v0
// 0.3 px, k1 1e-6, k2 1e-9, xd, yd 0.05 mm, with r(u0, xd) = r(v0, yd) = −0.9 (principal point
// and distortion centre trade off in a calibration); laser normal σ 2e-4 on nx, ny (nz from
// n·δn = 0: the rank-2 block of a unit vector, as tests/triangulate/point_test_util.h builds
// it), d_p 1e-3 mm; stage direction σ 1e-4 on dx, dy (rank 2 likewise). Nothing else correlated.
Eigen::MatrixXd stated_covariance(const SheetOfLightSensor& s) {
  const int n_cam = static_cast<int>(s.camera.params.size());
  EXPECT_EQ(n_cam, 7) << "the scan's camera should be the telecentric one";
  Eigen::MatrixXd v = Eigen::MatrixXd::Zero(n_cam + 7, n_cam + 7);
  const double sigma_cam[7] = {5e-3, 0.3, 0.3, 1e-6, 1e-9, 0.05, 0.05};
  for (int i = 0; i < n_cam; ++i) v(i, i) = sigma_cam[i] * sigma_cam[i];
  constexpr double kR = -0.9;
  v(1, 5) = v(5, 1) = kR * sigma_cam[1] * sigma_cam[5];  // u0, xd_mm
  v(2, 6) = v(6, 2) = kR * sigma_cam[2] * sigma_cam[6];  // v0, yd_mm
  v.block<3, 3>(n_cam, n_cam) =
      test::unit_vector_covariance(s.laser_plane_in_cam.normal, 2e-4, 2e-4);
  v(n_cam + 3, n_cam + 3) = 1e-3 * 1e-3;
  v.block<3, 3>(n_cam + 4, n_cam + 4) =
      test::unit_vector_covariance(s.stage_direction_in_cam, 1e-4, 1e-4);
  return 0.5 * (v + v.transpose());
}

// A small scan of the default sensor (6 frames across the middle of the step master, as
// tests/tools/cli_test.cpp), reconstructed with its truth.json; calibration files with a stated
// covariance and with a wrong magnification; clouds made with the wrong calibration and
// without the stripe extras.
class BudgetScanTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = test::binary_dir() / "test-scratch" / "BudgetScanTest.suite";
    fs::remove_all(root_);
    fs::create_directories(root_);
    sim::SimConfig config = sim::default_sim_config();
    const auto artefact = sim::make_artefact(config.artefact);
    const sim::ScanPlan plan = sim::plan_scan(config, *artefact);
    config.stage.frames = 6;
    config.stage.start_mm = plan.position_mm(plan.frames / 2);
    config.stage.auto_margin_mm = 0;
    write_file_atomic((root_ / "small.json").string(), dump_json(sim::to_json(config)));
    RunResult r = run("simulate --config " + (root_ / "small.json").string() + " --out " +
                          (root_ / "scan").string() + " --seed 11",
                      root_);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    r = run("reconstruct " + (root_ / "scan").string() + " --calib " + truth().string() +
                " --out " + cloud().string(),
            root_);
    ASSERT_EQ(r.exit_code, 0) << r.err;

    SheetOfLightSensor sensor = read_sensor_calibration(truth().string());
    sensor.id = "budget-scan-test-stated-covariance";
    sensor.covariance = stated_covariance(sensor);
    write_file_atomic(calib_cov().string(), dump_json(to_json(sensor)));

    SheetOfLightSensor other = read_sensor_calibration(truth().string());
    other.id = "budget-scan-test-other";
    other.camera.params[0] *= 1.0005;  // m_px_per_mm
    write_file_atomic((root_ / "other.json").string(), dump_json(to_json(other)));
    r = run("reconstruct " + (root_ / "scan").string() + " --calib " +
                (root_ / "other.json").string() + " --out " + (root_ / "cloud_other.ply").string(),
            root_);
    ASSERT_EQ(r.exit_code, 0) << r.err;

    PointCloud bare = read_ply(cloud().string());
    bare.frame.clear();
    bare.u.clear();
    bare.v.clear();
    bare.sigma_px.clear();
    write_ply((root_ / "cloud_no_uv.ply").string(), bare);
  }
  static void TearDownTestSuite() {
    std::printf("largest relative difference of u_c, engine vs direct path: %.3g (tolerance %g)\n",
                g_max_engine_vs_direct, kEngineVsDirectRelTol);
  }
  static fs::path truth() { return root_ / "scan" / "truth.json"; }
  static fs::path cloud() { return root_ / "cloud.ply"; }
  static fs::path calib_cov() { return root_ / "calib_cov.json"; }

  // Vertex indices: two points of frame 1 about 1 mm apart, one of frame 4.
  struct Picks {
    long long a, same_frame_as_a, other_frame;
  };
  static Picks picks(const PointCloud& c) {
    Picks p{-1, -1, -1};
    for (std::size_t i = 0; i < c.size(); ++i) {
      if (c.frame[i] == 1 && p.a < 0) p.a = static_cast<long long>(i) + 50;
      if (c.frame[i] == 4 && p.other_frame < 0) p.other_frame = static_cast<long long>(i) + 300;
    }
    for (std::size_t i = 0; i < c.size(); ++i)
      if (p.a >= 0 && c.frame[i] == 1 && (c.xyz[i] - c.xyz[p.a]).norm() > 1.0) {
        p.same_frame_as_a = static_cast<long long>(i);
        break;
      }
    EXPECT_EQ(c.frame.at(p.a), 1);
    EXPECT_EQ(c.frame.at(p.other_frame), 4);
    EXPECT_GE(p.same_frame_as_a, 0);
    return p;
  }

  // The direct path's observation of a point the budget reported: its (u, v) and stage reading
  // as the JSON gives them, σ from the cloud.
  static PointObservation observation(const Json& point, const PointCloud& c) {
    const auto i = point.at("index").get<std::size_t>();
    return PointObservation::from_stripe(
        Eigen::Vector2d(point.at("u_px").get<double>(), point.at("v_px").get<double>()),
        point.at("stage_position_mm").get<double>(), c.sigma_px.at(i), c.frame.at(i));
  }

  // Runs the budget and reads its JSON.
  static Json budget(const std::string& args, const fs::path& dir, RunResult* r_out = nullptr) {
    const fs::path out = dir / "budget.json";
    fs::remove(out);
    const RunResult r = run("budget " + args + " --out " + out.string(), dir);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    if (r_out) *r_out = r;
    return r.exit_code == 0 ? read_json_file(out.string()) : Json();
  }

  // Checks what every point of a budget must satisfy: the recovered d is stage.csv's reading
  // of the frame, (u, v) is the stored one to float rounding, P is the cloud's.
  static void check_points(const Json& j, const PointCloud& c) {
    const ScanDirectory scan(root_ / "scan");
    for (const Json& p : j.at("scan").at("points")) {
      const auto i = p.at("index").get<std::size_t>();
      const int frame = p.at("frame").get<int>();
      EXPECT_EQ(frame, c.frame[i]);
      EXPECT_NEAR(p.at("stage_position_mm").get<double>(), scan.stage().at(frame).position_mm,
                  kStageReadingTolMm)
          << "vertex " << i;
      EXPECT_NEAR(p.at("u_px").get<double>(), c.u[i], kFloatUvTolPx);
      EXPECT_NEAR(p.at("v_px").get<double>(), c.v[i], kFloatUvTolPx);
      for (int k = 0; k < 3; ++k)
        EXPECT_NEAR(p.at("p_in_scan_mm").at(k).get<double>(), c.xyz[i][k], 0.0);
    }
  }

  static fs::path root_;
};
fs::path BudgetScanTest::root_;

const Json& budget_of(const Json& j, int k) { return j.at("gum").at("budgets").at(k); }
double uc(const Json& j, int k) { return budget_of(j, k).at("standard_uncertainty").get<double>(); }

TEST_F(BudgetScanTest, OnePointWithoutCalibrationCovariance) {
  const fs::path dir = test::scratch_dir();
  const PointCloud c = read_ply(cloud().string());
  const long long i = picks(c).a;
  const std::string args = "--scan " + cloud().string() + " --calib " + truth().string() +
                           " --points " + std::to_string(i);
  RunResult r;
  const Json j = budget(args, dir, &r);
  ASSERT_FALSE(j.is_null());
  std::printf("%s", r.out.c_str());
  EXPECT_EQ(j.at("schema"), "tracemet.budget/1");
  EXPECT_EQ(j.at("model").at("name"), "point_model");
  EXPECT_EQ(j.at("model").at("output_names"), Json({"x_mm", "y_mm", "z_mm"}));
  EXPECT_EQ(j.at("scan").at("cloud").at("sha256"), sha256_file_hex(cloud().string()));
  EXPECT_EQ(j.at("scan").at("cloud").at("points").get<std::size_t>(), c.size());
  EXPECT_FALSE(j.at("scan").at("calibration").at("covariance").get<bool>());
  check_points(j, c);
  EXPECT_THAT(r.out, HasSubstr("has no covariance: the calibration terms of the budget are zero"));
  EXPECT_EQ(j.at("scan").at("warnings").size(), 1u);

  // No covariance: every calibration parameter is in the table, with u = 0 and no contribution.
  const SheetOfLightSensor sensor = read_sensor_calibration(truth().string());
  const std::vector<std::string> names = sensor_parameter_names(sensor.camera.model);
  for (int k = 0; k < 3; ++k) {
    int calibration_entries = 0;
    for (const Json& e : budget_of(j, k).at("entries")) {
      if (std::find(names.begin(), names.end(), e.at("input").get<std::string>()) == names.end())
        continue;
      ++calibration_entries;
      EXPECT_EQ(e.at("standard_uncertainty").get<double>(), 0.0);
      EXPECT_EQ(e.at("contribution").get<double>(), 0.0);
    }
    EXPECT_EQ(calibration_entries, static_cast<int>(names.size()));
    EXPECT_NEAR(budget_of(j, k).at("estimate").get<double>(), c.xyz[i][k], kEstimateTolMm);
  }

  // u_c against the direct path and against the reconstruction's own PLY covariance (u_d = 0
  // in both, so the random part is the whole budget).
  const auto direct = point_covariance(sensor, observation(j.at("scan").at("points").at(0), c));
  ASSERT_TRUE(direct);
  const Eigen::Matrix3d ply = unpack_covariance(c.covariance_mm2.at(i));
  for (int k = 0; k < 3; ++k) {
    EXPECT_LT(engine_vs_direct(uc(j, k), std::sqrt(direct->total()(k, k))), kEngineVsDirectRelTol)
        << k;
    EXPECT_LT(rel_diff(uc(j, k), std::sqrt(ply(k, k))), kPlyFloatRelTol) << k;
  }

  // The stage term in closed form: ∂P/∂d = −n_d, so u²(P_k) grows by u_d²·n_d,k².
  const Json js = budget(args + " --stage-u-mm " + std::to_string(kStageUMm), dir);
  ASSERT_FALSE(js.is_null());
  EXPECT_EQ(js.at("scan").at("stage_position_u_mm").get<double>(), kStageUMm);
  for (int k = 0; k < 3; ++k) {
    const double expected = kStageUMm * kStageUMm * std::pow(sensor.stage_direction_in_cam[k], 2);
    EXPECT_LT(rel_diff(uc(js, k) * uc(js, k) - uc(j, k) * uc(j, k), expected),
              kEngineVsDirectRelTol * (uc(js, k) * uc(js, k)) / expected)
        << k;
  }
}

TEST_F(BudgetScanTest, OnePointWithStatedCalibrationCovariance) {
  const fs::path dir = test::scratch_dir();
  const PointCloud c = read_ply(cloud().string());
  const long long i = picks(c).a;
  RunResult r;
  const Json j = budget("--scan " + cloud().string() + " --calib " + calib_cov().string() +
                            " --points " + std::to_string(i) + " --stage-u-mm " +
                            std::to_string(kStageUMm) + " --coverage 0.99",
                        dir, &r);
  ASSERT_FALSE(j.is_null());
  std::printf("%s", r.out.c_str());
  const Json& calib = j.at("scan").at("calibration");
  EXPECT_TRUE(calib.at("covariance").get<bool>());
  EXPECT_EQ(calib.at("id"), "budget-scan-test-stated-covariance");
  EXPECT_EQ(calib.at("sha256"), sha256_file_hex(calib_cov().string()));
  EXPECT_EQ(calib.at("file"), calib_cov().string());
  EXPECT_EQ(j.at("scan").at("warnings").size(), 0u);
  EXPECT_THAT(r.out, Not(HasSubstr("has no covariance")));
  check_points(j, c);

  const SheetOfLightSensor sensor = read_sensor_calibration(calib_cov().string());
  PointUncertaintyOptions options;
  options.stage_position_u_mm = kStageUMm;
  const auto direct =
      point_covariance(sensor, observation(j.at("scan").at("points").at(0), c), options);
  ASSERT_TRUE(direct);
  ASSERT_TRUE(direct->calibration_known);
  for (int k = 0; k < 3; ++k) {
    const Json& b = budget_of(j, k);
    EXPECT_LT(engine_vs_direct(uc(j, k), std::sqrt(direct->total()(k, k))), kEngineVsDirectRelTol)
        << k;
    EXPECT_NEAR(b.at("estimate").get<double>(), c.xyz[i][k], kEstimateTolMm);
    // The calibration dominates here (u0 alone: 0.3 px / 123.7 px/mm = 2.4 µm in x).
    EXPECT_GT(direct->calibration(k, k), direct->random()(k, k)) << k;
    // k at p = 0.99 with infinite ν (all inputs normal, no dof): z_0.995 = 2.5758.
    EXPECT_NEAR(b.at("coverage_factor").get<double>(), 2.5758293035489, 1e-9);
    EXPECT_NEAR(b.at("expanded_uncertainty").get<double>(), 2.5758293035489 * uc(j, k),
                1e-9 * uc(j, k));
  }
  // Correlated pairs: (u0, xd), (v0, yd) and those of the two unit-vector blocks (whose
  // off-diagonal entries are exactly zero or not as the rounding of the projection falls: count
  // them in the file). The JSON lists all, the table their total and the largest 5.
  std::size_t pairs = 0;
  for (Eigen::Index a = 0; a < sensor.covariance.rows(); ++a)
    for (Eigen::Index b = a + 1; b < sensor.covariance.cols(); ++b)
      pairs += sensor.covariance(a, b) != 0.0 ? 1 : 0;
  EXPECT_GE(pairs, 6u);  // 2 stated + at least 2 per unit-vector block
  for (int k = 0; k < 3; ++k) {
    const Json& terms = budget_of(j, k).at("cross_terms");
    EXPECT_EQ(terms.size(), pairs) << k;
    double total = 0.0;
    for (const Json& t : terms) total += t.at("value").get<double>();
    char line[128];
    std::snprintf(line, sizeof line, "cross terms of %zu correlated pairs: total %.4g", pairs,
                  total);
    EXPECT_THAT(r.out, HasSubstr(line)) << k;
  }
  EXPECT_THAT(r.out, HasSubstr("the largest 5:\n  cross term camera.u0, camera.xd_mm: r = -0.9"));
  EXPECT_THAT(r.out, HasSubstr("  camera.u0 "));
  EXPECT_THAT(r.out, HasSubstr("output z_mm [mm] (GUM, first order)"));
}

TEST_F(BudgetScanTest, TwoPointsOfDifferentFrames) {
  const fs::path dir = test::scratch_dir();
  const PointCloud c = read_ply(cloud().string());
  const Picks p = picks(c);
  const std::string args = "--scan " + cloud().string() + " --calib " + calib_cov().string() +
                           " --points " + std::to_string(p.a) + "," + std::to_string(p.other_frame);
  RunResult r;
  const Json j = budget(args + " --stage-u-mm " + std::to_string(kStageUMm), dir, &r);
  ASSERT_FALSE(j.is_null());
  std::printf("%s", r.out.c_str());
  EXPECT_EQ(j.at("model").at("name"), "point_pair_model");
  EXPECT_EQ(j.at("model").at("output_names"), Json({"dx_mm", "dy_mm", "dz_mm", "distance_mm"}));
  EXPECT_FALSE(j.at("scan").at("same_frame").get<bool>());
  check_points(j, c);

  const SheetOfLightSensor sensor = read_sensor_calibration(calib_cov().string());
  PointUncertaintyOptions options;
  options.stage_position_u_mm = kStageUMm;
  const Json& pts = j.at("scan").at("points");
  const PointPairUncertainty direct =
      point_pair_uncertainty(sensor, observation(pts.at(0), c), observation(pts.at(1), c), options);
  const Eigen::Vector3d diff = c.xyz[p.a] - c.xyz[p.other_frame];
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(budget_of(j, k).at("estimate").get<double>(), diff[k], kEstimateTolMm);
    EXPECT_LT(engine_vs_direct(uc(j, k), std::sqrt(direct.covariance()(k, k))),
              kEngineVsDirectRelTol)
        << k;
  }
  EXPECT_NEAR(budget_of(j, 3).at("estimate").get<double>(), diff.norm(), kEstimateTolMm);
  EXPECT_LT(engine_vs_direct(uc(j, 3), direct.u_distance_mm()), kEngineVsDirectRelTol);
  std::printf("D = %.6f mm, u(D) = %.4g mm (direct %.4g: random %.4g, calibration %.4g)\n",
              diff.norm(), uc(j, 3), direct.u_distance_mm(), direct.u_distance_random_mm,
              direct.u_distance_calibration_mm);

  // Two frames: the readings are independent, u²(ΔP_k) grows by 2·u_d²·n_d,k².
  const Json j0 = budget(args, dir);
  ASSERT_FALSE(j0.is_null());
  for (int k = 0; k < 3; ++k) {
    const double expected =
        2 * kStageUMm * kStageUMm * std::pow(sensor.stage_direction_in_cam[k], 2);
    EXPECT_LT(rel_diff(uc(j, k) * uc(j, k) - uc(j0, k) * uc(j0, k), expected),
              kEngineVsDirectRelTol * (uc(j, k) * uc(j, k)) / expected)
        << k;
  }
}

TEST_F(BudgetScanTest, TwoPointsOfOneFrameShareTheStageReading) {
  const fs::path dir = test::scratch_dir();
  const PointCloud c = read_ply(cloud().string());
  const Picks p = picks(c);
  const std::string args = "--scan " + cloud().string() + " --calib " + calib_cov().string() +
                           " --points " + std::to_string(p.a) + "," +
                           std::to_string(p.same_frame_as_a);
  RunResult r;
  const Json j = budget(args + " --stage-u-mm " + std::to_string(kStageUMm), dir, &r);
  ASSERT_FALSE(j.is_null());
  EXPECT_TRUE(j.at("scan").at("same_frame").get<bool>());
  EXPECT_THAT(r.out, HasSubstr("one frame: the stage reading is shared"));
  check_points(j, c);

  const SheetOfLightSensor sensor = read_sensor_calibration(calib_cov().string());
  PointUncertaintyOptions options;
  options.stage_position_u_mm = kStageUMm;
  const Json& pts = j.at("scan").at("points");
  const PointPairUncertainty direct =
      point_pair_uncertainty(sensor, observation(pts.at(0), c), observation(pts.at(1), c), options);
  const Json j0 = budget(args, dir);
  ASSERT_FALSE(j0.is_null());
  for (int k = 0; k < 4; ++k) {
    const double u_direct = k < 3 ? std::sqrt(direct.covariance()(k, k)) : direct.u_distance_mm();
    EXPECT_LT(engine_vs_direct(uc(j, k), u_direct), kEngineVsDirectRelTol) << k;
    // One reading for both points: d₁ − d₂ is exact, so u_d leaves ΔP and D unchanged (the
    // correlation-1 cross term cancels the two stage contributions).
    EXPECT_LT(rel_diff(uc(j, k), uc(j0, k)), kEngineVsDirectRelTol) << k;
  }
}

TEST_F(BudgetScanTest, MonteCarloValidatesThePairBudgetReproducibly) {
  const fs::path dir = test::scratch_dir();
  const PointCloud c = read_ply(cloud().string());
  const Picks p = picks(c);
  const std::string args = "--scan " + cloud().string() + " --calib " + calib_cov().string() +
                           " --points " + std::to_string(p.a) + "," +
                           std::to_string(p.other_frame) + " --stage-u-mm " +
                           std::to_string(kStageUMm) + " --mc 100000 --seed " +
                           std::to_string(test::seed_from_test_name());
  RunResult r;
  const Json j = budget(args, dir, &r);
  ASSERT_FALSE(j.is_null());
  std::printf("%s", r.out.c_str());
  const Json& mc = j.at("monte_carlo");
  EXPECT_EQ(mc.at("summary").at("trials"), 100000);
  ASSERT_EQ(mc.at("outputs").size(), 4u);
  ASSERT_EQ(j.at("validation").size(), 4u);
  // Issue 4's acceptance for the scan point model: GUM and Monte Carlo u within 5 %. The
  // sampling error of a standard deviation at M = 1e5 is ≈ u/√(2M) = 0.22 %.
  constexpr double kMcVsGumRelTol = 0.05;
  for (int k = 0; k < 4; ++k) {
    EXPECT_LT(rel_diff(mc.at("outputs").at(k).at("standard_uncertainty").get<double>(), uc(j, k)),
              kMcVsGumRelTol)
        << k;
    const Json& v = j.at("validation").at(k);
    EXPECT_EQ(v.at("passed").get<bool>(),
              v.at("d_low").get<double>() <= v.at("numerical_tolerance").get<double>() &&
                  v.at("d_high").get<double>() <= v.at("numerical_tolerance").get<double>());
  }
  EXPECT_THAT(r.out, HasSubstr("validation of the GUM (JCGM 101 8, n_dig = 2)"));
  const std::string first = read_file((dir / "budget.json").string());
  const Json again = budget(args, dir);
  ASSERT_FALSE(again.is_null());
  EXPECT_EQ(read_file((dir / "budget.json").string()), first);
}

TEST_F(BudgetScanTest, BadInputIsAClearErrorWithItsExitCodeAndNoOutput) {
  const fs::path dir = test::scratch_dir();
  const fs::path out = dir / "budget.json";
  const PointCloud c = read_ply(cloud().string());
  const std::string scan = "--scan " + cloud().string() + " --calib " + truth().string();
  struct Case {
    std::string args;
    int exit_code;  // docs/formats.md: 2 usage, 3 invalid input, 5 i/o
    std::string message;
  };
  const std::string n = std::to_string(c.size());
  const std::vector<Case> cases = {
      {scan + " --points 5000000", 3,
       "budget: --points 5000000: " + cloud().string() + " has " + n + " points"},
      {scan + " --points 1,2,3", 2, "budget: --points expects I or I,J"},
      {scan + " --points 4,4", 2, "the two indices are the same point"},
      {scan + " --points -1", 2, "budget: --points expects I or I,J"},
      {scan + " --points 1,", 2, "budget: --points expects I or I,J"},
      {scan, 2, "missing required option --points"},
      {"--scan " + cloud().string() + " --points 1", 2, "missing required option --calib"},
      {scan + " --points 1 --second-order", 2, "--second-order is for model files"},
      {scan + " --points 1 --stage-u-mm -1", 2, "--stage-u-mm"},
      {"--calib " + truth().string() + " --points 1", 2,
       "budget: --calib belongs to --scan CLOUD.ply"},
      {"--scan " + (root_ / "cloud_other.ply").string() + " --calib " + truth().string() +
           " --points 7",
       3, (root_ / "cloud_other.ply").string() + ": vertex 7 (frame "},
      {"--scan " + (root_ / "cloud_no_uv.ply").string() + " --calib " + truth().string() +
           " --points 7",
       3,
       (root_ / "cloud_no_uv.ply").string() +
           ": the vertices have no frame, u, v, sigma_px properties"},
      {"--scan " + (dir / "missing.ply").string() + " --calib " + truth().string() + " --points 7",
       5, "missing.ply"},
  };
  for (const Case& k : cases) {
    const RunResult r = run("budget " + k.args + " --out " + out.string(), dir);
    EXPECT_EQ(r.exit_code, k.exit_code) << k.args << ": " << r.err;
    EXPECT_THAT(r.err, HasSubstr("error: ")) << k.args;
    EXPECT_THAT(r.err, HasSubstr(k.message)) << k.args;
    EXPECT_FALSE(fs::exists(out)) << k.args << ": an output was written";
  }
  // The wrong-calibration message names both files and says what is wrong.
  const RunResult r = run("budget --scan " + (root_ / "cloud_other.ply").string() + " --calib " +
                              truth().string() + " --points 7 --out " + out.string(),
                          dir);
  EXPECT_THAT(r.err, HasSubstr("was not reconstructed with the calibration " + truth().string()));
  EXPECT_THAT(r.err, HasSubstr("px under " + truth().string()));
  // The output onto an input.
  const RunResult o = run("budget " + scan + " --points 1 --out " + cloud().string(), dir);
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_THAT(o.err, HasSubstr("would overwrite the input"));
}

}  // namespace
}  // namespace tracemet
