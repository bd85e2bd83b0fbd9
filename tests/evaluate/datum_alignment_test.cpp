// 3-2-1 alignment from named datums (evaluate/datum_alignment.h) and the pieces it adds to
// evaluate/datum_frame.h and evaluate/uncertain_transform.h. Golden values: the pose put into
// the simulated box, the exact nominal frame of three orthogonal planes, and central
// differences of the transform products.
#include "evaluate/datum_alignment.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "geometry/mesh_shapes.h"
#include "test_util.h"

namespace tracemet {
namespace {

using Eigen::Vector3d;

constexpr double kExact = 1e-12;        // rounding of a few products of unit quantities
constexpr double kJacobianTolerance = 1e-7;  // central differences with 1e-6 steps
constexpr double kNoiseMm = 0.002;

// The faces of the box [0, 80] × [0, 60] × [0, 20] that a sensor above its x = y = 0 corner
// sees, moved into the scan by scan_from_cad, each with `noise_mm` of normal noise.
std::vector<Vector3d> scan_of_box(Rng& rng, const Eigen::Isometry3d& scan_from_cad,
                                  double noise_mm) {
  std::vector<Vector3d> c;
  for (double u = 2; u < 78; u += 1.5)
    for (double v = 2; v < 58; v += 1.5) c.push_back(scan_from_cad * Vector3d(u, v, 20 + noise_mm * rng.normal()));
  for (double u = 2; u < 78; u += 1.5)
    for (double z = 2; z < 18; z += 1.5) {
      c.push_back(scan_from_cad * Vector3d(u, noise_mm * rng.normal(), z));
      if (u < 58) c.push_back(scan_from_cad * Vector3d(noise_mm * rng.normal(), u, z));
    }
  return c;
}

// Datums on the three seen faces by explicit planes, selected by boxes in scan coordinates.
DatumSet box_datums() {
  DatumSet set;
  set.source = "box_datums";
  set.scan_viewpoint_mm = Vector3d(-200, -200, 300);
  const std::array<std::pair<Vector3d, Vector3d>, 3> planes = {
      {{Vector3d(0, 0, 20), Vector3d::UnitZ()},
       {Vector3d::Zero(), -Vector3d::UnitY()},
       {Vector3d::Zero(), -Vector3d::UnitX()}}};
  const std::array<Eigen::AlignedBox3d, 3> boxes = {
      Eigen::AlignedBox3d(Vector3d(5, 5, 19), Vector3d(75, 55, 21.5)),
      Eigen::AlignedBox3d(Vector3d(5, -1.5, 3), Vector3d(75, 1.5, 17)),
      Eigen::AlignedBox3d(Vector3d(-1.5, 5, 3), Vector3d(1.5, 55, 17))};
  const char* labels[3] = {"A", "B", "C"};
  for (int k = 0; k < 3; ++k) {
    set.datums[k].label = labels[k];
    set.datums[k].cad.plane = NominalDatumPlane{labels[k], planes[k].first, planes[k].second};
    set.datums[k].scan.box_mm = boxes[k];
  }
  return set;
}

// The CAD box as one region.
struct BoxCad {
  TriangleMesh mesh = make_box_mesh({0, 0, 0}, {80, 60, 20});
  CadRegions regions{{"box"}, std::vector<int>(12, 0)};
};

Eigen::Isometry3d small_pose() {
  Eigen::Isometry3d scan_from_cad = Eigen::Isometry3d::Identity();
  scan_from_cad.linear() =
      Eigen::AngleAxisd(0.01, Vector3d(0.2, 1, 0.4).normalized()).toRotationMatrix();
  scan_from_cad.translation() = Vector3d(0.3, -0.2, 0.5);
  return scan_from_cad;
}

TEST(NominalDatumFrame, OrthogonalPlanesGiveTheirCorner) {
  // A: z = 20 (normal +z), B: y = 0 (normal −y), C: x = 0 (normal −x): z = +z, x = −y, origin
  // (0, 0, 20).
  const NominalDatumFrame f = nominal_datum_frame_321({"A", {5, 7, 20}, Vector3d::UnitZ()},
                                                      {"B", {3, 0, 1}, -Vector3d::UnitY()},
                                                      {"C", {0, 9, 4}, -Vector3d::UnitX()});
  EXPECT_LT((f.model_from_datum.translation() - Vector3d(0, 0, 20)).norm(), kExact);
  EXPECT_LT((f.model_from_datum.linear().col(0) - (-Vector3d::UnitY())).norm(), kExact);
  EXPECT_LT((f.model_from_datum.linear().col(2) - Vector3d::UnitZ()).norm(), kExact);
  EXPECT_NEAR(f.model_from_datum.linear().determinant(), 1.0, kExact);
  const std::string parallel = test::input_error_message([] {
    (void)nominal_datum_frame_321({"A", {0, 0, 0}, Vector3d::UnitZ()},
                                  {"B", {0, 0, 1}, Vector3d(0, 0.1, 1).normalized()},
                                  {"C", {0, 0, 0}, Vector3d::UnitX()});
  });
  EXPECT_NE(parallel.find("secondary datum 'B' is nearly parallel to primary datum 'A'"),
            std::string::npos)
      << parallel;
}

// The fitted frame of noise-free scan points equals the nominal frame of the same planes: the
// two constructions correspond exactly, and an outward hint orients a normal as the viewpoint
// would.
TEST(NominalDatumFrame, AgreesWithTheFitOfNoiseFreePoints) {
  Rng rng(test::seed_from_test_name());
  const std::vector<Vector3d> scan = scan_of_box(rng, Eigen::Isometry3d::Identity(), 0.0);
  const DatumSet set = box_datums();
  std::array<DatumCloud, 3> clouds;
  for (int k = 0; k < 3; ++k) {
    clouds[k].name = set.datums[k].label;
    for (const Vector3d& p : scan)
      if (set.datums[k].scan.box_mm->contains(p)) clouds[k].points.push_back(p);
    clouds[k].outward_hint = set.datums[k].cad.plane->normal;
  }
  const DatumFrame fitted = fit_datum_frame_321(clouds[0], clouds[1], clouds[2]);
  const NominalDatumFrame nominal = nominal_datum_frame_321(
      *set.datums[0].cad.plane, *set.datums[1].cad.plane, *set.datums[2].cad.plane);
  const Vector6d d = pose_difference(fitted.cloud_from_datum.value, nominal.model_from_datum);
  EXPECT_LT(d.norm(), 1e-9) << d.transpose();
  // The opposite hint on B flips its normal and with it the frame's x axis.
  clouds[1].outward_hint = Vector3d(-set.datums[1].cad.plane->normal);
  const DatumFrame flipped = fit_datum_frame_321(clouds[0], clouds[1], clouds[2]);
  EXPECT_LT((flipped.cloud_from_datum.value.linear().col(0) -
             -fitted.cloud_from_datum.value.linear().col(0)).norm(),
            1e-9);
}

// compose and inverse against central differences of the products they linearise.
TEST(UncertainTransform, ComposeAndInverseJacobiansMatchCentralDifferences) {
  Eigen::Isometry3d a = small_pose(), b = Eigen::Isometry3d::Identity();
  a.translation() = Vector3d(10, -4, 7);
  b.linear() = Eigen::AngleAxisd(0.7, Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  b.translation() = Vector3d(-3, 12, 5);
  constexpr double kStep = 1e-6;
  Matrix6d left, right, inv;
  for (int q = 0; q < 6; ++q) {
    Vector6d e = Vector6d::Zero();
    e(q) = kStep;
    left.col(q) = (pose_difference(perturbed(a, e) * b, a * b) -
                   pose_difference(perturbed(a, -e) * b, a * b)) / (2 * kStep);
    right.col(q) = (pose_difference(a * perturbed(b, e), a * b) -
                    pose_difference(a * perturbed(b, -e), a * b)) / (2 * kStep);
    inv.col(q) = (pose_difference(perturbed(a, e).inverse(), a.inverse()) -
                  pose_difference(perturbed(a, -e).inverse(), a.inverse())) / (2 * kStep);
  }
  EXPECT_LT((left - product_jacobian_left(a, b)).cwiseAbs().maxCoeff(), kJacobianTolerance);
  EXPECT_LT((right - product_jacobian_right(a)).cwiseAbs().maxCoeff(), kJacobianTolerance);
  EXPECT_LT((inv - inverse_jacobian(a)).cwiseAbs().maxCoeff(), kJacobianTolerance);
  UncertainTransform ua{a, Matrix6d::Identity() * 1e-6}, ub{b, Matrix6d::Identity() * 4e-6};
  const UncertainTransform c = compose(ua, ub);
  const Matrix6d expected = product_jacobian_left(a, b) * ua.covariance *
                                product_jacobian_left(a, b).transpose() +
                            product_jacobian_right(a) * ub.covariance *
                                product_jacobian_right(a).transpose();
  EXPECT_LT((c.covariance - expected).cwiseAbs().maxCoeff(), kExact);
  EXPECT_LT(pose_difference(inverse(inverse(ua)).value, a).norm(), kExact);
  EXPECT_LT((inverse(inverse(ua)).covariance - ua.covariance).cwiseAbs().maxCoeff(), kExact);
}

// The datum alignment's pose covariance is honest: over 60 noisy scans the errors against the
// true pose, divided by their reported σ, have a standard deviation near 1 in every component.
// (Tukey IRLS with fixed weights underestimates the variance by ~4 %, datum_frame.h; the
// bounds are those of 60 samples, ±~25 %.)
TEST(DatumAlignment, PoseCovarianceMatchesTheScatterOver60Scans) {
  Rng rng(test::seed_from_test_name());
  const BoxCad cad;
  const TriangleMesh& box = cad.mesh;
  const CadRegions& regions = cad.regions;
  const DatumSet set = box_datums();
  const Eigen::Isometry3d scan_from_cad = small_pose();
  constexpr int kTrials = 60;
  constexpr double kMinStd = 0.7, kMaxStd = 1.35;
  std::array<double, 6> sum2{};
  for (int t = 0; t < kTrials; ++t) {
    const std::vector<Vector3d> scan = scan_of_box(rng, scan_from_cad, kNoiseMm);
    const DatumAlignment a = align_by_datums(scan, box, regions, set, std::nullopt);
    ASSERT_EQ(a.summary.status, "ok");
    const Vector6d err = pose_difference(a.cad_from_scan.value, scan_from_cad.inverse());
    for (int k = 0; k < 6; ++k) sum2[k] += err(k) * err(k) / a.cad_from_scan.covariance(k, k);
  }
  for (int k = 0; k < 6; ++k) {
    const double std_normalised = std::sqrt(sum2[k] / kTrials);
    EXPECT_GT(std_normalised, kMinStd) << "component " << k;
    EXPECT_LT(std_normalised, kMaxStd) << "component " << k;
  }
}

// The library's errors name the set and the field (the CLI test covers the file reader).
TEST(DatumAlignment, BadSelectionsAndRegionsNameTheDatum) {
  Rng rng(test::seed_from_test_name());
  const BoxCad cad;
  const TriangleMesh& box = cad.mesh;
  const CadRegions& regions = cad.regions;
  const std::vector<Vector3d> scan = scan_of_box(rng, Eigen::Isometry3d::Identity(), kNoiseMm);
  DatumSet set = box_datums();
  set.datums[2].cad.plane.reset();
  set.datums[2].cad.region = "box";  // the closed box: its normals cancel
  std::string e = test::input_error_message(
      [&] { (void)align_by_datums(scan, box, regions, set, std::nullopt); });
  EXPECT_NE(e.find("box_datums: tertiary (datum 'C'): cad.region: region 'box' has no area"),
            std::string::npos)
      << e;
  // A region of two faces (top and front) is not planar.
  CadRegions two_faces;
  two_faces.names = {"top_front", "rest"};
  for (const auto& f : box.faces) {
    const Vector3d n = (box.vertices[f[1]] - box.vertices[f[0]]).cross(box.vertices[f[2]] - box.vertices[f[0]]);
    two_faces.face_region.push_back(n.z() > 0 || n.y() < 0 ? 0 : 1);
  }
  set.datums[2].cad.region = "top_front";
  e = test::input_error_message(
      [&] { (void)align_by_datums(scan, box, two_faces, set, std::nullopt); });
  EXPECT_NE(e.find("box_datums: tertiary (datum 'C'): cad.region: region 'top_front' is not "
                   "planar (a vertex lies"),
            std::string::npos)
      << e;
  set = box_datums();
  set.datums[1].scan.sphere_mm = DatumScanSelection::Sphere{Vector3d(500, 0, 0), 1.0};
  e = test::input_error_message([&] { (void)align_by_datums(scan, box, regions, set, std::nullopt); });
  EXPECT_NE(e.find("box_datums: secondary (datum 'B'): scan: selects 0 scan points"),
            std::string::npos)
      << e;
}

}  // namespace
}  // namespace tracemet
