// Deviation analysis against a CAD mesh (evaluate/deviation.h). Golden values: the bump and the
// dent put into the simulated part, and the exact box geometry.
#include "evaluate/deviation.h"

#include <gtest/gtest.h>

#include <cmath>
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
      const double bump = 0.040 * std::exp(-((x - 20) * (x - 20) + (y - 30) * (y - 30)) / 32.0);
      const double dent = -0.030 * std::exp(-((x - 60) * (x - 60) + (y - 30) * (y - 30)) / 32.0);
      s.form_mm.push_back(bump + dent);
      s.points.push_back({x, y, 20.0 + bump + dent + noise_mm * rng.normal()});
    }
  return s;
}

TEST(Deviation, BumpIsPositiveAndDentNegative) {
  Rng rng(test::seed_from_test_name());
  const MeshDistance cad(make_box_mesh({0, 0, 0}, {80, 60, 20}));
  constexpr double kNoiseMm = 0.002;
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
  EXPECT_LT(worst, 5.0 * kNoiseMm);
  // The bump top is the maximum (+40 µm), the dent bottom the minimum (−30 µm).
  EXPECT_NEAR(r.overall.max_mm, 0.040, 3.5 * kNoiseMm);
  EXPECT_NEAR(r.overall.min_mm, -0.030, 3.5 * kNoiseMm);
  EXPECT_NEAR(scan.points[r.overall.index_max].x(), 20.0, 2.0);
  EXPECT_NEAR(scan.points[r.overall.index_min].x(), 60.0, 2.0);
  EXPECT_NEAR(r.overall.u_max_mm, kNoiseMm, 1e-12);  // the point term alone (pose exact)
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
  BumpDentScan scan = scan_with_bump_and_dent(rng, 0.002);
  // Add the side walls so that the pose is determined in all six directions.
  for (double z = 1.0; z < 19.0; z += 0.5)
    for (double t = 1.0; t < 79.0; t += 1.0) {
      scan.points.push_back({t, 0.0 + 0.002 * rng.normal(), z});
      scan.points.push_back({0.0 + 0.002 * rng.normal(), std::min(t, 59.0), z});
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
  EXPECT_NEAR(r.overall.max_mm, 0.040, 0.008);
  EXPECT_NEAR(r.overall.min_mm, -0.030, 0.008);
  EXPECT_NEAR(in_cad[r.overall.index_max].x(), 20.0, 2.0);
  EXPECT_NEAR(in_cad[r.overall.index_min].x(), 60.0, 2.0);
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
  EXPECT_EQ(r.regions[0].statistics.points, scan.points.size());
  EXPECT_EQ(r.regions[1].statistics.points, 0u);
  CadRegions short_table = regions;
  short_table.face_region.pop_back();
  EXPECT_THROW((void)analyse_deviations(scan.points, {}, cad, Matrix6d::Zero(), Vector3d::Zero(),
                                        &short_table, {}),
               InputError);
}

// The colour map: a PNG whose pixels at the bump are red and at the dent blue (the projection
// is face-on: the top face is the plane of least spread), with the legend beside the plot.
TEST(DeviationMap, BumpIsRedAndDentIsBlue) {
  Rng rng(test::seed_from_test_name());
  const MeshDistance cad(make_box_mesh({0, 0, 0}, {80, 60, 20}));
  const BumpDentScan scan = scan_with_bump_and_dent(rng, 0.0);
  const DeviationResult r = analyse_deviations(scan.points, {}, cad, Matrix6d::Zero(),
                                               Vector3d::Zero(), nullptr, {});
  DeviationMapOptions o;
  o.range_mm = 0.04;
  o.view_direction = Vector3d(0, 0, -1);  // looking down onto the top face
  o.title = "bump and dent";
  const std::string png = render_deviation_map_png(scan.points, r.deviation_mm, o);
  // Also written, atomically, for a look (build/test-scratch/DeviationMap.*/map.png).
  const auto path = test::scratch_dir() / "map.png";
  write_deviation_map(path.string(), scan.points, r.deviation_mm, o);
  EXPECT_EQ(read_file(path.string()), png);
  const std::vector<unsigned char> bytes(png.begin(), png.end());
  const cv::Mat image = cv::imdecode(bytes, cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty());
  EXPECT_GT(image.cols, o.width_px);  // plot + legend
  // Find the reddest and the bluest pixels; their image x orders as the bump (x = 20) and the
  // dent (x = 60) do, whichever way the image axis runs.
  int red_x = -1, blue_x = -1, best_red = -1, best_blue = -1;
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < o.width_px; ++x) {
      const cv::Vec3b p = image.at<cv::Vec3b>(y, x);
      const int red = p[2] - p[0], blue = p[0] - p[2];
      if (red > best_red) { best_red = red; red_x = x; }
      if (blue > best_blue) { best_blue = blue; blue_x = x; }
    }
  EXPECT_GT(best_red, 100);   // +40 µm at range 40 µm: the full red of the map
  EXPECT_GT(best_blue, 100);  // −30 µm: three quarters of the way to full blue
  const int bump_x = red_x, dent_x = blue_x;
  EXPECT_GT(std::abs(bump_x - dent_x), o.width_px / 3);
  const Eigen::Vector3i full_red = deviation_colour_bgr(1.0), white = deviation_colour_bgr(0.0);
  EXPECT_EQ(full_red, Eigen::Vector3i(43, 24, 178));
  EXPECT_EQ(white, Eigen::Vector3i(247, 247, 247));
  EXPECT_THROW((void)render_deviation_map_png(scan.points, {1.0}, o), InputError);
}

}  // namespace
}  // namespace tracemet
