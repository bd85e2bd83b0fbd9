// Ray/artefact intersection of every artefact type of the virtual scanner, the mesh path
// (CGAL AABB tree) against the analytic solids, and mesh files (lib/io) through the artefact.
#include "acquire/sim/artefact.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "acquire/sim/artefact_flat.h"
#include "acquire/sim/artefact_mesh.h"
#include "acquire/sim/artefact_sphere.h"
#include "acquire/sim/artefact_step_master.h"
#include "acquire/sim/box_intersect.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/random.h"
#include "geometry/mesh_shapes.h"
#include "io/mesh_io.h"
#include "test_util.h"

namespace tracemet::sim {
namespace {

using ::testing::HasSubstr;

// Analytic intersections are a handful of double operations on values ~10 mm: rounding is
// ~1e-15 mm; 1e-12 mm leaves room for the ray origins ~20 mm away.
constexpr double kAnalyticTolMm = 1e-12;
// Mesh vs analytic for planar faces: CGAL only selects the triangle, the point is recomputed
// from the triangle's plane in double, so the bound is rounding (the issue asks for 1e-9 mm).
constexpr double kPlanarMeshTolMm = 1e-9;
constexpr double kUnitTol = 1e-12;

Ray make_ray(const Eigen::Vector3d& origin, const Eigen::Vector3d& towards) {
  return Ray{origin, (towards - origin).normalized()};
}

Eigen::Vector3d random_unit(Rng& rng) {
  for (;;) {
    const Eigen::Vector3d v(2 * rng.uniform() - 1, 2 * rng.uniform() - 1, 2 * rng.uniform() - 1);
    if (v.norm() > 0.1 && v.norm() <= 1.0) return v.normalized();
  }
}

TEST(StepMaster, VerticalRaysHitEveryLevelTop) {
  const StepMaster master{StepMasterParams{}};
  ASSERT_EQ(master.levels().size(), 5u);
  const double expected_heights[5] = {0.0, 0.020, 0.070, 0.170, 0.470};
  for (int i = 0; i < 5; ++i) {
    const auto& level = master.levels()[i];
    EXPECT_NEAR(level.height_mm, expected_heights[i], 1e-15);
    EXPECT_NEAR(level.x_max_mm - level.x_min_mm, 0.5, 1e-15);
    const double x = 0.5 * (level.x_min_mm + level.x_max_mm);
    const auto hit = master.intersect(Ray{{x, 1.0, 5.0}, -Eigen::Vector3d::UnitZ()});
    ASSERT_TRUE(hit) << "level " << i;
    EXPECT_NEAR(hit->point.z(), level.height_mm, kAnalyticTolMm);
    EXPECT_NEAR(hit->t, 5.0 - level.height_mm, kAnalyticTolMm);
    EXPECT_NEAR((hit->normal - Eigen::Vector3d::UnitZ()).norm(), 0.0, kUnitTol);
    EXPECT_EQ(hit->surface_id, 6 * i + 5);
  }
}

TEST(StepMaster, ObliqueRayIntoBlindCornerHitsTheUpperLevelFirst) {
  // A ray at 30° from the normal travelling towards -x reaches the lower level only farther
  // than H tan 30° from a rising wall (seed 000 eq 1); closer, the upper level hides it.
  const StepMaster master{StepMasterParams{}};
  const auto& l3 = master.levels()[3];
  const auto& l4 = master.levels()[4];
  const double h = l4.height_mm - l3.height_mm;  // 0.3 mm
  const Eigen::Vector3d dir(-std::sin(M_PI / 6), 0.0, -std::cos(M_PI / 6));
  const double blind = h * std::tan(M_PI / 6);
  // Target inside the blind corner: the hit is on level 4's top, not on level 3.
  const Eigen::Vector3d hidden(l4.x_min_mm - 0.5 * blind, 0.0, l3.height_mm);
  const auto hit_hidden = master.intersect(Ray{hidden - 10.0 * dir, dir});
  ASSERT_TRUE(hit_hidden);
  EXPECT_NEAR(hit_hidden->point.z(), l4.height_mm, kAnalyticTolMm);
  EXPECT_EQ(hit_hidden->surface_id, 6 * 4 + 5);
  // Target just outside it: level 3 is seen.
  const Eigen::Vector3d seen(l4.x_min_mm - 1.01 * blind, 0.0, l3.height_mm);
  const auto hit_seen = master.intersect(Ray{seen - 10.0 * dir, dir});
  ASSERT_TRUE(hit_seen);
  EXPECT_NEAR((hit_seen->point - seen).norm(), 0.0, kAnalyticTolMm);
}

TEST(StepMaster, SideWallsMissesAndRaysPointingAway) {
  const StepMaster master{StepMasterParams{}};
  // Horizontal ray along +x below level 0's top enters through level 0's -x face.
  const auto wall = master.intersect(Ray{{-3.0, 0.0, -0.5}, Eigen::Vector3d::UnitX()});
  ASSERT_TRUE(wall);
  EXPECT_NEAR(wall->point.x(), 0.0, kAnalyticTolMm);
  EXPECT_NEAR((wall->normal + Eigen::Vector3d::UnitX()).norm(), 0.0, kUnitTol);
  // A ray along -x at z = 0.3 meets the riser of level 4 (its +x end face at x = 2.5).
  const auto riser = master.intersect(Ray{{5.0, 0.0, 0.3}, -Eigen::Vector3d::UnitX()});
  ASSERT_TRUE(riser);
  EXPECT_NEAR(riser->point.x(), 2.5, kAnalyticTolMm);
  // Beside the block (|y| > 5) and pointing away: no hit.
  EXPECT_FALSE(master.intersect(Ray{{1.0, 6.0, 5.0}, -Eigen::Vector3d::UnitZ()}));
  EXPECT_FALSE(master.intersect(Ray{{1.0, 0.0, 5.0}, Eigen::Vector3d::UnitZ()}));
  // Starting 1e-7 mm above a top face and leaving it (a shadow ray): nothing is hit.
  EXPECT_FALSE(master.intersect(Ray{{0.25, 0.0, 1e-7}, Eigen::Vector3d(0.1, 0, 1).normalized()}));
}

TEST(OpticalFlat, TopFollowsTheBowFormulaWithItsNormal) {
  const FlatParams p{10.0, 0.0005, 5.0};
  const OpticalFlat flat(p);
  Rng rng(test::seed_from_test_name());
  for (int k = 0; k < 200; ++k) {
    const double x = 18 * rng.uniform() - 9, y = 18 * rng.uniform() - 9;
    if (x * x + y * y > 81) continue;
    const Eigen::Vector3d target(x, y, p.bow_mm * (1 - (x * x + y * y) / 100.0));
    const Eigen::Vector3d dir = Eigen::Vector3d(0.3 * rng.uniform(), 0.2, -1).normalized();
    const auto hit = flat.intersect(Ray{target - 20.0 * dir, dir});
    ASSERT_TRUE(hit);
    EXPECT_NEAR((hit->point - target).norm(), 0.0, kAnalyticTolMm);
    const Eigen::Vector3d n =
        Eigen::Vector3d(2 * p.bow_mm * x / 100.0, 2 * p.bow_mm * y / 100.0, 1).normalized();
    EXPECT_NEAR((hit->normal - n).norm(), 0.0, kUnitTol);
    EXPECT_EQ(hit->surface_id, 0);
  }
  // Side wall and miss outside the disc.
  const auto side = flat.intersect(Ray{{20.0, 0.0, -1.0}, -Eigen::Vector3d::UnitX()});
  ASSERT_TRUE(side);
  EXPECT_NEAR(side->point.x(), 10.0, kAnalyticTolMm);
  EXPECT_EQ(side->surface_id, 1);
  EXPECT_FALSE(flat.intersect(Ray{{10.5, 0.0, 5.0}, -Eigen::Vector3d::UnitZ()}));
  // Zero bow: an ideal plane z = 0.
  const OpticalFlat plane(FlatParams{10.0, 0.0, 5.0});
  const auto h0 = plane.intersect(Ray{{1.0, 2.0, 3.0}, -Eigen::Vector3d::UnitZ()});
  ASSERT_TRUE(h0);
  EXPECT_NEAR(h0->point.z(), 0.0, kAnalyticTolMm);
}

TEST(SphereArtefact, HitsOnTheSphereAndThePlate) {
  const SphereParams p{2.0, 1.5, 5.0, 2.0};
  const SphereArtefact sphere(p);
  const Eigen::Vector3d c(0, 0, 1.5);
  Rng rng(test::seed_from_test_name());
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector3d u = random_unit(rng);
    if (u.z() < 0.3) continue;  // upper cap, above the plate
    const Eigen::Vector3d target = c + 2.0 * u;
    const auto hit = sphere.intersect(Ray{target + 10.0 * u, -u});
    ASSERT_TRUE(hit);
    EXPECT_NEAR((hit->point - target).norm(), 0.0, kAnalyticTolMm);
    EXPECT_NEAR((hit->normal - u).norm(), 0.0, kUnitTol);
    EXPECT_NEAR(hit->t, 10.0, kAnalyticTolMm);
  }
  const auto plate = sphere.intersect(Ray{{4.0, 4.0, 3.0}, -Eigen::Vector3d::UnitZ()});
  ASSERT_TRUE(plate);
  EXPECT_NEAR(plate->point.z(), 0.0, kAnalyticTolMm);
  EXPECT_EQ(plate->surface_id, 1 + 5);
  // Tangent-ish miss above the sphere, and a ray from inside the ball is not an entry.
  EXPECT_FALSE(sphere.intersect(Ray{{-5.0, 0.0, 3.6}, Eigen::Vector3d::UnitX()}));
  EXPECT_FALSE(SphereArtefact(SphereParams{2.0, 5.0, 0.0, 2.0})
                   .intersect(Ray{{0, 0, 5.0}, Eigen::Vector3d::UnitX()}));
}

TEST(MeshArtefact, BoxMeshMatchesAnalyticBoxToRounding) {
  const Eigen::Vector3d lo(-1.0, -2.0, -0.5), hi(1.5, 2.0, 0.25);
  const MeshArtefact mesh(make_box_mesh(lo, hi));
  Rng rng(test::seed_from_test_name());
  int hits = 0;
  for (int k = 0; k < 500; ++k) {
    const Eigen::Vector3d target(lo.x() + (hi.x() - lo.x()) * rng.uniform(),
                                 lo.y() + (hi.y() - lo.y()) * rng.uniform(),
                                 lo.z() + (hi.z() - lo.z()) * rng.uniform());
    const Ray ray = make_ray(target + 8.0 * random_unit(rng), target);
    const auto expected = box_entry(ray, lo, hi);
    const auto got = mesh.intersect(ray);
    ASSERT_EQ(static_cast<bool>(expected), static_cast<bool>(got));
    if (!expected) continue;
    ++hits;
    EXPECT_NEAR((got->point - ray.at(expected->t)).norm(), 0.0, kPlanarMeshTolMm);
    EXPECT_NEAR(got->t, expected->t, kPlanarMeshTolMm);
    EXPECT_NEAR((got->normal - expected->normal()).norm(), 0.0, kUnitTol);
  }
  EXPECT_GT(hits, 450);  // rays start outside and aim inside: nearly all enter
}

TEST(MeshArtefact, IcosphereStaysWithinItsTessellationBounds) {
  const Eigen::Vector3d c(0.5, -0.25, 1.0);
  const double r = 2.0;
  const TriangleMesh m = make_icosphere_mesh(c, r, 4);
  // The flat triangles lie between the inscribed distance (closest face plane) and r.
  double inner = r;
  double max_normal_angle = 0.0;
  for (const auto& f : m.faces) {
    const Eigen::Vector3d& a = m.vertices[f[0]];
    const Eigen::Vector3d n = (m.vertices[f[1]] - a).cross(m.vertices[f[2]] - a).normalized();
    EXPECT_GT(n.dot(a - c), 0.0) << "icosphere faces must be outward (counter-clockwise)";
    inner = std::min(inner, n.dot(a - c));
    for (int k : f)
      max_normal_angle =
          std::max(max_normal_angle, std::acos(n.dot((m.vertices[k] - c).normalized())));
  }
  const MeshArtefact mesh(m);
  Rng rng(test::seed_from_test_name());
  for (int k = 0; k < 300; ++k) {
    const Eigen::Vector3d u = random_unit(rng);
    const auto hit = mesh.intersect(Ray{c + 10.0 * u, -u});
    ASSERT_TRUE(hit);
    const double dist = (hit->point - c).norm();
    EXPECT_LE(dist, r + kPlanarMeshTolMm);
    EXPECT_GE(dist, inner - kPlanarMeshTolMm);
    EXPECT_LE(std::acos(std::min(1.0, hit->normal.dot(u))), max_normal_angle + 1e-9);
  }
}

TEST(MeshArtefact, NormalFacesTheRayForInvertedWinding) {
  TriangleMesh m = make_box_mesh({0, 0, 0}, {1, 1, 1});
  for (auto& f : m.faces) std::swap(f[1], f[2]);  // inward winding
  const MeshArtefact mesh(m);
  const auto hit = mesh.intersect(Ray{{0.5, 0.5, 3.0}, -Eigen::Vector3d::UnitZ()});
  ASSERT_TRUE(hit);
  EXPECT_NEAR((hit->normal - Eigen::Vector3d::UnitZ()).norm(), 0.0, kUnitTol);
}

TEST(MeshIo, EveryMeshFormatGivesTheSameHits) {
  const TriangleMesh box = make_box_mesh({-1, -1, -1}, {1, 0.5, 0.25});
  const Ray ray = make_ray({0.3, 2.0, 3.0}, {0.1, -0.2, 0.0});
  const auto reference = MeshArtefact(box).intersect(ray);
  ASSERT_TRUE(reference);
  const auto dir = test::scratch_dir();
  struct Case {
    std::string file;
    std::string bytes;
  };
  const Case cases[] = {{"box_bin.stl", encode_stl(box, true)},
                        {"box_ascii.stl", encode_stl(box, false)},
                        {"box_ascii.ply", encode_ply_mesh(box, false)},
                        {"box_bin.ply", encode_ply_mesh(box, true)},
                        {"box.obj", encode_obj(box)},
                        {"box.off", encode_off(box)}};
  for (const Case& c : cases) {
    const std::string path = (dir / c.file).string();
    write_file_atomic(path, c.bytes);
    const TriangleMesh read = read_mesh(path);
    EXPECT_EQ(read.faces.size(), box.faces.size()) << c.file;
    const auto hit = MeshArtefact(read).intersect(ray);
    ASSERT_TRUE(hit) << c.file;
    // Binary STL stores float32: vertices of this box are exact in float.
    EXPECT_NEAR((hit->point - reference->point).norm(), 0.0, kPlanarMeshTolMm) << c.file;
  }
  // Through the artefact factory, with a scale (file units -> mm).
  ArtefactConfig cfg;
  cfg.type = ArtefactType::kMesh;
  cfg.mesh.path = (dir / "box_bin.ply").string();
  cfg.mesh.scale = 2.0;
  const auto scaled = make_artefact(cfg);
  const auto top = scaled->intersect(Ray{{0.0, 0.0, 5.0}, -Eigen::Vector3d::UnitZ()});
  ASSERT_TRUE(top);
  EXPECT_NEAR(top->point.z(), 0.5, kPlanarMeshTolMm);
  EXPECT_EQ(scaled->truth_json()["source"]["sha256"].get<std::string>().size(), 64u);
}

TEST(MeshIo, UnreadableMeshFileFailsTheArtefactFactory) {
  // The readers' own errors are tested in tests/io/mesh_io_test.cpp; here only that they reach
  // the artefact factory unchanged.
  const auto dir = test::scratch_dir();
  std::string ply = encode_ply_mesh(make_box_mesh({0, 0, 0}, {1, 1, 1}), true);
  ply.resize(ply.size() - 7);  // truncated binary data
  write_file_atomic((dir / "cut.ply").string(), ply);
  ArtefactConfig cfg;
  cfg.type = ArtefactType::kMesh;
  cfg.mesh.path = (dir / "cut.ply").string();
  try {
    (void)make_artefact(cfg);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("cut.ply"));
    EXPECT_THAT(e.what(), HasSubstr("truncated"));
  }
  cfg.mesh.path = (dir / "missing.stl").string();
  EXPECT_THROW((void)make_artefact(cfg), IoError);
}

TEST(ArtefactConfig, InvalidParametersNameTheField) {
  ArtefactConfig c;
  c.step_master.level_lengths_mm = {0.5, 0.5};
  try {
    c.validate("cfg: artefact");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("cfg: artefact.level_lengths_mm"));
  }
  c = ArtefactConfig{};
  c.step_master.jumps_mm[2] = 0.0;
  EXPECT_THROW(c.validate("a"), InputError);
  Json j = to_json(ArtefactConfig{});
  j["radius_mm"] = 3.0;  // a flat parameter on a step master
  try {
    (void)artefact_config_from_json(j, "cfg.json: artefact");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("radius_mm"));
  }
  j = to_json(ArtefactConfig{});
  j["type"] = "cube";
  EXPECT_THROW((void)artefact_config_from_json(j, "cfg.json: artefact"), InputError);
}

}  // namespace
}  // namespace tracemet::sim
