// Accuracy of the whole chain against the simulator's ground truth (ctest label "accuracy"):
// virtual scanner -> stripe extraction -> triangulation -> mosaic -> evaluation.
// Golden values are the simulated truth (truth.json), never numbers copied from a run.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <set>

#include "acquire/sim/sim_config.h"
#include "acquire/sim/virtual_scanner.h"
#include "core/json_reader.h"
#include "evaluate/step_height.h"
#include "io/scan_dir.h"
#include "test_util.h"
#include "triangulate/reconstruct.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;

// Issue #2 acceptance: every step height within 1.0 µm of the truth (seed 000 Table 2 reports
// < 1 µm deviation on the real system).
constexpr double kStepHeightTolMm = 1.0e-3;
// Issue #2 acceptance: a noise-free flat reconstructs with RMS residual < 0.05 µm.
constexpr double kFlatRmsTolMm = 0.05e-3;

struct Reconstruction {
  sim::SimConfig config;
  SheetOfLightSensor sensor;
  PointCloud cloud;
  ReconstructSummary summary;
  Json truth;
};

// Simulates `config` once per directory name (several extractors share one scan).
fs::path simulated_scan(const sim::SimConfig& config, std::uint64_t seed, const std::string& name) {
  const fs::path dir =
      test::binary_dir() / "test-scratch" / ("Accuracy." + name);
  static std::set<std::string> done;
  if (!done.count(name)) {
    fs::remove_all(dir);
    fs::create_directories(dir);
    (void)sim::simulate_scan(config, seed, dir / "scan");
    done.insert(name);
  }
  return dir / "scan";
}

Reconstruction reconstruct(const sim::SimConfig& config, const fs::path& scan_dir,
                           StripeMethod method) {
  Reconstruction r;
  r.config = config;
  r.truth = read_json_file((scan_dir / "truth.json").string());
  r.sensor = read_sensor_calibration((scan_dir / "truth.json").string());
  const ScanDirectory scan(scan_dir);
  ReconstructOptions options;
  options.stripe.method = method;
  r.cloud = reconstruct_scan(scan, r.sensor, options, &r.summary);
  return r;
}

// The truth's level heights sorted (the measurement sorts its levels by height), consecutive
// differences.
std::vector<double> true_jumps_by_height(const Json& truth) {
  std::vector<double> heights;
  for (const auto& level : truth.at("artefact").at("levels"))
    heights.push_back(level.at("height_mm").get<double>());
  std::sort(heights.begin(), heights.end());
  std::vector<double> jumps;
  for (std::size_t k = 0; k + 1 < heights.size(); ++k) jumps.push_back(heights[k + 1] - heights[k]);
  return jumps;
}

void expect_step_heights_match_truth(const Reconstruction& r, const std::string& label) {
  const StepHeightSummary steps = measure_step_heights(r.cloud.xyz);
  const std::vector<double> jumps = true_jumps_by_height(r.truth);
  ASSERT_EQ(steps.jumps.size(), jumps.size()) << label;
  for (std::size_t k = 0; k < jumps.size(); ++k) {
    const double truth = jumps[k];
    const double err = steps.jumps[k].height_mm - truth;
    EXPECT_LT(std::abs(err), kStepHeightTolMm)
        << label << " step " << k + 1 << ": measured " << steps.jumps[k].height_mm * 1e3
        << " um, truth " << truth * 1e3 << " um";
    std::printf("[%s] step %zu: truth %.3f um, measured %.3f um, error %+.3f um (u_stat %.3f um)\n",
                label.c_str(), k + 1, truth * 1e3, steps.jumps[k].height_mm * 1e3, err * 1e3,
                steps.jumps[k].u_statistical_mm * 1e3);
  }
}

TEST(Accuracy, NoiseFreeFlatWithGaussFit) {
  const sim::SimConfig config = sim::preset_sim_config("flat_noise_free_16bit");
  ASSERT_EQ(config.artefact.type, sim::ArtefactType::kFlat);
  ASSERT_FALSE(config.photometry.noise);
  ASSERT_EQ(config.bit_depth, 16);
  const Reconstruction r =
      reconstruct(config, simulated_scan(config, 1, "flat"), StripeMethod::kGaussFit);
  ASSERT_GT(r.cloud.size(), 1000u);
  // Residual = height of each point above the true surface, in the artefact frame.
  const Eigen::Isometry3d artefact_from_scan = config.cam_from_artefact.inverse();
  const double bow = config.artefact.flat.bow_mm, radius = config.artefact.flat.radius_mm;
  double sum_sq = 0, worst = 0;
  for (const auto& p : r.cloud.xyz) {
    const Eigen::Vector3d q = artefact_from_scan * p;
    const double surface_z = bow * (1 - (q.x() * q.x() + q.y() * q.y()) / (radius * radius));
    const double residual = q.z() - surface_z;
    sum_sq += residual * residual;
    worst = std::max(worst, std::abs(residual));
  }
  const double rms = std::sqrt(sum_sq / static_cast<double>(r.cloud.size()));
  std::printf("[flat] %zu points, RMS residual to the true surface %.4f um, max %.4f um\n",
              r.cloud.size(), rms * 1e3, worst * 1e3);
  EXPECT_LT(rms, kFlatRmsTolMm);
}

class StepMasterAccuracy : public ::testing::TestWithParam<StripeMethod> {};

TEST_P(StepMasterAccuracy, DefaultScanStepHeightsWithinOneMicron) {
  const sim::SimConfig config = sim::default_sim_config();
  const Reconstruction r = reconstruct(config, simulated_scan(config, 1, "default"), GetParam());
  expect_step_heights_match_truth(r, "telecentric/" + to_string(GetParam()));
}

// Every point, mapped into the artefact frame with the true pose, lies on the true level at its
// x. This checks the mosaic (sign and direction of P_w = P_c - d_i n_d: a wrong sign moves
// points onto other levels, which the step heights alone would not see, as n_d lies in the
// level tops) and that the blind corners give missing data, not wrong points.
TEST(Accuracy, DefaultScanPointsLieOnTheTrueSurface) {
  // Points within this distance of an edge or of a blind corner's border may see a partly
  // occluded stripe (the sheet's 1/e² half-width is 10 µm); they are excluded from the
  // on-surface check.
  constexpr double kEdgeBandMm = 0.030;
  // On a level, away from edges: |z - h| below 1 µm for 99.5 % of the points (the noise is
  // ~0.35 µm rms, so 1 µm is ~3σ), and the median of the signed z - h (the systematic offset)
  // below 0.05 µm.
  constexpr double kPointTolMm = 1.0e-3;
  constexpr double kInsideFraction = 0.995;
  constexpr double kBiasTolMm = 0.05e-3;
  // Inside a blind corner (shrunk by the edge band) there is nothing to see: at most a few
  // noise detections may be accepted by the extractor (false-alarm rate at min_snr).
  constexpr std::size_t kMaxPointsInBlindCorners = 5;

  const sim::SimConfig config = sim::default_sim_config();
  const Reconstruction r =
      reconstruct(config, simulated_scan(config, 1, "default"), StripeMethod::kCentroid);
  const Json& art = r.truth.at("artefact");
  struct Level { double x0, x1, h; };
  std::vector<Level> levels;
  for (const auto& l : art.at("levels"))
    levels.push_back({l.at("x_min_mm").get<double>(), l.at("x_max_mm").get<double>(),
                      l.at("height_mm").get<double>()});
  std::vector<std::pair<double, double>> blind;
  for (const auto& e : art.at("edges"))
    blind.emplace_back(e.at("no_data_x_range_mm")[0].get<double>(),
                       e.at("no_data_x_range_mm")[1].get<double>());
  const Eigen::Isometry3d artefact_from_scan = config.cam_from_artefact.inverse();
  std::vector<double> dz_all;
  std::size_t in_blind = 0, outside = 0;
  for (const auto& p : r.cloud.xyz) {
    const Eigen::Vector3d q = artefact_from_scan * p;
    bool near_edge = false;
    for (const auto& [b0, b1] : blind) {
      if (q.x() > b0 + kEdgeBandMm && q.x() < b1 - kEdgeBandMm) ++in_blind;
      if (q.x() > b0 - kEdgeBandMm && q.x() < b1 + kEdgeBandMm) near_edge = true;
    }
    for (const auto& l : levels)
      if (std::abs(q.x() - l.x0) < kEdgeBandMm || std::abs(q.x() - l.x1) < kEdgeBandMm)
        near_edge = true;
    if (near_edge) continue;
    const Level* level = nullptr;
    for (const auto& l : levels)
      if (q.x() >= l.x0 && q.x() <= l.x1) level = &l;
    if (!level) continue;  // beyond the artefact's ends
    const double dz = q.z() - level->h;
    dz_all.push_back(dz);
    outside += std::abs(dz) > kPointTolMm;
  }
  ASSERT_GT(dz_all.size(), 100000u);
  std::nth_element(dz_all.begin(), dz_all.begin() + dz_all.size() / 2, dz_all.end());
  const double median = dz_all[dz_all.size() / 2];
  const double inside_fraction = 1.0 - static_cast<double>(outside) / dz_all.size();
  std::printf("[surface] %zu points checked: median z - h %+.4f um, %.4f %% within 1 um; "
              "%zu points inside blind corners\n",
              dz_all.size(), median * 1e3, 100 * inside_fraction, in_blind);
  EXPECT_LT(std::abs(median), kBiasTolMm);
  EXPECT_GT(inside_fraction, kInsideFraction);
  EXPECT_LE(in_blind, kMaxPointsInBlindCorners);
}

INSTANTIATE_TEST_SUITE_P(AllExtractors, StepMasterAccuracy,
                         ::testing::Values(StripeMethod::kCentroid, StripeMethod::kGaussFit,
                                           StripeMethod::kSteger),
                         [](const auto& info) { return to_string(info.param); });

TEST(Accuracy, PinholeStepMaster) {
  const sim::SimConfig config = sim::preset_sim_config("pinhole_step_master");
  const Reconstruction r =
      reconstruct(config, simulated_scan(config, 1, "pinhole"), StripeMethod::kCentroid);
  expect_step_heights_match_truth(r, "pinhole");
}

TEST(Accuracy, ScheimpflugStepMaster) {
  const sim::SimConfig config = sim::preset_sim_config("scheimpflug_step_master");
  const Reconstruction r =
      reconstruct(config, simulated_scan(config, 1, "scheimpflug"), StripeMethod::kCentroid);
  expect_step_heights_match_truth(r, "scheimpflug");
}

}  // namespace
}  // namespace tracemet
