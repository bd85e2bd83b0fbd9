// Step evaluation against certificates on simulated scans (ctest label "accuracy"): the virtual
// scanner's default step master, reconstructed with the true calibration, evaluated against
// artefacts/certificates/sim_step_master_20_50_100_300um.json (whose calibrated heights are the
// simulator's exact heights, so the golden values are the simulated truth); the calibration
// term checked against re-reconstructions with a perturbed calibration; a scan with a tilted
// laser plane evaluated with the nominal calibration; bad input through the CLI.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>

#include "acquire/sim/sim_config.h"
#include "acquire/sim/virtual_scanner.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "evaluate/flatness.h"
#include "evaluate/step_evaluation.h"
#include "io/ply.h"
#include "io/scan_dir.h"
#include "test_util.h"
#include "tools/cli_run.h"
#include "triangulate/point_model.h"
#include "triangulate/point_test_util.h"
#include "triangulate/reconstruct.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;

// Issue 5 acceptance: every step height within 1.0 µm of the truth (and within 2U, E_n <= 1).
constexpr double kStepHeightTolMm = 1.0e-3;
// The 0.5° laser-plane tilt of issue 5.
constexpr double kTiltRad = 0.5 * M_PI / 180.0;
// Linear prediction S·δθ of a height change against the re-evaluated change: first order in δθ;
// the second-order term of a 0.5° tilt is ~δθ·cot(30°) ≈ 1.5 % of the change, plus the stripe
// positions shift between two different scans (tilted case), so 5 % (+ 0.01 µm of noise).
constexpr double kPredictionRelTol = 0.05;
constexpr double kPredictionAbsTolMm = 0.01e-3;

fs::path source_dir() { return fs::path(TRACEMET_SOURCE_DIR); }
fs::path sim_certificate_path() {
  return source_dir() / "artefacts" / "certificates" / "sim_step_master_20_50_100_300um.json";
}

struct Scan {
  fs::path dir;
  sim::SimConfig config;
  SheetOfLightSensor truth_sensor;
};

// Simulates once per name (the scans are shared by the tests of this binary).
const Scan& simulated(const std::string& name, const sim::SimConfig& config) {
  static std::map<std::string, Scan> scans;
  auto it = scans.find(name);
  if (it != scans.end()) return it->second;
  const fs::path dir = test::binary_dir() / "test-scratch" / ("StepEvaluation." + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  (void)sim::simulate_scan(config, seed_from_name("StepEvaluation." + name), dir / "scan");
  Scan s{dir, config, read_sensor_calibration((dir / "scan" / "truth.json").string())};
  return scans.emplace(name, s).first->second;
}

const Scan& default_scan() { return simulated("default", sim::default_sim_config()); }

// The default scan with the laser sheet rotated by kTiltRad about the laser line (the line the
// sheet draws on the part, n × propagation direction): a changed triangulation angle.
const Scan& tilted_scan() {
  sim::SimConfig config = sim::default_sim_config();
  const Eigen::Vector3d line =
      config.laser.plane.normal.cross(config.laser.direction).normalized();
  const Eigen::Matrix3d r = Eigen::AngleAxisd(kTiltRad, line).toRotationMatrix();
  config.laser.plane.normal = (r * config.laser.plane.normal).normalized();
  config.laser.direction = (r * config.laser.direction).normalized();
  return simulated("tilted", config);
}

PointCloud reconstruct(const Scan& scan, const SheetOfLightSensor& sensor) {
  const ScanDirectory dir(scan.dir / "scan");
  return reconstruct_scan(dir, sensor, ReconstructOptions{});
}

// A plausible joint covariance of the default sensor (tests/triangulate/point_test_util.h: σ's of
// a calibration, random correlations, rank-2 unit-vector blocks), seeded by name.
SheetOfLightSensor with_covariance(SheetOfLightSensor sensor) {
  Rng rng(seed_from_name("StepEvaluation.calibration_covariance"));
  sensor.covariance = test::test_sensor_covariance(sensor, rng);
  sensor.id += "+test-covariance";
  return sensor;
}

StepEvaluationOptions default_options() {
  StepEvaluationOptions o;
  o.temperature_c = 20.0;  // the simulator's environment
  o.u_temperature_k = 0.5;
  o.mpe_mm = 1.0e-3;
  return o;
}

void print(const StepEvaluation& ev, const std::string& label) {
  for (const auto& s : ev.steps)
    std::printf("[%s] %s: H %.4f um, error %+.4f um, U(H) %.4f um (rand %.4f cal %.4f therm %.5f), "
                "U(E) %.4f um, k %.2f, E_n %.2f, %s\n",
                label.c_str(), s.name.c_str(), s.height_mm * 1e3, s.error_mm * 1e3,
                s.U_height_mm * 1e3, s.u_random_mm * 1e3, s.u_calibration_mm * 1e3,
                s.u_thermal_mm * 1e3, s.U_error_mm * 1e3, s.k_height, s.en,
                s.decision ? to_string(s.decision->verdict).c_str() : "-");
  for (const auto& l : ev.levels)
    std::printf("[%s] level %s: %zu/%zu points, RMS %.3f um, PV %.3f um, %zu down-weighted\n",
                label.c_str(), l.name.c_str(), l.points_used, l.points_in_level,
                l.fit.rms_mm * 1e3, l.fit.pv_mm * 1e3, l.fit.down_weighted);
  if (ev.linearity.computed)
    std::printf("[%s] linearity %.5f %% (FS %.1f um)\n", label.c_str(),
                ev.linearity.linearity_percent, ev.linearity.full_scale_mm * 1e3);
}

TEST(StepEvaluation, DefaultStepMasterAgreesWithItsCertificate) {
  const Scan& scan = default_scan();
  const PointCloud cloud = reconstruct(scan, scan.truth_sensor);
  const ArtefactCertificate cert = read_artefact_certificate(sim_certificate_path().string());
  const StepEvaluation ev = evaluate_steps(cloud, cert, &scan.truth_sensor, default_options());
  print(ev, "default");
  EXPECT_TRUE(ev.summary.valid);
  EXPECT_EQ(ev.summary.random_source, "ply_covariance");
  EXPECT_FALSE(ev.summary.calibration_term);  // the truth has no covariance
  EXPECT_LT(ev.summary.stripe_mismatch_px, 1e-3);
  ASSERT_EQ(ev.steps.size(), 4u);
  // The truth: cumulative simulator jumps (the certificate holds the same, certificate_test).
  double truth = 0;
  for (std::size_t k = 0; k < ev.steps.size(); ++k) {
    truth += scan.config.artefact.step_master.jumps_mm[k];
    const EvaluatedStep& s = ev.steps[k];
    const double err = s.height_mm - truth;
    EXPECT_LT(std::abs(err), kStepHeightTolMm) << s.name;
    EXPECT_LE(std::abs(err), 2 * s.U_error_mm) << s.name;
    EXPECT_LE(s.en, 1.0) << s.name;
    ASSERT_TRUE(s.decision.has_value());
    EXPECT_EQ(s.decision->verdict, Verdict::kPass) << s.name;
    EXPECT_GT(s.u_thermal_mm, 0.0);
  }
  ASSERT_TRUE(ev.summary.verdict.has_value());
  EXPECT_EQ(*ev.summary.verdict, Verdict::kPass);
  // Seed 003 eq 21 on a scanner with the true calibration: far below the paper's 0.046 %.
  ASSERT_TRUE(ev.linearity.computed);
  EXPECT_LT(ev.linearity.linearity_percent, 0.01);
  // Levels by height, the reference L0 first; the central third is what was fitted.
  EXPECT_EQ(ev.levels.front().name, "L0");
  EXPECT_TRUE(ev.levels.front().reference);
  for (const auto& l : ev.levels) {
    EXPECT_NEAR(l.edge_band_mm, l.width_mm / 3.0, 1e-12);
    EXPECT_LT(l.points_used, l.points_in_level / 2);
  }
}

TEST(StepEvaluation, CalibrationTermPredictsThePerturbedReconstruction) {
  const Scan& scan = default_scan();
  const SheetOfLightSensor sensor = with_covariance(scan.truth_sensor);
  const ArtefactCertificate cert = read_artefact_certificate(sim_certificate_path().string());
  const StepEvaluation ev = evaluate_steps(reconstruct(scan, sensor), cert, &sensor, default_options());
  print(ev, "with covariance");
  ASSERT_TRUE(ev.summary.calibration_term);
  // Calibration error does not average out: a scale-like error grows with the height (23× from
  // 20 to 470 µm here) and dominates the random term on the large steps.
  EXPECT_GT(ev.steps[3].u_calibration_mm, 5 * ev.steps[0].u_calibration_mm);
  for (std::size_t k = 2; k < 4; ++k)
    EXPECT_GT(ev.steps[k].u_calibration_mm, ev.steps[k].u_random_mm) << ev.steps[k].name;

  // Perturb the calibration by the 3σ change of its covariance that moves the top step most,
  // δθ = 3·V·sᵀ/√(s·V·sᵀ) with s = ∂H_L4/∂θ (then ΔH_L4 = 3·u_cal), reconstruct the same images
  // with it and evaluate: every height change must be S·δθ.
  const auto& names = ev.gum.input_names;
  const std::vector<std::string> params = sensor_parameter_names(sensor.camera.model);
  const int n_theta = static_cast<int>(params.size());
  Eigen::MatrixXd sens(ev.steps.size(), n_theta);
  for (int t = 0; t < n_theta; ++t) {
    const auto col = std::find(names.begin(), names.end(), params[t]) - names.begin();
    ASSERT_LT(col, static_cast<long>(names.size())) << params[t];
    sens.col(t) = ev.gum.jacobian.col(col).head(ev.steps.size());
  }
  const Eigen::RowVectorXd s_top = sens.row(3);
  const Eigen::VectorXd delta = 3.0 * sensor.covariance * s_top.transpose() /
                                std::sqrt((s_top * sensor.covariance * s_top.transpose())(0, 0));
  const SheetOfLightSensor perturbed = test::perturbed_sensor(sensor, delta);
  const StepEvaluation ev2 =
      evaluate_steps(reconstruct(scan, perturbed), cert, &perturbed, default_options());
  for (std::size_t k = 0; k < ev.steps.size(); ++k) {
    const double predicted = sens.row(k).dot(delta);
    const double actual = ev2.steps[k].height_mm - ev.steps[k].height_mm;
    std::printf("[perturbed] %s: change %+.4f um, predicted S*dtheta %+.4f um, 3u_cal %.4f um\n",
                ev.steps[k].name.c_str(), actual * 1e3, predicted * 1e3,
                3 * ev.steps[k].u_calibration_mm * 1e3);
    EXPECT_NEAR(actual, predicted, kPredictionRelTol * std::abs(predicted) + kPredictionAbsTolMm)
        << ev.steps[k].name;
  }
}

TEST(StepEvaluation, TiltedLaserPlaneWithNominalCalibrationIsDetected) {
  const Scan& nominal = default_scan();
  const Scan& tilted = tilted_scan();
  // Reconstructed and evaluated with the nominal calibration (the scanner does not know).
  const SheetOfLightSensor sensor = with_covariance(nominal.truth_sensor);
  const PointCloud cloud = reconstruct(tilted, sensor);
  const ArtefactCertificate cert = read_artefact_certificate(sim_certificate_path().string());
  const StepEvaluation ev = evaluate_steps(cloud, cert, &sensor, default_options());
  print(ev, "tilted");
  // Predicted error: S·(θ_nominal − θ_true), the calibration error that the tilt is.
  const Eigen::VectorXd error_theta =
      sensor_parameter_vector(sensor) - sensor_parameter_vector(tilted.truth_sensor);
  const auto& names = ev.gum.input_names;
  const std::vector<std::string> params = sensor_parameter_names(sensor.camera.model);
  for (std::size_t k = 0; k < ev.steps.size(); ++k) {
    const EvaluatedStep& s = ev.steps[k];
    EXPECT_GT(s.en, 1.0) << s.name;
    double predicted = 0;
    for (std::size_t t = 0; t < params.size(); ++t) {
      const auto col = std::find(names.begin(), names.end(), params[t]) - names.begin();
      predicted += ev.gum.jacobian(static_cast<int>(k), static_cast<int>(col)) * error_theta(static_cast<int>(t));
    }
    std::printf("[tilted] %s: error %+.4f um, predicted %+.4f um\n", s.name.c_str(),
                s.error_mm * 1e3, predicted * 1e3);
    EXPECT_NEAR(s.error_mm, predicted, kPredictionRelTol * std::abs(predicted) + kPredictionAbsTolMm)
        << s.name;
  }
  // The largest step is off by far more than the 1 µm MPE: a proven nonconformity.
  ASSERT_TRUE(ev.steps.back().decision.has_value());
  EXPECT_EQ(ev.steps.back().decision->verdict, Verdict::kFail);
  EXPECT_EQ(*ev.summary.verdict, Verdict::kFail);
}

// ---- CLI and bad input ----------------------------------------------------------------------

struct CliFixture {
  fs::path scratch, cloud, truth;
};

const CliFixture& cli_fixture() {
  static CliFixture f = [] {
    const Scan& scan = default_scan();
    CliFixture c;
    c.scratch = scan.dir / "cli";
    fs::create_directories(c.scratch);
    c.cloud = c.scratch / "cloud.ply";
    c.truth = scan.dir / "scan" / "truth.json";
    write_ply(c.cloud.string(), reconstruct(scan, scan.truth_sensor));
    return c;
  }();
  return f;
}

TEST(StepEvaluationCli, WritesAResultWithItsSchema) {
  const CliFixture& f = cli_fixture();
  const fs::path out = f.scratch / "result.json";
  fs::remove(out);
  const auto r = test::run_tracemet("evaluate step " + f.cloud.string() + " --artefact " +
                                        sim_certificate_path().string() + " --calib " +
                                        f.truth.string() +
                                        " --temperature 20 --u-temperature 0.5 --mpe-um 1 --out " +
                                        out.string(),
                                    f.scratch);
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  const Json j = read_json_file(out.string());
  EXPECT_EQ(j.at("schema"), "tracemet.step_evaluation/1");
  EXPECT_EQ(j.at("result").at("steps").size(), 4u);
  EXPECT_EQ(j.at("result").at("summary").at("verdict"), "pass");
  EXPECT_EQ(j.at("result").at("certificate").at("id"), "virtual-step-master-20-50-100-300um");
  EXPECT_NE(r.out.find("linearity"), std::string::npos);
}

// Runs a failing `tracemet ARGS --out FILE`: exit code, message contains `needle`, no FILE.
void expect_cli_failure(const std::string& args, int code, const std::string& needle) {
  const CliFixture& f = cli_fixture();
  const fs::path out = f.scratch / "bad_result.json";
  fs::remove(out);
  const auto r = test::run_tracemet(args + " --out " + out.string(), f.scratch);
  EXPECT_EQ(r.exit_code, code) << r.err;
  EXPECT_NE(r.err.find(needle), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out)) << "a failed evaluation wrote " << out;
}

void expect_cli_error(const std::string& cloud, const std::string& cert, int code,
                      const std::string& needle) {
  expect_cli_failure("evaluate step " + cloud + " --artefact " + cert, code, needle);
}

TEST(StepEvaluationCli, TooFewPointsOnAStepNamesIt) {
  const CliFixture& f = cli_fixture();
  const Scan& scan = default_scan();
  PointCloud cloud = read_ply(f.cloud.string());
  // Keep 1 in 500 points of level L2 (the third level, x in [1.0, 1.5] mm in the artefact frame).
  const Eigen::Isometry3d artefact_from_scan = scan.config.cam_from_artefact.inverse();
  PointCloud thin;
  std::size_t on_level = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const double x = (artefact_from_scan * cloud.xyz[i]).x();
    if (x > 1.0 && x < 1.5 && on_level++ % 500 != 0) continue;
    thin.xyz.push_back(cloud.xyz[i]);
  }
  const fs::path path = f.scratch / "thin.ply";
  write_ply(path.string(), thin);
  expect_cli_error(path.string(), sim_certificate_path().string(), 3, "level 'L2'");
}

TEST(StepEvaluationCli, CertificateThatDoesNotMatchTheCloud) {
  // The Cera Step Master example (20, 50, 100, 300 µm above one reference) against the
  // simulator's staircase (0, 20, 70, 170, 470 µm).
  expect_cli_error(cli_fixture().cloud.string(),
                   (source_dir() / "artefacts/certificates/mitutoyo_cera_step_master_300c_example.json").string(),
                   3, "does not match the cloud");
}

TEST(StepEvaluationCli, NanCoordinatesAreAnError) {
  const CliFixture& f = cli_fixture();
  // Binary PLY with one NaN coordinate: the reader names the vertex.
  PointCloud cloud = read_ply(f.cloud.string());
  cloud.xyz[1234].y() = std::numeric_limits<double>::quiet_NaN();
  const fs::path binary = f.scratch / "nan.ply";
  write_file_atomic(binary.string(), encode_ply(cloud));
  expect_cli_error(binary.string(), sim_certificate_path().string(), 3, "non-finite");
  // ASCII "nan" is not a PLY number.
  const fs::path ascii = f.scratch / "nan_ascii.ply";
  std::ofstream(ascii) << "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\n"
                          "property double y\nproperty double z\nend_header\n0 0 0\n1 nan 0\n0 1 0\n";
  expect_cli_error(ascii.string(), sim_certificate_path().string(), 3, "vertex 1");
  // The library itself refuses a cloud built in memory with a NaN, naming the vertex.
  const ArtefactCertificate cert = read_artefact_certificate(sim_certificate_path().string());
  try {
    (void)evaluate_steps(cloud, cert, nullptr);
    ADD_FAILURE() << "no error for a NaN coordinate";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("vertex 1234"), std::string::npos) << e.what();
  }
}

// `evaluate flatness` on the step master's cloud writes its result. The cloud is a staircase, so
// the zone tilts along the steps and is narrower than the 470 µm rise; the golden value is
// CGAL::Width_3 (exact integer arithmetic) on all points of the cloud, which shares neither the
// least-squares frame nor the hull with evaluate_flatness. The seed is a full uint64 (the
// largest, which a double cannot hold). Bad option values are usage errors (exit code 2).
TEST(StepEvaluationCli, FlatnessRunsAndOptionsAreChecked) {
  const CliFixture& f = cli_fixture();
  // Issue 5 acceptance for the minimum zone (flatness.h's frame bound is ~1e-13 relative here).
  constexpr double kWidthRelTol = 1e-9;
  constexpr int kTrials = 20;  // the least for a 95 % interval (JCGM 101 7.2.2)
  constexpr std::uint64_t kSeed = std::numeric_limits<std::uint64_t>::max();
  const fs::path out = f.scratch / "flat.json";
  fs::remove(out);
  auto r = test::run_tracemet("evaluate flatness " + f.cloud.string() + " --mc-trials " +
                                  std::to_string(kTrials) + " --seed " + std::to_string(kSeed) +
                                  " --out " + out.string(),
                              f.scratch);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json j = read_json_file(out.string());
  EXPECT_EQ(j.at("schema"), "tracemet.flatness_evaluation/1");
  const Json& res = j.at("result");
  const PointCloud cloud = read_ply(f.cloud.string());
  EXPECT_EQ(res.at("points").at("used").get<std::size_t>(), cloud.size());
  const double mz_mm = res.at("minimum_zone").at("width_mm").get<double>();
  const double reference_mm = cgal_width_3(cloud.xyz).width_mm;
  std::printf("step master cloud: %zu points, minimum zone %.4f um (CGAL::Width_3 %.4f um), "
              "LS PV %.4f um\n",
              cloud.size(), mz_mm * 1e3, reference_mm * 1e3,
              res.at("least_squares").at("peak_to_valley_mm").get<double>() * 1e3);
  EXPECT_NEAR(mz_mm, reference_mm, kWidthRelTol * reference_mm);
  EXPECT_GE(res.at("least_squares").at("peak_to_valley_mm").get<double>(), mz_mm);
  EXPECT_TRUE(res.at("uncertainty").at("evaluated").get<bool>()) << dump_json(res);
  EXPECT_EQ(res.at("uncertainty").at("trials").get<int>(), kTrials);
  EXPECT_EQ(res.at("uncertainty").at("seed").get<std::uint64_t>(), kSeed);

  const std::string flat = "evaluate flatness " + f.cloud.string();
  expect_cli_failure(flat + " --outliers sometimes", 2, "--outliers: unknown outlier rule");
  expect_cli_failure(flat + " --mc-trials 19", 2, "--mc-trials expects 0 or an integer in [20");
  expect_cli_failure(flat + " --mc-trials 20.5", 2, "--mc-trials");  // not truncated to 20
  expect_cli_failure(flat + " --mc-trials -20", 2, "--mc-trials");
  expect_cli_failure(flat + " --seed 1.5", 2, "--seed expects a non-negative integer");
  expect_cli_failure(flat + " --seed 1e3", 2, "--seed");
  expect_cli_failure(flat + " --outlier-k 1", 2, "--outlier-k");
  r = test::run_tracemet("evaluate step " + f.cloud.string() + " --artefact " +
                             sim_certificate_path().string() + " --temperature 20 --out " +
                             (f.scratch / "x.json").string(),
                         f.scratch);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("--u-temperature"), std::string::npos) << r.err;
}

// Bad flats through the program: a clear error (exit code 3, InputError) and no result file.
TEST(StepEvaluationCli, FlatnessOfBadCloudsIsAnError) {
  const CliFixture& f = cli_fixture();
  Rng rng(seed_from_name("StepEvaluationCli.FlatnessOfBadCloudsIsAnError"));
  const Eigen::Vector3d dir = Eigen::Vector3d(0.3, -0.8, 0.5).normalized();
  PointCloud line, plane;
  for (int i = 0; i < 200; ++i) {
    line.xyz.push_back(Eigen::Vector3d(10, 20, 30) + (50.0 * rng.uniform()) * dir);
    plane.xyz.push_back({50.0 * rng.uniform(), 50.0 * rng.uniform(), 1e-3 * rng.normal()});
  }
  const fs::path line_path = f.scratch / "flat_collinear.ply";
  write_ply(line_path.string(), line);
  expect_cli_failure("evaluate flatness " + line_path.string(), 3, "(nearly) collinear");

  plane.xyz[17].z() = std::numeric_limits<double>::quiet_NaN();
  const fs::path nan_path = f.scratch / "flat_nan.ply";
  write_file_atomic(nan_path.string(), encode_ply(plane));
  expect_cli_failure("evaluate flatness " + nan_path.string(), 3, "vertex 17");

  // Monte Carlo asked for explicitly on a cloud without per-point covariances.
  plane.xyz[17].z() = 0.0;
  const fs::path plain_path = f.scratch / "flat_plain.ply";
  write_ply(plain_path.string(), plane);
  expect_cli_failure("evaluate flatness " + plain_path.string() + " --mc-trials 100", 3,
                     "no per-point covariance");
}

// The default trial count on a cloud without per-point covariances: evaluated without
// uncertainty, and the result and the console say so.
TEST(StepEvaluationCli, FlatnessWithoutCovarianceSaysTheUncertaintyWasNotEvaluated) {
  const CliFixture& f = cli_fixture();
  Rng rng(seed_from_name("StepEvaluationCli.FlatnessWithoutCovarianceSaysTheUncertaintyWasNot"));
  PointCloud plane;
  for (int i = 0; i < 200; ++i)
    plane.xyz.push_back({50.0 * rng.uniform(), 50.0 * rng.uniform(), 1e-3 * rng.normal()});
  const fs::path plain_path = f.scratch / "flat_plain_default.ply";
  write_ply(plain_path.string(), plane);
  const fs::path out = f.scratch / "flat_plain.json";
  fs::remove(out);
  const auto r = test::run_tracemet(
      "evaluate flatness " + plain_path.string() + " --out " + out.string(), f.scratch);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json res = read_json_file(out.string()).at("result");
  EXPECT_FALSE(res.at("uncertainty").at("evaluated").get<bool>());
  EXPECT_EQ(res.at("uncertainty").at("status"), "not evaluated: cloud has no per-point covariance");
  EXPECT_EQ(res.at("uncertainty").at("trials").get<int>(), 0);
  const auto warnings = res.at("warnings").get<std::vector<std::string>>();
  ASSERT_EQ(warnings.size(), 1u) << dump_json(res);
  EXPECT_NE(warnings[0].find("the uncertainty was not evaluated"), std::string::npos);
  EXPECT_NE(r.out.find("warning: the uncertainty was not evaluated"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace tracemet
