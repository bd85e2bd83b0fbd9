// Frame rendering of the virtual scanner: determinism, Lambertian falloff, saturation, the
// blind corner as missing data, and the stripe staying inside the ROI of every preset.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "acquire/sim/artefact_mesh.h"
#include "acquire/sim/artefact_step_master.h"
#include "acquire/sim/renderer.h"
#include "acquire/sim/sim_config.h"
#include "geometry/mesh_shapes.h"
#include "test_util.h"

namespace tracemet::sim {
namespace {

bool same_bytes(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int r = 0; r < a.rows; ++r)
    if (std::memcmp(a.ptr(r), b.ptr(r), a.cols * a.elemSize()) != 0) return false;
  return true;
}

// A smaller ROI of the default config (same geometry) keeps the tests fast.
SimConfig small_default(int width = 256) {
  SimConfig c = default_sim_config();
  c.roi.x += (c.roi.width - width) / 2;
  c.roi.width = width;
  return c;
}

TEST(Render, SameSeedSameBytesOtherSeedOtherBytes) {
  const SimConfig c = small_default();
  const auto artefact = make_artefact(c.artefact);
  const FrameRenderer renderer(c, *artefact);
  const std::uint64_t seed = test::seed_from_test_name();
  Rng a(frame_seed(seed, 3)), b(frame_seed(seed, 3)), other(frame_seed(seed + 1, 3));
  const RenderedFrame fa = renderer.render(0.6, a);
  const RenderedFrame fb = renderer.render(0.6, b);
  const RenderedFrame fo = renderer.render(0.6, other);
  EXPECT_TRUE(same_bytes(fa.image, fb.image));
  EXPECT_FALSE(same_bytes(fa.image, fo.image));
  // A second renderer (fresh ray cache) gives the same bytes too.
  Rng c2(frame_seed(seed, 3));
  EXPECT_TRUE(same_bytes(render_frame(c, *artefact, 0.6, c2).image, fa.image));
  EXPECT_GT(fa.lit_pixels, 0);
  EXPECT_NE(frame_seed(seed, 0), frame_seed(seed, 1));
}

TEST(Render, NoiseMatchesThePhotometryOfTheConfig) {
  // Background pixels: mean = ambient, σ² = ambient (shot) + read² electrons, in DN.
  const SimConfig c = small_default();
  const auto artefact = make_artefact(c.artefact);
  Rng rng(test::seed_from_test_name());
  const RenderedFrame f = render_frame(c, *artefact, 0.6, rng);
  const auto& p = c.photometry;
  double sum = 0, sum2 = 0;
  int n = 0;
  for (int r = 0; r < 20; ++r) {  // rows far above the stripe
    for (int col = 0; col < f.image.cols; ++col) {
      const double v = f.image.at<std::uint8_t>(r, col);
      sum += v;
      sum2 += v * v;
      ++n;
    }
  }
  const double mean = sum / n, var = sum2 / n - mean * mean;
  const double expected_mean = p.ambient_electrons * p.dn_per_electron;
  const double expected_var =
      (p.ambient_electrons + p.read_noise_electrons * p.read_noise_electrons) * p.dn_per_electron *
          p.dn_per_electron +
      1.0 / 12.0;  // + quantisation
  // 5120 samples: standard error of the mean 0.02 DN, of the variance ~3 %; bounds ~5σ.
  EXPECT_NEAR(mean, expected_mean, 0.12);
  EXPECT_NEAR(var / expected_var, 1.0, 0.15);
}

TEST(Render, SaturationIsFlaggedAndClipped) {
  SimConfig c = small_default();
  const auto artefact = make_artefact(c.artefact);
  Rng rng(test::seed_from_test_name());
  const RenderedFrame normal = render_frame(c, *artefact, 0.6, rng);
  EXPECT_EQ(normal.saturated_pixels, 0);
  double max_v = 0;
  cv::minMaxLoc(normal.image, nullptr, &max_v);
  EXPECT_LT(max_v, 255);
  EXPECT_GT(max_v, 100);                // the stripe peak (~160 DN after pixel integration)
  c.photometry.peak_electrons = 40000;  // 4x the full well
  const RenderedFrame hot = render_frame(c, *artefact, 0.6, rng);
  EXPECT_GT(hot.saturated_pixels, c.roi.width);  // at least one clipped pixel per column
  cv::minMaxLoc(hot.image, nullptr, &max_v);
  EXPECT_EQ(max_v, 255);
}

TEST(Render, LambertianFalloffFollowsTheCosineOfIncidence) {
  // Rotating the light direction inside the sheet leaves the stripe geometry unchanged and
  // scales the irradiance by cos θ_i (seed 004 eq 3.10).
  SimConfig c = preset_sim_config("flat_noise_free_16bit");
  c.artefact.flat.bow_mm = 0.0;
  c.roi.x += 384;
  c.roi.width = 256;
  const auto artefact = make_artefact(c.artefact);
  const Eigen::Vector3d n_surface = c.cam_from_artefact.linear().col(2);
  const Eigen::Vector3d l0 = c.laser.direction;
  const Eigen::Vector3d side = c.laser.plane.normal.cross(l0);
  auto column_sums = [&](const Eigen::Vector3d& l) {
    SimConfig cc = c;
    cc.laser.direction = l.normalized();
    const cv::Mat m = FrameRenderer(cc, *artefact).mean_electrons(0.0);
    cv::Mat sums;
    cv::reduce(m, sums, 0, cv::REDUCE_SUM, CV_64F);
    return sums;
  };
  const cv::Mat s0 = column_sums(l0);
  const double beta = 50.0 * M_PI / 180.0;
  const Eigen::Vector3d l1 = std::cos(beta) * l0 + std::sin(beta) * side;
  const cv::Mat s1 = column_sums(l1);
  const double expected = (-n_surface.dot(l1.normalized())) / (-n_surface.dot(l0));
  EXPECT_NEAR(expected, std::cos(beta), 0.02);  // l0 is ~1° from the normal
  // Same sample points, only the factor changes: equal to rounding.
  constexpr double kRatioTol = 1e-12;
  for (int col = 0; col < s0.cols; ++col) {
    ASSERT_GT(s0.at<double>(0, col), 0.0);
    EXPECT_NEAR(s1.at<double>(0, col) / s0.at<double>(0, col), expected, kRatioTol);
  }
  // Light arriving from behind the surface (θ_i > 90°): no signal at all.
  const Eigen::Vector3d back = std::cos(2.2) * l0 + std::sin(2.2) * side;
  ASSERT_GT(n_surface.dot(back.normalized()), 0.0);
  EXPECT_EQ(cv::sum(column_sums(back))[0], 0.0);
}

// Column band of the default ROI that sees the laser line on `level` at artefact x = `x` for
// |y| <= half_band_mm, and the stage reading that puts the sheet there.
struct Band {
  double reading = 0;
  int col_min = 0, col_max = 0;
};
Band laser_band(const SimConfig& c, const StepMaster::Level& level, double x, double half_band_mm) {
  Band b;
  b.reading = reading_through(c, {x, 0.0, level.height_mm});
  Eigen::Isometry3d cam_from_artefact = c.cam_from_artefact;
  cam_from_artefact.translation() += b.reading * c.stage.direction;
  double u_lo = 1e9, u_hi = -1e9;
  for (double y : {-half_band_mm, half_band_mm}) {
    const auto uv = project(c.camera, cam_from_artefact * Eigen::Vector3d(x, y, level.height_mm));
    u_lo = std::min(u_lo, uv->x());
    u_hi = std::max(u_hi, uv->x());
  }
  b.col_min = std::max(0, static_cast<int>(std::ceil(u_lo)) - c.roi.x);
  b.col_max = std::min(c.roi.width - 1, static_cast<int>(std::floor(u_hi)) - c.roi.x);
  return b;
}

TEST(Render, BlindCornerOfThe300umStepIsMissingData) {
  // D = H tan α = 0.3 mm × tan 29.9° ≈ 0.17 mm on level 3 before the rising wall of level 4
  // (seed 000 eq 1): with the sheet there, no pixel of the columns that would see it may rise
  // above the background; 0.04 mm before the corner the stripe is there at full strength.
  const SimConfig c = default_sim_config();
  const auto artefact = make_artefact(c.artefact);
  const auto& master = dynamic_cast<const StepMaster&>(*artefact);
  const auto& l3 = master.levels()[3];
  const auto& l4 = master.levels()[4];
  const Eigen::Vector3d view = c.cam_from_artefact.linear().transpose() * Eigen::Vector3d::UnitZ();
  const double blind = (l4.height_mm - l3.height_mm) * view.x() / view.z();
  EXPECT_NEAR(blind, 0.3 * std::tan(29.9 * M_PI / 180), 0.003);
  const FrameRenderer renderer(c, *artefact);
  const auto& p = c.photometry;
  const double bg = p.ambient_electrons * p.dn_per_electron;
  const double sigma =
      std::sqrt(p.ambient_electrons + p.read_noise_electrons * p.read_noise_electrons) *
      p.dn_per_electron;
  constexpr double kNoiseSigmas = 7.0;  // max of ~60000 background pixels is ~4.5σ
  Rng rng(test::seed_from_test_name());

  auto band_max = [&](const Band& band) {
    const RenderedFrame f = renderer.render(band.reading, rng);
    double max_v = 0;
    cv::minMaxLoc(f.image.colRange(band.col_min, band.col_max + 1), nullptr, &max_v);
    return max_v;
  };
  // ±1 mm of y: the sheet's 0.9° slant moves the line by ±0.016 mm in x, well inside D/2.
  const Band hidden = laser_band(c, l3, l4.x_min_mm - 0.5 * blind, 1.0);
  ASSERT_GT(hidden.col_max - hidden.col_min, 200);
  EXPECT_LT(band_max(hidden), bg + kNoiseSigmas * sigma)
      << "the stripe must be absent in the blind corner, not imaged elsewhere";
  const Band visible = laser_band(c, l3, l4.x_min_mm - blind - 0.04, 1.0);
  EXPECT_GT(band_max(visible), 100.0);
}

TEST(Render, StripeStaysInsideTheRoiOfEveryPreset) {
  constexpr int kMarginRows = 8;
  for (const std::string& name : preset_names()) {
    const SimConfig c = preset_sim_config(name);
    const auto artefact = make_artefact(c.artefact);
    const FrameRenderer renderer(c, *artefact);
    const ScanPlan plan = plan_scan(c, *artefact);
    // Readings and the lit pixels each must show: the artefacts under the whole line light more
    // pixels than the ROI is wide (a stripe at least a pixel thick across it). The line of a
    // ball bar or a sphere is empty beside its balls: the frames through the ball centres must
    // light more than the ball's chord, 2r·m pixels; the other frames are checked for rows only.
    std::vector<std::pair<double, int>> readings;
    const bool ball_bar = c.artefact.type == ArtefactType::kBallBar;
    const bool sphere = c.artefact.type == ArtefactType::kSphere;
    for (int frame : {0, plan.frames / 4, plan.frames / 2, 3 * plan.frames / 4, plan.frames - 1})
      readings.emplace_back(plan.position_mm(frame), ball_bar || sphere ? 0 : c.roi.width);
    if (ball_bar || sphere) {
      const double radius_mm = ball_bar ? c.artefact.ball_bar.radius_mm : c.artefact.sphere.radius_mm;
      const int chord_px = static_cast<int>(2.0 * radius_mm * c.camera.params[0]);
      const std::vector<Eigen::Vector3d> centres =
          ball_bar ? std::vector<Eigen::Vector3d>{c.artefact.ball_bar.centre_a_mm,
                                                  c.artefact.ball_bar.centre_b_mm}
                   : std::vector<Eigen::Vector3d>{
                         Eigen::Vector3d(0.0, 0.0, c.artefact.sphere.centre_z_mm)};
      for (const Eigen::Vector3d& centre : centres)
        readings.emplace_back(reading_through(c, centre), chord_px);
    }
    int row_min = c.roi.height, row_max = -1;
    for (const auto& [reading, min_lit] : readings) {
      const cv::Mat m = renderer.mean_electrons(reading);
      int lit = 0;
      for (int r = 0; r < m.rows; ++r) {
        for (int col = 0; col < m.cols; ++col) {
          if (m.at<double>(r, col) - c.photometry.ambient_electrons >
              1e-3 * c.photometry.peak_electrons) {
            row_min = std::min(row_min, r);
            row_max = std::max(row_max, r);
            ++lit;
          }
        }
      }
      if (min_lit > 0) {
        EXPECT_GT(lit, min_lit) << name << " reading " << reading;
      }
    }
    EXPECT_GE(row_min, kMarginRows) << name;
    EXPECT_LT(row_max, c.roi.height - kMarginRows) << name;
    std::cout << name << ": stripe rows " << row_min << ".." << row_max << " of " << c.roi.height
              << "\n";
  }
}

TEST(Render, TwelveBitFramesUseSixteenBitStorageClippedAt4095) {
  SimConfig c = small_default();
  c.bit_depth = 12;
  c.photometry.dn_per_electron = 4095.0 / c.photometry.full_well_electrons;
  c.photometry.peak_electrons = 30000;  // saturating
  const auto artefact = make_artefact(c.artefact);
  Rng rng(test::seed_from_test_name());
  const RenderedFrame f = render_frame(c, *artefact, 0.6, rng);
  ASSERT_EQ(f.image.type(), CV_16UC1);
  double max_v = 0;
  cv::minMaxLoc(f.image, nullptr, &max_v);
  EXPECT_EQ(max_v, 4095);
  EXPECT_GT(f.saturated_pixels, 0);
}

TEST(Render, MeshOfTheStepMasterRendersLikeTheAnalyticOne) {
  // The same staircase as five closed box meshes (their union; inner faces are hidden by the
  // first-hit rule) through the CGAL path: identical expected images up to rounding.
  SimConfig c = small_default(128);
  const auto analytic = make_artefact(c.artefact);
  const auto& master = dynamic_cast<const StepMaster&>(*analytic);
  TriangleMesh boxes;
  for (const auto& l : master.levels()) {
    const TriangleMesh b = make_box_mesh({l.x_min_mm, -5.0, -2.0}, {l.x_max_mm, 5.0, l.height_mm});
    const int offset = static_cast<int>(boxes.vertices.size());
    boxes.vertices.insert(boxes.vertices.end(), b.vertices.begin(), b.vertices.end());
    for (auto f : b.faces) boxes.faces.push_back({f[0] + offset, f[1] + offset, f[2] + offset});
  }
  const MeshArtefact mesh(boxes);
  constexpr double kElectronTol = 1e-6;  // of a 7000 e- peak: rounding of the hit points
  for (double x : {0.25, 0.98, 1.9}) {   // a level, near the 50 µm edge, in the blind corner
    const double reading = reading_through(c, {x, 0.0, 0.0});
    const cv::Mat a = FrameRenderer(c, *analytic).mean_electrons(reading);
    const cv::Mat m = FrameRenderer(c, mesh).mean_electrons(reading);
    double max_diff = 0;
    cv::minMaxLoc(cv::abs(a - m), nullptr, &max_diff);
    EXPECT_LT(max_diff, kElectronTol) << "x = " << x;
  }
}

TEST(Render, LaserShadowOfASphereOnItsPlateIsDark) {
  // Light tilted 50° inside the sheet: the ball (r = 1 mm on the plate) shadows a stretch of the
  // sheet's line on the plate. Points are classified analytically (distance of the ray towards
  // the laser from the ball's centre) and checked in the rendered, noise-free image.
  SimConfig c = small_default(1024);
  c.artefact.type = ArtefactType::kSphere;
  c.artefact.id = "ball";
  c.artefact.sphere = SphereParams{1.0, 1.0, 6.0, 2.0};
  c.cam_from_artefact.translation().setZero();  // plate top through the camera origin
  const Eigen::Vector3d side = c.laser.plane.normal.cross(c.laser.direction);
  const double beta = 50.0 * M_PI / 180.0;
  c.laser.direction = (std::cos(beta) * c.laser.direction + std::sin(beta) * side).normalized();
  const auto artefact = make_artefact(c.artefact);
  const double reading = reading_through(c, {0.0, 0.0, 0.0});
  const cv::Mat mean = FrameRenderer(c, *artefact).mean_electrons(reading);
  Eigen::Isometry3d cam_from_artefact = c.cam_from_artefact;
  cam_from_artefact.translation() += reading * c.stage.direction;
  const Eigen::Matrix3d r_t = cam_from_artefact.linear().transpose();
  const Eigen::Vector3d l = r_t * c.laser.direction;
  const Eigen::Vector3d view = r_t * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d n = r_t * c.laser.plane.normal;
  const double off = c.laser.plane.normal.dot(cam_from_artefact.translation()) + c.laser.plane.d;
  const Eigen::Vector3d centre(0, 0, 1.0);
  auto line_dist = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& d) {
    const Eigen::Vector3d q = centre - p;
    return q.dot(d) > 0 ? (q - q.dot(d) * d).norm() : q.norm();
  };
  int shadowed = 0, lit = 0;
  for (double y = -4.0; y <= 4.0; y += 0.05) {
    // Point of the plate top on the sheet: n·(x, y, 0) + off = 0.
    const Eigen::Vector3d p((-off - n.y() * y) / n.x(), y, 0.0);
    if (line_dist(p, -view) < 1.1) continue;  // hidden from the camera by the ball
    const double to_laser = line_dist(p, -l);
    if (std::abs(to_laser - 1.0) < 0.1) continue;  // penumbra of the sampling: skip
    const auto uv = project(c.camera, cam_from_artefact * p);
    const int col = static_cast<int>(std::lround(uv->x())) - c.roi.x;
    const int row = static_cast<int>(std::lround(uv->y())) - c.roi.y;
    if (col < 0 || col >= c.roi.width || row < 1 || row + 1 >= c.roi.height) continue;
    const double signal = std::max({mean.at<double>(row - 1, col), mean.at<double>(row, col),
                                    mean.at<double>(row + 1, col)}) -
                          c.photometry.ambient_electrons;
    if (to_laser < 1.0) {
      ++shadowed;
      EXPECT_EQ(signal, 0.0) << "y = " << y << " lies in the laser shadow of the ball";
    } else {
      ++lit;
      EXPECT_GT(signal, 0.3 * c.photometry.peak_electrons * -l.z()) << "y = " << y;
    }
  }
  EXPECT_GT(shadowed, 20);
  EXPECT_GT(lit, 40);
}

}  // namespace
}  // namespace tracemet::sim
