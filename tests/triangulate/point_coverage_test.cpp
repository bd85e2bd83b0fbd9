// Coverage of the per-point random covariance (ctest label "accuracy", issue 4 acceptance):
// simulated scans reconstructed with the TRUE calibration, so only the stripe position and the
// stage reading err; the fraction of points whose error along the true surface normal is within
// 2σ (σ along that normal from the point's covariance) must be 0.93-0.97 (2σ of a normal
// distribution covers 0.9545). Golden values: the simulator's exact artefact surface.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "acquire/sim/sim_config.h"
#include "acquire/sim/virtual_scanner.h"
#include "core/json_reader.h"
#include "io/scan_dir.h"
#include "test_util.h"
#include "triangulate/reconstruct.h"

namespace tracemet {
namespace {

// Issue 4 acceptance band for the fraction of points with |error| <= 2σ.
constexpr double kMinCoverage = 0.93;
constexpr double kMaxCoverage = 0.97;
constexpr double kCoverageK = 2.0;

struct CoverageResult {
  std::size_t points = 0;
  std::size_t inside = 0;
  double mean_sigma_mm = 0;      // mean σ along the normal
  double rms_error_mm = 0;       // RMS of the normal error
  double mean_error_mm = 0;      // mean of the signed normal error (bias)
  double stage_share = 0;        // mean share of the stage term in σ²
  [[nodiscard]] double fraction() const { return static_cast<double>(inside) / points; }
};

// Accumulates one point: signed error `e` along the unit normal `n` (scan frame) with the
// point's random covariance `c` and the stage part `stage_var` of n·c·n.
void add_point(CoverageResult& r, double e, const Eigen::Vector3d& n, const Eigen::Matrix3d& c,
               double stage_var) {
  const double var = n.dot(c * n);
  const double sigma = std::sqrt(var);
  ++r.points;
  r.inside += std::abs(e) <= kCoverageK * sigma;
  r.mean_sigma_mm += sigma;
  r.rms_error_mm += e * e;
  r.mean_error_mm += e;
  r.stage_share += var > 0 ? stage_var / var : 0;
}

void finish(CoverageResult& r, const std::string& label) {
  ASSERT_GT(r.points, 0u);
  const double n = static_cast<double>(r.points);
  r.mean_sigma_mm /= n;
  r.rms_error_mm = std::sqrt(r.rms_error_mm / n);
  r.mean_error_mm /= n;
  r.stage_share /= n;
  std::printf("[%s] %zu points: |error| <= 2 sigma for %.4f (target 0.93-0.97); RMS error "
              "%.4f um, mean sigma %.4f um, bias %+.4f um, stage share of sigma^2 %.3f\n",
              label.c_str(), r.points, r.fraction(), r.rms_error_mm * 1e3,
              r.mean_sigma_mm * 1e3, r.mean_error_mm * 1e3, r.stage_share);
}

std::filesystem::path simulate(const sim::SimConfig& config, std::uint64_t seed) {
  const std::filesystem::path dir = test::scratch_dir() / "scan";
  const sim::SimSummary s = sim::simulate_scan(config, seed, dir);
  EXPECT_EQ(s.frames_with_stripe_at_roi_border, 0);
  EXPECT_EQ(s.saturated_pixels, 0);
  return dir;
}

PointCloud reconstruct_with_truth(const std::filesystem::path& dir, double stage_u_mm) {
  const SheetOfLightSensor truth = read_sensor_calibration((dir / "truth.json").string());
  ReconstructOptions options;
  options.stripe.method = StripeMethod::kCentroid;
  options.stage_position_u_mm = stage_u_mm;
  ReconstructSummary summary;
  PointCloud cloud = reconstruct_scan(ScanDirectory(dir), truth, options, &summary);
  EXPECT_TRUE(cloud.has_covariance());
  std::printf("median sigma of the stripe %.4f px, median sqrt(trace C) %.4f um\n",
              summary.median_sigma_px, summary.median_point_sigma_mm * 1e3);
  return cloud;
}

// The default step master (seed 000 system, realistic noise), reconstructed with the column
// centroid. Its level tops contain the stage direction, so a stage error moves a point within
// the surface: the coverage here is that of the stripe term.
TEST(PointCoverage, DefaultStepMasterStripeTerm) {
  // Points near an edge or a blind corner see a partly occluded sheet (accuracy_test.cpp).
  constexpr double kEdgeBandMm = 0.030;
  const sim::SimConfig config = sim::default_sim_config();
  const std::filesystem::path dir = simulate(config, test::seed_from_test_name());
  const PointCloud cloud = reconstruct_with_truth(dir, 0.0);
  const Json truth = read_json_file((dir / "truth.json").string());
  const Json& art = truth.at("artefact");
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
  const Eigen::Vector3d normal_in_scan = config.cam_from_artefact.linear().col(2);
  CoverageResult r;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d q = artefact_from_scan * cloud.xyz[i];
    bool near_edge = false;
    for (const auto& [b0, b1] : blind)
      near_edge = near_edge || (q.x() > b0 - kEdgeBandMm && q.x() < b1 + kEdgeBandMm);
    const Level* level = nullptr;
    for (const auto& l : levels) {
      near_edge = near_edge || std::abs(q.x() - l.x0) < kEdgeBandMm ||
                  std::abs(q.x() - l.x1) < kEdgeBandMm;
      if (q.x() >= l.x0 && q.x() <= l.x1) level = &l;
    }
    if (near_edge || !level) continue;
    add_point(r, q.z() - level->h, normal_in_scan, unpack_covariance(cloud.covariance_mm2[i]), 0.0);
  }
  finish(r, "step master, stripe term");
  EXPECT_GT(r.points, 100000u);
  EXPECT_GE(r.fraction(), kMinCoverage);
  EXPECT_LE(r.fraction(), kMaxCoverage);
}

// An optical flat tilted by 5° about its y axis, so that the stage direction has a component
// sin 5° along the surface normal, scanned with the default noise and a stage reading error of
// 3 µm (1σ): both random terms are visible along the normal.
TEST(PointCoverage, TiltedFlatStripeAndStageTerms) {
  constexpr double kTiltRad = 5.0 * 3.14159265358979323846 / 180.0;
  constexpr double kStageNoiseMm = 3e-3;
  sim::SimConfig config = sim::preset_sim_config("flat_noise_free_16bit");
  const sim::SimConfig noisy = sim::default_sim_config();
  config.bit_depth = noisy.bit_depth;
  config.photometry = noisy.photometry;
  config.cam_from_artefact.linear() =
      config.cam_from_artefact.linear() * Eigen::AngleAxisd(kTiltRad, Eigen::Vector3d::UnitY()).toRotationMatrix();
  config.stage.frames = 101;
  config.stage.start_mm = -1.0;
  config.stage.position_noise_mm = kStageNoiseMm;
  const std::filesystem::path dir = simulate(config, test::seed_from_test_name());
  const PointCloud cloud = reconstruct_with_truth(dir, kStageNoiseMm);
  const Eigen::Isometry3d artefact_from_scan = config.cam_from_artefact.inverse();
  const Eigen::Matrix3d scan_r_artefact = config.cam_from_artefact.linear();
  const double bow = config.artefact.flat.bow_mm, radius = config.artefact.flat.radius_mm;
  const Eigen::Vector3d& n_d = config.stage.direction;
  CoverageResult r;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d q = artefact_from_scan * cloud.xyz[i];
    if (q.head<2>().norm() > radius - 0.1) continue;  // the rim
    // z = bow·(1 − r²/R²): normal ∝ (−∂z/∂x, −∂z/∂y, 1), distance ≈ (z − z_s)·cos(slope).
    const double k = 2 * bow / (radius * radius);
    const Eigen::Vector3d normal_art = Eigen::Vector3d(k * q.x(), k * q.y(), 1.0).normalized();
    const double surface_z = bow * (1 - q.head<2>().squaredNorm() / (radius * radius));
    const double e = (q.z() - surface_z) * normal_art.z();
    const Eigen::Vector3d n = scan_r_artefact * normal_art;
    const double stage_var = kStageNoiseMm * kStageNoiseMm * n.dot(n_d) * n.dot(n_d);
    add_point(r, e, n, unpack_covariance(cloud.covariance_mm2[i]), stage_var);
  }
  finish(r, "tilted flat, stripe + stage terms");
  EXPECT_GT(r.points, 50000u);
  // The stage term is a substantial part of the variance (else this case tests nothing new).
  EXPECT_GT(r.stage_share, 0.2);
  EXPECT_GE(r.fraction(), kMinCoverage);
  EXPECT_LE(r.fraction(), kMaxCoverage);
}

}  // namespace
}  // namespace tracemet
