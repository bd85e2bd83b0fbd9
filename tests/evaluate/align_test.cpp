// ICP against the exact CAD surface and the coarse alignment (evaluate/align.h). Golden values:
// the known pose by which the simulated scan was moved away from the CAD frame.
#include "evaluate/align.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "core/error.h"
#include "geometry/mesh_shapes.h"
#include "test_util.h"

namespace tracemet {
namespace {

using Eigen::Isometry3d;
using Eigen::Vector3d;

// A part without symmetry: a 60 × 40 × 20 mm block with a sphere of radius 12 mm fused onto
// one corner region and a smaller one on another face (two closed components overlap; the
// distances are those to the union of the surfaces).
TriangleMesh test_part() {
  TriangleMesh part = make_box_mesh({0, 0, 0}, {60, 40, 20});
  auto append = [&part](const TriangleMesh& m) {
    const int base = static_cast<int>(part.vertices.size());
    part.vertices.insert(part.vertices.end(), m.vertices.begin(), m.vertices.end());
    for (auto f : m.faces) part.faces.push_back({f[0] + base, f[1] + base, f[2] + base});
  };
  append(make_icosphere_mesh({45, 12, 20}, 12.0, 3));
  append(make_icosphere_mesh({10, 40, 8}, 6.0, 3));
  return part;
}

// Area-uniform samples of the mesh surface.
std::vector<Vector3d> sample_surface(const TriangleMesh& m, int n, Rng& rng) {
  std::vector<double> cumulative;
  double total = 0.0;
  for (const auto& f : m.faces) {
    total += 0.5 * (m.vertices[f[1]] - m.vertices[f[0]])
                       .cross(m.vertices[f[2]] - m.vertices[f[0]])
                       .norm();
    cumulative.push_back(total);
  }
  std::vector<Vector3d> out;
  for (int i = 0; i < n; ++i) {
    const double pick = rng.uniform() * total;
    const auto f = m.faces[std::lower_bound(cumulative.begin(), cumulative.end(), pick) -
                           cumulative.begin()];
    double u = rng.uniform(), v = rng.uniform();
    if (u + v > 1.0) {
      u = 1.0 - u;
      v = 1.0 - v;
    }
    const Vector3d& a = m.vertices[f[0]];
    out.push_back(a + u * (m.vertices[f[1]] - a) + v * (m.vertices[f[2]] - a));
  }
  return out;
}

Isometry3d pose(const Vector3d& axis, double angle_rad, const Vector3d& t) {
  Isometry3d T = Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(angle_rad, axis.normalized()).toRotationMatrix();
  T.translation() = t;
  return T;
}

// scan = cad_from_scan⁻¹ · (points on the CAD)
std::vector<Vector3d> move(const std::vector<Vector3d>& pts, const Isometry3d& T) {
  std::vector<Vector3d> out;
  for (const Vector3d& p : pts) out.push_back(T * p);
  return out;
}

// Noise-free: from 30° and 20 mm away, the coarse alignment (principal axes, flips) and ICP
// recover the pose to 1e-6 mm / 1e-6 rad (issue 6 acceptance).
TEST(AlignIcp, RecoversALargeMotionExactlyWithoutNoise) {
  Rng rng(test::seed_from_test_name());
  const TriangleMesh part = test_part();
  const MeshDistance cad(part);
  const std::vector<Vector3d> on_cad = sample_surface(part, 20000, rng);
  constexpr double kRotTolRad = 1e-6, kTransTolMm = 1e-6;
  const Isometry3d truths[] = {pose({1, 2, 3}, 30.0 * M_PI / 180.0, {20, 0, 0}),
                               pose({-2, 1, 0.5}, 25.0 * M_PI / 180.0, {-8, 14, 11}),
                               pose({0, 0, 1}, 30.0 * M_PI / 180.0, {0, 0, -20})};
  for (const Isometry3d& cad_from_scan : truths) {
    const std::vector<Vector3d> scan = move(on_cad, cad_from_scan.inverse());
    const CoarseAlignment coarse = coarse_align_principal_axes(scan, cad);
    const IcpResult r = align_icp(scan, cad, coarse.cad_from_scan);
    ASSERT_TRUE(r.summary.converged) << to_json(r.summary).dump();
    const Vector6d e = pose_difference_about(r.cad_from_scan, cad_from_scan,
                                       r.summary.covariance_centre_mm);
    std::printf("noise-free: flip %d, %d iterations, rotation error %.2e rad, translation "
                "error %.2e mm\n",
                coarse.chosen, r.summary.iterations, e.head<3>().norm(), e.tail<3>().norm());
    EXPECT_LT(e.head<3>().norm(), kRotTolRad);
    EXPECT_LT(e.tail<3>().norm(), kTransTolMm);
  }
}

// With normal noise and 5 % gross outliers, the pose is within 3σ of its reported covariance
// in every component, and over many scans the normalised errors have a standard deviation
// near 1 (the covariance is neither optimistic nor pessimistic).
TEST(AlignIcp, NoisyScanWithOutliersIsWithinItsCovariance) {
  Rng rng(test::seed_from_test_name());
  const TriangleMesh part = test_part();
  const MeshDistance cad(part);
  constexpr double kNoiseMm = 0.01;
  constexpr double kOutlierFraction = 0.05;
  constexpr int kScans = 40;
  constexpr double kStdLow = 0.7, kStdHigh = 1.4;  // as the other coverage tests
  std::vector<double> z2(6, 0.0), z2_origin(6, 0.0);
  int beyond_3sigma = 0;
  for (int scan_index = 0; scan_index < kScans; ++scan_index) {
    std::vector<Vector3d> pts = sample_surface(part, 10000, rng);
    for (Vector3d& p : pts) {
      if (rng.uniform() < kOutlierFraction) {
        // Gross outliers: 0.5–3 mm off the surface in a random direction.
        const Vector3d dir = Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
        p += (0.5 + 2.5 * rng.uniform()) * dir;
      } else {
        p += kNoiseMm * Vector3d(rng.normal(), rng.normal(), rng.normal());
      }
    }
    const Isometry3d cad_from_scan =
        pose(Vector3d(rng.normal(), rng.normal(), rng.normal()), 0.05, {0.5, -0.3, 0.2});
    const std::vector<Vector3d> scan = move(pts, cad_from_scan.inverse());
    const IcpResult r = align_icp(scan, cad, Isometry3d::Identity());
    ASSERT_TRUE(r.summary.converged);
    const Vector6d e =
        pose_difference_about(r.cad_from_scan, cad_from_scan, r.summary.covariance_centre_mm);
    // The same error in the convention of uncertain_transform.h (rotation about the scan
    // origin, ~40 mm from the centroid): its translation is correlated with the rotation.
    const UncertainTransform as_input = to_uncertain_transform(r);
    const Vector6d e_origin = pose_difference(r.cad_from_scan, cad_from_scan);
    for (int k = 0; k < 6; ++k) {
      const double sigma = std::sqrt(r.summary.covariance(k, k));
      const double z = e[k] / sigma;
      z2[k] += z * z;
      if (std::abs(z) > 3.0) ++beyond_3sigma;
      const double z_origin = e_origin[k] / std::sqrt(as_input.covariance(k, k));
      z2_origin[k] += z_origin * z_origin;
    }
    EXPECT_NEAR(r.summary.robust_sigma_mm, kNoiseMm, 0.2 * kNoiseMm);
    EXPECT_LT(static_cast<double>(r.summary.points_used), (1.0 - 0.8 * kOutlierFraction) * 10000);
  }
  // 3σ in every component: the normal rate is 0.27 %, ~0.6 of 240; allow 3.
  EXPECT_LE(beyond_3sigma, 3);
  for (int k = 0; k < 6; ++k) {
    const double std_z = std::sqrt(z2[k] / kScans);
    std::printf("pose component %d: std of normalised error %.2f\n", k, std_z);
    EXPECT_GT(std_z, kStdLow) << "component " << k;
    EXPECT_LT(std_z, kStdHigh) << "component " << k;
    const double std_origin = std::sqrt(z2_origin[k] / kScans);
    EXPECT_GT(std_origin, kStdLow) << "component " << k << " about the origin";
    EXPECT_LT(std_origin, kStdHigh) << "component " << k << " about the origin";
  }
}

// Coarse to fine changes the work, not the estimate: with and without the subsample levels the
// ICP ends at the same pose to a small fraction of its standard uncertainty (both stop within
// convergence_sigma_fraction = 1e-3 of it), with the same covariance.
TEST(AlignIcp, CoarseToFineEndsAtTheFullDataEstimate) {
  Rng rng(test::seed_from_test_name());
  const TriangleMesh part = test_part();
  const MeshDistance cad(part);
  constexpr double kNoiseMm = 0.01;
  constexpr double kSamePoseSigmas = 0.01;      // per component, in its standard uncertainty
  constexpr double kSameCovarianceRel = 1e-3;   // relative, per diagonal entry
  std::vector<Vector3d> pts = sample_surface(part, 40000, rng);
  for (Vector3d& p : pts) p += kNoiseMm * Vector3d(rng.normal(), rng.normal(), rng.normal());
  const Isometry3d cad_from_scan = pose({1, -1, 2}, 0.04, {0.6, -0.4, 0.3});
  const std::vector<Vector3d> scan = move(pts, cad_from_scan.inverse());
  IcpOptions fine_only;
  fine_only.coarse_levels = 0;
  const IcpResult coarse = align_icp(scan, cad, Isometry3d::Identity());
  const IcpResult full = align_icp(scan, cad, Isometry3d::Identity(), fine_only);
  ASSERT_TRUE(coarse.summary.converged);
  ASSERT_TRUE(full.summary.converged);
  EXPECT_EQ(full.summary.iterations, full.summary.full_iterations);
  EXPECT_LT(coarse.summary.full_iterations, coarse.summary.iterations);  // levels were used
  EXPECT_LT(coarse.summary.history.front().points, coarse.summary.points);
  const Vector6d d = pose_difference_about(coarse.cad_from_scan, full.cad_from_scan,
                                           full.summary.covariance_centre_mm);
  for (int k = 0; k < 6; ++k) {
    const double sigma = std::sqrt(full.summary.covariance(k, k));
    EXPECT_LT(std::abs(d[k]), kSamePoseSigmas * sigma) << "component " << k;
    EXPECT_NEAR(coarse.summary.covariance(k, k), full.summary.covariance(k, k),
                kSameCovarianceRel * full.summary.covariance(k, k))
        << "component " << k;
  }
}

// A plane constrains only 3 of the 6 parameters: the step is least-norm and the result says so.
TEST(AlignIcp, SlidingDirectionsAreReported) {
  Rng rng(test::seed_from_test_name());
  TriangleMesh plane;
  plane.vertices = {{-50, -50, 0}, {50, -50, 0}, {50, 50, 0}, {-50, 50, 0}};
  plane.faces = {{0, 1, 2}, {0, 2, 3}};
  const MeshDistance cad(plane);
  std::vector<Vector3d> scan;
  for (int i = 0; i < 500; ++i) scan.push_back({40 * rng.uniform() - 20, 40 * rng.uniform() - 20, 0.3});
  const IcpResult r = align_icp(scan, cad, Isometry3d::Identity());
  EXPECT_EQ(r.summary.weak_directions.size(), 3u);
  EXPECT_FALSE(r.summary.warnings.empty());
  EXPECT_NEAR((r.cad_from_scan * scan[0]).z(), 0.0, 1e-9);
  // No in-plane slide: the least-norm step does not move along the undetermined directions.
  EXPECT_NEAR((r.cad_from_scan * scan[0]).x(), scan[0].x(), 1e-9);
}

TEST(AlignIcp, BadInputIsAnError) {
  const MeshDistance cad(make_box_mesh({0, 0, 0}, {1, 1, 1}));
  std::vector<Vector3d> few(5, Vector3d(0.5, 0.5, 1.0));
  EXPECT_THROW((void)align_icp(few, cad, Isometry3d::Identity()), InputError);
  IcpOptions o;
  o.trim_fraction = 0.6;
  EXPECT_THROW(o.validate(), InputError);
  for (auto bad : {+[](IcpOptions& x) { x.convergence_sigma_fraction = -1e-3; },
                   +[](IcpOptions& x) { x.coarse_levels = 9; },
                   +[](IcpOptions& x) { x.level_stride = 1; },
                   +[](IcpOptions& x) { x.min_level_points = kMinIcpPoints - 1; }}) {
    IcpOptions b;
    bad(b);
    EXPECT_THROW(b.validate(), InputError);
  }
  std::vector<Vector3d> far(100, Vector3d(100, 100, 100));
  IcpOptions near;
  near.max_distance_mm = 1.0;
  EXPECT_THROW((void)align_icp(far, cad, Isometry3d::Identity(), near), NumericalError);
}

}  // namespace
}  // namespace tracemet
