// Deviation analysis against a CAD mesh (evaluate/deviation.h). Golden values: the bump and the
// dent put into the simulated part, and the exact box geometry.
#include "evaluate/deviation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "core/file_util.h"
#include "evaluate/align.h"
#include "evaluate/deviation_map.h"
#include "geometry/mesh_shapes.h"
#include "test_util.h"

namespace tracemet {
namespace {

using Eigen::Vector3d;

// The made part (scan_with_bump_and_dent): its bump and dent and their centres.
constexpr double kBumpMm = 0.040, kDentMm = -0.030;
constexpr double kBumpXMm = 20.0, kDentXMm = 60.0;
constexpr double kNoiseMm = 0.002;  // the scan noise σ
// Every one of the ~9000 points' noise within 5σ (P(any beyond) ≈ 0.5 % for normal noise; the
// seed is fixed).
constexpr double kPointNoiseSigmas = 5.0;
// The extremes are the bump's top / the dent's bottom plus the largest noise among the ~30
// points that sample them within 0.1 µm (0.5 mm grid, σ = 4 mm): ~2-3σ.
constexpr double kExtremeNoiseSigmas = 3.5;
// The extreme point lies within this of the bump's / dent's centre (the noise moves the arg max
// among the points near the top, whose height is within ~3σ of it up to ~2 mm away).
constexpr double kExtremeLocationMm = 2.0;
// Exact arithmetic of the same formula (u of a point with an exact pose is its own σ).
constexpr double kExactMm = 1e-12;
// After ICP from a 2 mrad / 60 µm start the extremes keep their values within 8 µm (4σ of the
// noise; the robust loss keeps the bump and dent out of the pose).
constexpr double kAlignedExtremeToleranceMm = 0.008;

// The "made" part: the CAD box 80 × 60 × 20 mm, whose top face has a Gaussian bump of +40 µm
// at (20, 30) and a dent of −30 µm at (60, 30) (σ 4 mm), measured with 2 µm noise on a grid of
// the top face. The CAD is the nominal box.
struct BumpDentScan {
  std::vector<Vector3d> points;
  std::vector<double> form_mm;  // the true deviation of each point (bump/dent, no noise)
};
BumpDentScan scan_with_bump_and_dent(Rng& rng, double noise_mm) {
  BumpDentScan s;
  for (double x = 1.0; x < 79.0; x += 0.5)
    for (double y = 1.0; y < 59.0; y += 0.5) {
      const double bump =
          kBumpMm * std::exp(-((x - kBumpXMm) * (x - kBumpXMm) + (y - 30) * (y - 30)) / 32.0);
      const double dent =
          kDentMm * std::exp(-((x - kDentXMm) * (x - kDentXMm) + (y - 30) * (y - 30)) / 32.0);
      s.form_mm.push_back(bump + dent);
      s.points.push_back({x, y, 20.0 + bump + dent + noise_mm * rng.normal()});
    }
  return s;
}

cv::Mat decode_png(const std::string& png) {
  const std::vector<unsigned char> bytes(png.begin(), png.end());
  return cv::imdecode(bytes, cv::IMREAD_COLOR);
}

TEST(Deviation, BumpIsPositiveAndDentNegative) {
  Rng rng(test::seed_from_test_name());
  const MeshDistance cad(make_box_mesh({0, 0, 0}, {80, 60, 20}));
  const BumpDentScan scan = scan_with_bump_and_dent(rng, kNoiseMm);
  std::vector<Eigen::Matrix3d> cov(scan.points.size(),
                                   Eigen::Matrix3d::Identity() * kNoiseMm * kNoiseMm);
  DeviationOptions o;
  o.tolerance = ToleranceZone::symmetric(0.05);
  const DeviationResult r = analyse_deviations(scan.points, cov, cad, Matrix6d::Zero(),
                                               Vector3d::Zero(), nullptr, o);
  ASSERT_EQ(r.unmatched, 0u);
  // Every point's deviation equals its true form within 5σ of the noise.
  double worst = 0.0;
  for (std::size_t i = 0; i < scan.points.size(); ++i)
    worst = std::max(worst, std::abs(r.deviation_mm[i] - scan.form_mm[i]));
  EXPECT_LT(worst, kPointNoiseSigmas * kNoiseMm);
  // The bump top is the maximum (+40 µm), the dent bottom the minimum (−30 µm).
  EXPECT_NEAR(r.overall.max_mm, kBumpMm, kExtremeNoiseSigmas * kNoiseMm);
  EXPECT_NEAR(r.overall.min_mm, kDentMm, kExtremeNoiseSigmas * kNoiseMm);
  EXPECT_NEAR(scan.points[r.overall.index_max].x(), kBumpXMm, kExtremeLocationMm);
  EXPECT_NEAR(scan.points[r.overall.index_min].x(), kDentXMm, kExtremeLocationMm);
  EXPECT_NEAR(r.overall.u_max_mm, kNoiseMm, kExactMm);  // the point term alone (pose exact)
  // ±50 µm: both extremes are inside by more than U = 4 µm: pass.
  ASSERT_TRUE(r.overall.verdict.has_value());
  EXPECT_EQ(*r.overall.verdict, Verdict::kPass);
  EXPECT_DOUBLE_EQ(r.overall.fraction_within_tolerance, 1.0);
  // [−50, +35] µm: the bump (40 ± 4 µm) is out (fail); the dent (−30 µm, its noisiest point
  // down to ~−37 µm, ± 4 µm) is in (pass).
  o.tolerance = ToleranceZone{-0.050, 0.035};
  const DeviationResult tight = analyse_deviations(scan.points, cov, cad, Matrix6d::Zero(),
                                                   Vector3d::Zero(), nullptr, o);
  EXPECT_EQ(*tight.overall.verdict, Verdict::kFail);
  EXPECT_EQ(tight.overall.max_decision->verdict, Verdict::kFail);
  EXPECT_EQ(tight.overall.min_decision->verdict, Verdict::kPass);
  // Histogram: every point counted once.
  std::size_t counted = tight.histogram.below + tight.histogram.above;
  for (std::size_t c : tight.histogram.counts) counted += c;
  EXPECT_EQ(counted, scan.points.size());
}

// The same after ICP from a slightly wrong pose, with the pose covariance in the uncertainties:
// the alignment must not absorb the bump and dent (robust loss), the signs stay right.
TEST(Deviation, SignsSurviveTheAlignment) {
  Rng rng(test::seed_from_test_name());
  const TriangleMesh box = make_box_mesh({0, 0, 0}, {80, 60, 20});
  const MeshDistance cad(box);
  BumpDentScan scan = scan_with_bump_and_dent(rng, kNoiseMm);
  // Add the side walls so that the pose is determined in all six directions.
  for (double z = 1.0; z < 19.0; z += 0.5)
    for (double t = 1.0; t < 79.0; t += 1.0) {
      scan.points.push_back({t, kNoiseMm * rng.normal(), z});
      scan.points.push_back({kNoiseMm * rng.normal(), std::min(t, 59.0), z});
    }
  Eigen::Isometry3d start = Eigen::Isometry3d::Identity();
  start.linear() = Eigen::AngleAxisd(0.002, Vector3d(1, 1, 0).normalized()).toRotationMatrix();
  start.translation() = Vector3d(0.05, -0.03, 0.02);
  std::vector<Vector3d> moved;
  for (const Vector3d& p : scan.points) moved.push_back(start.inverse() * p);
  const IcpResult icp = align_icp(moved, cad, Eigen::Isometry3d::Identity());
  ASSERT_TRUE(icp.summary.converged);
  std::vector<Vector3d> in_cad;
  for (const Vector3d& p : moved) in_cad.push_back(icp.cad_from_scan * p);
  const DeviationResult r = analyse_deviations(in_cad, {}, cad, icp.summary.covariance,
                                               icp.summary.covariance_centre_mm, nullptr, {});
  EXPECT_NEAR(r.overall.max_mm, kBumpMm, kAlignedExtremeToleranceMm);
  EXPECT_NEAR(r.overall.min_mm, kDentMm, kAlignedExtremeToleranceMm);
  EXPECT_NEAR(in_cad[r.overall.index_max].x(), kBumpXMm, kExtremeLocationMm);
  EXPECT_NEAR(in_cad[r.overall.index_min].x(), kDentXMm, kExtremeLocationMm);
  EXPECT_GT(r.overall.u_max_mm, 0.0);
  EXPECT_FALSE(r.warnings.empty());  // no per-point covariance given: said so
}

TEST(Deviation, RegionsGetTheirOwnStatistics) {
  Rng rng(test::seed_from_test_name());
  const TriangleMesh box = make_box_mesh({0, 0, 0}, {80, 60, 20});
  const MeshDistance cad(box);
  const BumpDentScan scan = scan_with_bump_and_dent(rng, 0.0);
  // Region "top" = the two top triangles (z = 20), "rest" = the others.
  CadRegions regions;
  regions.names = {"top", "rest"};
  for (const auto& f : box.faces) {
    const bool top = box.vertices[f[0]].z() == 20 && box.vertices[f[1]].z() == 20 &&
                     box.vertices[f[2]].z() == 20;
    regions.face_region.push_back(top ? 0 : 1);
  }
  const DeviationResult r = analyse_deviations(scan.points, {}, cad, Matrix6d::Zero(),
                                               Vector3d::Zero(), &regions, {});
  ASSERT_EQ(r.regions.size(), 2u);
  EXPECT_EQ(r.regions[0].points, scan.points.size());
  ASSERT_TRUE(r.regions[0].statistics.has_value());
  EXPECT_EQ(r.regions[0].statistics->points, scan.points.size());
  EXPECT_NEAR(r.regions[0].statistics->max_mm, r.overall.max_mm, kExactMm);
  EXPECT_TRUE(r.regions[0].no_statistics_reason.empty());
  // "rest" has no point: no statistics (zeros would read as a perfect region), a reason, a
  // warning, and null in the JSON.
  EXPECT_EQ(r.regions[1].points, 0u);
  EXPECT_FALSE(r.regions[1].statistics.has_value());
  EXPECT_NE(r.regions[1].no_statistics_reason.find("no matched scan point"), std::string::npos);
  bool warned = false;
  for (const std::string& w : r.warnings) warned |= w.find("region 'rest'") != std::string::npos;
  EXPECT_TRUE(warned);
  const Json j = to_json(r);
  EXPECT_TRUE(j.at("regions").at(1).at("statistics").is_null());
  EXPECT_EQ(j.at("regions").at(1).at("no_statistics_reason"), r.regions[1].no_statistics_reason);
  EXPECT_TRUE(j.at("regions").at(0).at("no_statistics_reason").is_null());
  CadRegions short_table = regions;
  short_table.face_region.pop_back();
  EXPECT_THROW((void)analyse_deviations(scan.points, {}, cad, Matrix6d::Zero(), Vector3d::Zero(),
                                        &short_table, {}),
               InputError);
}

// The colour map: a PNG whose pixels at the bump are red and at the dent blue (the projection
// is face-on: the top face is the plane of least spread), with the legend beside the plot.
// The noise-free bump-and-dent scan, its deviations, and map options looking down onto the top
// face with the bump at the top of the colour range.
struct BumpDentMap {
  BumpDentScan scan;
  DeviationResult deviations;
  DeviationMapOptions options;
};
BumpDentMap bump_dent_map(Rng& rng) {
  BumpDentMap m;
  const MeshDistance cad(make_box_mesh({0, 0, 0}, {80, 60, 20}));
  m.scan = scan_with_bump_and_dent(rng, 0.0);
  m.deviations = analyse_deviations(m.scan.points, {}, cad, Matrix6d::Zero(), Vector3d::Zero(),
                                    nullptr, {});
  m.options.range_mm = kBumpMm;
  m.options.view_direction = Vector3d(0, 0, -1);
  return m;
}

TEST(DeviationMap, BumpIsRedAndDentIsBlue) {
  Rng rng(test::seed_from_test_name());
  const BumpDentMap m = bump_dent_map(rng);
  const BumpDentScan& scan = m.scan;
  const DeviationResult& r = m.deviations;
  DeviationMapOptions o = m.options;
  o.title = "bump and dent";
  const std::string png = render_deviation_map_png(scan.points, r.deviation_mm, o);
  // Also written, atomically, for a look (build/test-scratch/DeviationMap.*/map.png).
  const auto path = test::scratch_dir() / "map.png";
  write_deviation_map(path.string(), scan.points, r.deviation_mm, o);
  EXPECT_EQ(read_file(path.string()), png);
  const cv::Mat image = decode_png(png);
  ASSERT_FALSE(image.empty());
  EXPECT_GT(image.cols, o.width_px);  // plot + legend
  const Eigen::Vector3i full_red = deviation_colour_bgr(1.0), white = deviation_colour_bgr(0.0);
  EXPECT_EQ(full_red, Eigen::Vector3i(43, 24, 178));  // ColorBrewer RdBu's darkest red
  EXPECT_EQ(white, Eigen::Vector3i(247, 247, 247));
  EXPECT_THROW((void)render_deviation_map_png(scan.points, {1.0}, o), InputError);
}

// The colour at the bump's and the dent's own pixels: the pixels where the points near the bump
// (dent) are drawn are found by drawing the same points with those points' deviations unknown
// (grey, and the projection depends on the points only); in the real map those pixels must be
// the positive (red) end of the diverging map for the bump and the negative (blue) end for the
// dent. A sign flip anywhere between the deviation and the pixel swaps them.
TEST(DeviationMap, BumpPixelsAreThePositiveEndAndDentPixelsTheNegativeEnd) {
  Rng rng(test::seed_from_test_name());
  const BumpDentMap m = bump_dent_map(rng);
  const BumpDentScan& scan = m.scan;
  const DeviationResult& r = m.deviations;
  const DeviationMapOptions& o = m.options;
  const cv::Mat map = decode_png(render_deviation_map_png(scan.points, r.deviation_mm, o));
  // Points within 1.5 mm of a centre: |deviation| >= 93 % of the peak, i.e. t >= 0.93 at the
  // bump (BGR ≈ (51, 40, 186): R − B ≈ 135) and t <= −0.70 at the dent (BGR ≈ (193, 142, 75):
  // B − R ≈ 118) on the map's scale; a flipped sign gives the opposite difference.
  constexpr double kNearCentreMm = 1.5;
  constexpr int kSignColourMargin = 80;
  constexpr int kMinMaskPixels = 100;  // the discs of ~28 points cover far more
  constexpr unsigned char kUnknownGrey = 160;  // deviation_map.h: unmatched points are grey
  for (const double centre_x : {kBumpXMm, kDentXMm}) {
    std::vector<double> masked = r.deviation_mm;
    for (std::size_t i = 0; i < scan.points.size(); ++i)
      if ((scan.points[i].head<2>() - Eigen::Vector2d(centre_x, 30)).norm() < kNearCentreMm)
        masked[i] = std::numeric_limits<double>::quiet_NaN();
    const cv::Mat mask = decode_png(render_deviation_map_png(scan.points, masked, o));
    ASSERT_EQ(mask.size(), map.size());
    const bool bump = centre_x == kBumpXMm;
    int pixels = 0;
    for (int y = 0; y < mask.rows; ++y)
      for (int x = 0; x < o.width_px; ++x) {
        const cv::Vec3b m = mask.at<cv::Vec3b>(y, x);
        if (m[0] != kUnknownGrey || m[1] != kUnknownGrey || m[2] != kUnknownGrey) continue;
        ++pixels;
        const cv::Vec3b p = map.at<cv::Vec3b>(y, x);
        const int red_minus_blue = static_cast<int>(p[2]) - static_cast<int>(p[0]);
        if (bump)
          ASSERT_GT(red_minus_blue, kSignColourMargin) << "bump pixel (" << x << ", " << y << ")";
        else
          ASSERT_LT(red_minus_blue, -kSignColourMargin) << "dent pixel (" << x << ", " << y << ")";
      }
    EXPECT_GT(pixels, kMinMaskPixels) << (bump ? "bump" : "dent");
  }
}

}  // namespace
}  // namespace tracemet
