// ICP on real laser-triangulation range scans (label realdata): the Stanford bunny scans
// bun045 and bun090 (Cyberware 3030MS, metres) against the zippered mesh bun_zipper, from
// their bun.conf registration perturbed by 10° and 10 mm (issue 6 acceptance). The golden pose
// is bun.conf's, whose reading (../shared/data/README.md: p_common = R(q)ᵀ·p_scan + t) is
// checked here first by the median point-to-mesh distance at that pose (0.05–0.07 mm expected).
// Skips when ../shared/data/stanford-bunny is absent.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "evaluate/align.h"
#include "evaluate/deviation.h"
#include "io/cloud_io.h"
#include "io/mesh_io.h"
#include "test_util.h"

namespace tracemet {
namespace {

using Eigen::Isometry3d;
using Eigen::Vector3d;

constexpr double kMmPerMetre = 1000.0;

// bun.conf "bmesh FILE tx ty tz qx qy qz qw" → cad_from_scan in mm.
std::optional<Isometry3d> conf_pose(const std::filesystem::path& conf, const std::string& file) {
  std::ifstream in(conf);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string kind, name;
    double tx, ty, tz, qx, qy, qz, qw;
    if (!(ls >> kind >> name >> tx >> ty >> tz >> qx >> qy >> qz >> qw)) continue;
    if (kind != "bmesh" || name != file) continue;
    Isometry3d T = Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond(qw, qx, qy, qz).normalized().toRotationMatrix().transpose();
    T.translation() = kMmPerMetre * Vector3d(tx, ty, tz);
    return T;
  }
  return std::nullopt;
}

double median_abs_distance(const std::vector<Vector3d>& scan, const MeshDistance& cad,
                           const Isometry3d& cad_from_scan) {
  std::vector<double> d;
  for (const Vector3d& p : scan) d.push_back(cad.closest(cad_from_scan * p).distance_mm);
  std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
  return d[d.size() / 2];
}

class BunnyAlignment : public ::testing::TestWithParam<const char*> {};

TEST_P(BunnyAlignment, RecoversTheRegistrationFromTenDegreesAndTenMillimetres) {
  const std::filesystem::path dir = test::shared_data_dir() / "stanford-bunny";
  if (test::shared_data_dir().empty() || !std::filesystem::exists(dir / "bun_zipper.ply"))
    GTEST_SKIP() << "real data absent: " << dir << " (see ../shared/data/README.md)";
  constexpr double kRotTolDeg = 0.2, kTransTolMm = 0.3, kMedianDevTolMm = 0.1;
  const char* scan_file = GetParam();

  MeshReadOptions mesh_options;
  mesh_options.units.unit = LengthUnit::kMetre;
  const MeshDistance cad(read_mesh((dir / "bun_zipper.ply").string(), mesh_options));
  CloudReadOptions cloud_options;
  cloud_options.units.unit = LengthUnit::kMetre;
  const PointCloud scan = read_cloud((dir / scan_file).string(), cloud_options);
  const std::optional<Isometry3d> truth = conf_pose(dir / "bun.conf", scan_file);
  ASSERT_TRUE(truth.has_value()) << scan_file << " not in bun.conf";

  // The reading of bun.conf: at its pose the scan lies on the mesh.
  const double median_at_conf = median_abs_distance(scan.xyz, cad, *truth);
  std::printf("%s: %zu points, median distance at the bun.conf pose %.4f mm\n", scan_file,
              scan.size(), median_at_conf);
  ASSERT_LT(median_at_conf, kMedianDevTolMm) << "bun.conf read the wrong way";

  // Perturbed by 10° about an oblique axis through the scan centroid, and by 10 mm.
  Vector3d centroid = Vector3d::Zero();
  for (const Vector3d& p : scan.xyz) centroid += *truth * p;
  centroid /= static_cast<double>(scan.size());
  Isometry3d perturbation = Isometry3d::Identity();
  perturbation.linear() =
      Eigen::AngleAxisd(10.0 * M_PI / 180.0, Vector3d(1, 1, 1).normalized()).toRotationMatrix();
  perturbation.translation() = centroid - perturbation.linear() * centroid +
                               10.0 * Vector3d(1, -1, 0.5).normalized();
  const Isometry3d start = perturbation * *truth;

  const IcpResult r = align_icp(scan.xyz, cad, start);
  ASSERT_TRUE(r.summary.converged) << to_json(r.summary).dump(1);
  const Eigen::Matrix<double, 6, 1> e = pose_difference_about(r.cad_from_scan, *truth, centroid);
  const double rot_deg = e.head<3>().norm() * 180.0 / M_PI, trans_mm = e.tail<3>().norm();
  std::vector<Vector3d> in_cad;
  for (const Vector3d& p : scan.xyz) in_cad.push_back(r.cad_from_scan * p);
  const DeviationResult dev = analyse_deviations(in_cad, {}, cad, r.summary.covariance,
                                                 r.summary.covariance_centre_mm, nullptr, {});
  std::printf("%s: %d iterations, %zu of %zu points used, pose error %.4f deg / %.4f mm at the "
              "centroid, median |deviation| %.4f mm, sigma %.4f mm\n",
              scan_file, r.summary.iterations, r.summary.points_used, r.summary.points, rot_deg,
              trans_mm, dev.overall.median_abs_mm, r.summary.robust_sigma_mm);
  EXPECT_LT(rot_deg, kRotTolDeg);
  EXPECT_LT(trans_mm, kTransTolMm);
  EXPECT_LT(dev.overall.median_abs_mm, kMedianDevTolMm);
}

INSTANTIATE_TEST_SUITE_P(StanfordBunny, BunnyAlignment,
                         ::testing::Values("bun045.ply", "bun090.ply"));

}  // namespace
}  // namespace tracemet
