// Coverage of the full per-point budget across scans (ctest label "slow", issue 4 acceptance):
// calibration errors are shared by all points of a scan, so they are tested over many scans,
// each reconstructed with a calibration DRAWN from a stated covariance V_cal (the calibration a
// user would have), with fresh pixel noise and stage reading noise. Measurand: the distance D
// between two fixed surface points (level 0 and the top level of the step master, in two
// frames, at fixed columns). Pass: the fraction of scans with |D − D_true| ≤ 2·u(D) is 0.90-0.99,
// u(D) from point_pair_uncertainty (seed 000 eq 19-20) with stripe + stage + calibration.
// Golden: D_true from the simulator's exact geometry (true sensor, true stage positions).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "acquire/sim/sim_config.h"
#include "acquire/sim/virtual_scanner.h"
#include "core/json_reader.h"
#include "io/scan_dir.h"
#include "point_test_util.h"
#include "test_util.h"
#include "triangulate/point_model.h"
#include "triangulate/point_uncertainty.h"
#include "triangulate/reconstruct.h"
#include "uncertainty/monte_carlo.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;

// Issue 4 acceptance band. With 400 scans and a true coverage of 0.9545 the binomial standard
// deviation of the fraction is 0.010: the band is −5.5σ / +3.5σ around it.
constexpr double kMinCoverage = 0.90;
constexpr double kMaxCoverage = 0.99;
constexpr int kScans = 400;
constexpr double kStageNoiseMm = 1e-3;  // 1σ reading error, simulated and in the budget
// Two frames: the sheet at readings 0.25 mm (middle of level 0) and 2.25 mm (middle of the top
// level) of the default step master placement (levels 0.5 mm long).
constexpr double kReading0Mm = 0.25;
constexpr double kReading1Mm = 2.25;
// Full-sensor columns of the two points (the default ROI spans 716..1739).
constexpr int kColumn0 = 716 + 200;
constexpr int kColumn1 = 716 + 800;
constexpr double kMaxColumnOffsetPx = 5;

// The stated calibration covariance (sensor_parameter_names order). Telecentric: seed 000
// Table 1 for m (u(M)/3.45 µm), n_p and n_d (rank 2, test::unit_vector_covariance), plus
// u0, v0 0.1 px, k1 1e-7 /mm², k2 and the distortion centre exact, d_p 1 µm. Pinhole and
// Scheimpflug: f 3 px, c 1 px, k1 1e-3, others exact, n_p 1e-4 rad, d_p 5 µm, n_d 5e-5 rad.
Eigen::MatrixXd stated_covariance(const SheetOfLightSensor& s) {
  const int n_cam = num_params(s.camera.model);
  Eigen::MatrixXd v = Eigen::MatrixXd::Zero(n_cam + 7, n_cam + 7);
  const Eigen::Vector3d& np = s.laser_plane_in_cam.normal;
  const Eigen::Vector3d& nd = s.stage_direction_in_cam;
  if (s.camera.is_telecentric()) {
    const double u_m = 0.000002 / 0.00345;
    v.diagonal().head(4) << u_m * u_m, 0.01, 0.01, 1e-14;
    v.block<3, 3>(n_cam, n_cam) = test::unit_vector_covariance(np, 0.00002, 0.00035);
    v(n_cam + 3, n_cam + 3) = 1e-6;
    v.block<3, 3>(n_cam + 4, n_cam + 4) = test::unit_vector_covariance(nd, 0.00005, 0.00005);
  } else {
    v.diagonal().head(5) << 9.0, 9.0, 1.0, 1.0, 1e-6;
    const Eigen::Matrix<double, 3, 2> bp = test::tangent_basis(np), bd = test::tangent_basis(nd);
    v.block<3, 3>(n_cam, n_cam) = 1e-8 * bp * bp.transpose();
    v(n_cam + 3, n_cam + 3) = 25e-6;
    v.block<3, 3>(n_cam + 4, n_cam + 4) = 2.5e-9 * bd * bd.transpose();
  }
  return v;
}

// A calibration drawn from N(θ_true, V_cal): uncertainty::InputSampler (eigen-decomposition, so
// the rank-2 blocks are sampled in their tangent planes), then the unit vectors normalised (the
// rank-2 covariance is the tangent-plane linearisation; normalising removes the O(σ²) radial
// drift) and d_p scaled with n_p so the plane is unchanged by that.
SheetOfLightSensor draw_sensor(const SheetOfLightSensor& truth,
                               const uncertainty::InputSampler& sampler, Rng& rng, int scan) {
  Eigen::VectorXd theta(sampler.size());
  sampler.draw(rng, theta.data());
  SheetOfLightSensor s = truth;
  const int n_cam = num_params(truth.camera.model);
  s.id = "drawn-" + std::to_string(scan);
  s.camera.params = theta.head(n_cam);
  const Eigen::Vector3d np = theta.segment<3>(n_cam);
  s.laser_plane_in_cam.normal = np.normalized();
  s.laser_plane_in_cam.d = theta[n_cam + 3] / np.norm();
  s.stage_direction_in_cam = theta.tail<3>().normalized();
  s.covariance = truth.covariance;
  s.validate("drawn calibration " + std::to_string(scan));
  return s;
}

// The true scan-frame point that the true sensor shows at `column` with the part at the true
// reading d: on the laser plane, on the level top z_art = h, imaged at u = column.
std::optional<Eigen::Vector3d> true_point(const SheetOfLightSensor& truth,
                                          const Eigen::Isometry3d& cam_from_artefact, double h,
                                          double d, double column) {
  const Eigen::Vector3d n_level = cam_from_artefact.linear().col(2);
  // Level plane in the camera at reading d: n·X = h + n·(t + d·n_d).
  const double c_level = h + n_level.dot(cam_from_artefact.translation() +
                                         d * truth.stage_direction_in_cam);
  const Eigen::Vector3d& n_p = truth.laser_plane_in_cam.normal;
  const double c_p = -truth.laser_plane_in_cam.d;
  const Eigen::Vector3d dir = n_p.cross(n_level).normalized();
  // A point on both planes: minimum-norm solution of [n_pᵀ; n_levelᵀ] X = [c_p; c_level].
  Eigen::Matrix<double, 2, 3> a;
  a << n_p.transpose(), n_level.transpose();
  const Eigen::Vector3d x0 = a.transpose() * (a * a.transpose()).inverse() * Eigen::Vector2d(c_p, c_level);
  double s = 0;
  for (int it = 0; it < 50; ++it) {  // Newton on u(x0 + s·dir) = column
    Eigen::Matrix<double, 2, 3> j;
    const auto uv = project(truth.camera, x0 + s * dir, &j);
    if (!uv) return std::nullopt;
    const double r = column - uv->x();
    if (std::abs(r) < 1e-10) return x0 + s * dir - d * truth.stage_direction_in_cam;
    s += r / j.row(0).dot(dir);
  }
  return std::nullopt;
}

class DistanceCoverage : public ::testing::TestWithParam<std::string> {};

TEST_P(DistanceCoverage, FullBudgetCoversTheDistanceAcrossScans) {
  sim::SimConfig config = sim::preset_sim_config(GetParam());
  config.stage.frames = 2;
  config.stage.start_mm = kReading0Mm;
  config.stage.pitch_mm = kReading1Mm - kReading0Mm;
  config.stage.position_noise_mm = kStageNoiseMm;
  SheetOfLightSensor truth = sensor_from_json(sim::truth_calibration_json(config), "truth");
  truth.covariance = stated_covariance(truth);
  truth.validate("stated calibration");

  uncertainty::JointInput block;
  block.name = "calibration";
  block.component_names = sensor_parameter_names(truth.camera.model);
  block.estimates = sensor_parameter_vector(truth);
  block.covariance = truth.covariance;
  uncertainty::InputSet set;
  set.add(block);
  const uncertainty::InputSampler sampler(set, block.component_names);

  const fs::path root = test::scratch_dir();
  const std::uint64_t seed = test::seed_from_test_name();
  Rng rng(seed);
  // The levels of the truth (any seed: the geometry does not depend on it).
  const fs::path probe = root / "probe";
  (void)sim::simulate_scan(config, seed, probe);
  const Json levels = read_json_file((probe / "truth.json").string()).at("artefact").at("levels");
  const double h0 = levels.front().at("height_mm").get<double>();
  const double h_top = levels.back().at("height_mm").get<double>();
  auto on_level = [&](const Eigen::Vector3d& p_in_scan, const Json& level) {
    const double x = (config.cam_from_artefact.inverse() * p_in_scan).x();
    return x > level.at("x_min_mm").get<double>() + 0.05 &&
           x < level.at("x_max_mm").get<double>() - 0.05;
  };
  PointUncertaintyOptions budget;
  budget.stage_position_u_mm = kStageNoiseMm;
  ReconstructOptions options;
  options.stage_position_u_mm = kStageNoiseMm;
  options.max_threads = 1;
  int inside = 0, used = 0;
  double sum_u = 0, sum_u_cal = 0, sum_sq_z = 0;
  for (int scan = 0; scan < kScans; ++scan) {
    const fs::path dir = root / ("scan" + std::to_string(scan));
    sim::SimulateOptions sim_options;
    sim_options.threads = 1;
    (void)sim::simulate_scan(config, seed + 1 + scan, dir, sim_options);
    const Json truth_json = read_json_file((dir / "truth.json").string());
    const auto& d_true = truth_json.at("stage").at("true_positions_mm");
    const SheetOfLightSensor drawn = draw_sensor(truth, sampler, rng, scan);
    const ScanDirectory scan_dir(dir);
    const PointCloud cloud = reconstruct_scan(scan_dir, drawn, options);
    fs::remove_all(dir);

    // The point of each frame at the column nearest the chosen one (the extractor may reject a
    // column now and then, at its SNR gate); the truth is computed for the column used.
    PointObservation obs[2];
    double best[2] = {kMaxColumnOffsetPx + 1, kMaxColumnOffsetPx + 1};
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const int f = cloud.frame[i];
      const double offset = std::abs(cloud.u[i] - (f == 0 ? kColumn0 : kColumn1));
      if (offset < best[f]) {
        best[f] = offset;
        obs[f] = PointObservation::from_stripe({cloud.u[i], cloud.v[i]},
                                               scan_dir.stage()[f].position_mm, cloud.sigma_px[i], f);
      }
    }
    ASSERT_TRUE(best[0] <= kMaxColumnOffsetPx && best[1] <= kMaxColumnOffsetPx)
        << "scan " << scan << ": no point near the chosen columns";
    const auto t0 = true_point(truth, config.cam_from_artefact, h0, d_true[0].get<double>(),
                               obs[0].uv_px.x());
    const auto t1 = true_point(truth, config.cam_from_artefact, h_top, d_true[1].get<double>(),
                               obs[1].uv_px.x());
    ASSERT_TRUE(t0 && t1);
    ASSERT_TRUE(on_level(*t0, levels.front()) && on_level(*t1, levels.back()))
        << "the chosen readings are not inside the first and last levels";
    const PointPairUncertainty pair = point_pair_uncertainty(drawn, obs[0], obs[1], budget);
    const double d_true_mm = (*t0 - *t1).norm();
    const double z = (pair.distance_mm - d_true_mm) / pair.u_distance_mm();
    inside += std::abs(z) <= 2.0;
    ++used;
    sum_u += pair.u_distance_mm();
    sum_u_cal += pair.u_distance_calibration_mm;
    sum_sq_z += z * z;
    if (scan == 0)
      std::printf("[%s] D_true %.4f mm, u(D) %.4f um (random %.4f, calibration %.4f)\n",
                  GetParam().c_str(), d_true_mm, pair.u_distance_mm() * 1e3,
                  pair.u_distance_random_mm * 1e3, pair.u_distance_calibration_mm * 1e3);
  }
  const double fraction = static_cast<double>(inside) / used;
  std::printf("[%s] %d scans: |D - D_true| <= 2 u(D) in %.4f (target 0.90-0.99); mean u(D) "
              "%.4f um, calibration part %.4f um; RMS of (D - D_true)/u(D) %.3f\n",
              GetParam().c_str(), used, fraction, sum_u / used * 1e3, sum_u_cal / used * 1e3,
              std::sqrt(sum_sq_z / used));
  EXPECT_GE(fraction, kMinCoverage);
  EXPECT_LE(fraction, kMaxCoverage);
}

INSTANTIATE_TEST_SUITE_P(Presets, DistanceCoverage,
                         ::testing::Values("default_step_master", "pinhole_step_master"),
                         [](const auto& info) { return info.param; });

}  // namespace
}  // namespace tracemet
