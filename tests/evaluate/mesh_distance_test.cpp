// Closest points and signed distances to a triangle mesh (evaluate/mesh_distance.h).
#include "evaluate/mesh_distance.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/error.h"
#include "geometry/mesh_shapes.h"
#include "test_util.h"

namespace tracemet {
namespace {

using Eigen::Vector3d;

Vector3d random_in_box(Rng& rng, const Vector3d& lo, const Vector3d& hi) {
  return lo + (hi - lo).cwiseProduct(Vector3d(rng.uniform(), rng.uniform(), rng.uniform()));
}

// The closest point of a triangle against a brute-force search over a fine barycentric lattice
// (and the three vertices): never farther than the lattice's best, and within the lattice's
// spacing of it (the golden value is the lattice minimum, accurate to ~edge/N).
TEST(ClosestPointOnTriangle, MatchesABruteForceSearch) {
  Rng rng(test::seed_from_test_name());
  constexpr int kLattice = 400;
  for (int trial = 0; trial < 200; ++trial) {
    const Vector3d a = random_in_box(rng, Vector3d::Constant(-1), Vector3d::Constant(1));
    const Vector3d b = random_in_box(rng, Vector3d::Constant(-1), Vector3d::Constant(1));
    const Vector3d c = random_in_box(rng, Vector3d::Constant(-1), Vector3d::Constant(1));
    const Vector3d p = random_in_box(rng, Vector3d::Constant(-2), Vector3d::Constant(2));
    const TrianglePoint tp = closest_point_on_triangle(p, a, b, c);
    double brute = std::numeric_limits<double>::infinity();
    for (int i = 0; i <= kLattice; ++i)
      for (int j = 0; i + j <= kLattice; ++j) {
        const double u = static_cast<double>(i) / kLattice, v = static_cast<double>(j) / kLattice;
        brute = std::min(brute, (p - (a + u * (b - a) + v * (c - a))).norm());
      }
    const double d = (p - tp.point).norm();
    const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
    EXPECT_LE(d, brute + 1e-12) << "trial " << trial;
    EXPECT_GE(d, brute - 2.0 * longest / kLattice) << "trial " << trial;
    // The returned point lies on the triangle: its barycentric coordinates are in [0, 1].
    const Vector3d n = (b - a).cross(c - a);
    EXPECT_NEAR(n.normalized().dot(tp.point - a), 0.0, 1e-12);
  }
}

TEST(ClosestPointOnTriangle, ReportsTheFeature) {
  const Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  auto at = [&](const Vector3d& p) { return closest_point_on_triangle(p, a, b, c); };
  EXPECT_EQ(at({0.2, 0.2, 1}).feature, SurfaceFeature::kFace);
  EXPECT_EQ(at({-1, -1, 0}).feature, SurfaceFeature::kVertex);
  EXPECT_EQ(at({-1, -1, 0}).index, 0);
  EXPECT_EQ(at({2, -0.5, 0}).index, 1);
  EXPECT_EQ(at({-0.5, 2, 0}).index, 2);
  const TrianglePoint ab = at({0.5, -1, 0});
  EXPECT_EQ(ab.feature, SurfaceFeature::kEdge);
  EXPECT_EQ(ab.index, 0);
  EXPECT_EQ(at({1, 1, 0}).index, 1);  // edge bc
  EXPECT_EQ(at({-1, 0.5, 0}).index, 2);  // edge ca
}

// The grid answers exactly what the AABB tree answers (same distance to 1e-12 mm, same sign)
// for points in the band (own cell), beyond it (ring search), and outside the grid or deep
// inside the sphere beyond kMaxRingRadius rings (the tree).
TEST(MeshDistance, GridAgreesWithTheAabbTree) {
  Rng rng(test::seed_from_test_name());
  const TriangleMesh sphere = make_icosphere_mesh({3, -2, 5}, 20.0, 4);  // 5120 triangles
  const MeshDistance cad(sphere);
  EXPECT_EQ(cad.summary().degenerate_faces, 0u);
  EXPECT_TRUE(cad.summary().grid) << cad.summary().grid_note;
  EXPECT_GT(cad.summary().grid_entries, sphere.faces.size());
  constexpr double kAgreeMm = 1e-12;
  // The tree is built on the first query that needs it, not before.
  for (int i = 0; i < 100; ++i) {
    const Vector3d dir = Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
    (void)cad.closest(Vector3d(3, -2, 5) + (20.0 + 0.05 * rng.normal()) * dir);
  }
  EXPECT_FALSE(cad.tree_built());
  for (int i = 0; i < 4000; ++i) {
    // Radii from 0 to 60 mm: close to the surface (in the band, ~0.65 mm: half the mean edge),
    // a few mm off (mostly beyond it), inside, far outside the grid.
    const Vector3d dir = Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
    const double radius = i < 2500   ? 20.0 + 0.2 * rng.normal()
                          : i < 3500 ? 20.0 + 2.0 * rng.normal()
                                     : 60.0 * rng.uniform();
    const Vector3d p = Vector3d(3, -2, 5) + radius * dir;
    const SurfacePoint g = cad.closest(p), t = cad.closest_by_tree(p);
    ASSERT_NEAR(g.distance_mm, t.distance_mm, kAgreeMm) << "point " << i;
    ASSERT_NEAR(g.signed_distance_mm, t.signed_distance_mm, kAgreeMm) << "point " << i;
  }
  // Every path is exercised: the close queries (2500 + 100) never leave their cell, most of
  // the 1000 a few mm off are answered by the rings, the far and deep ones by the tree.
  EXPECT_GT(cad.grid_queries(), 2500u);
  EXPECT_GT(cad.ring_queries(), 500u);
  EXPECT_GT(cad.tree_queries(), 200u);
  EXPECT_TRUE(cad.tree_built());
}

// Meshes and options that the grid cannot serve within its limits: the grid is not built (or
// is built coarser), the reason is stated, and every answer still equals the tree's.
TEST(MeshDistance, GridLimitsFallBackCleanly) {
  Rng rng(test::seed_from_test_name());
  constexpr double kAgreeMm = 1e-12;
  auto agrees_with_tree = [&](const MeshDistance& cad, const Vector3d& lo, const Vector3d& hi) {
    for (int i = 0; i < 500; ++i) {
      const Vector3d p = random_in_box(rng, lo, hi);
      const SurfacePoint g = cad.closest(p), t = cad.closest_by_tree(p);
      if (std::abs(g.distance_mm - t.distance_mm) > kAgreeMm * std::max(1.0, t.distance_mm))
        return false;
    }
    return true;
  };
  const TriangleMesh sphere = make_icosphere_mesh({0, 0, 0}, 10.0, 3);
  // Too many (cell, triangle) pairs for max_entries: tree only, with the reason.
  MeshDistanceOptions few_entries;
  few_entries.max_entries = 100;
  const MeshDistance tree_only(sphere, few_entries);
  EXPECT_FALSE(tree_only.summary().grid);
  EXPECT_NE(tree_only.summary().grid_note.find("max_entries"), std::string::npos)
      << tree_only.summary().grid_note;
  EXPECT_EQ(tree_only.summary().grid_entries, 0u);
  EXPECT_TRUE(agrees_with_tree(tree_only, Vector3d::Constant(-12), Vector3d::Constant(12)));
  EXPECT_EQ(tree_only.grid_queries() + tree_only.ring_queries(), 0u);

  // A cell of 1e-9 mm over a 20 mm sphere (2e10 cells per axis, beyond int): the cell grows to
  // fit max_cells instead of overflowing.
  MeshDistanceOptions tiny_cell;
  tiny_cell.cell_mm = 1e-9;
  tiny_cell.max_cells = 1u << 18;
  const MeshDistance grown(sphere, tiny_cell);
  EXPECT_TRUE(grown.summary().grid) << grown.summary().grid_note;
  EXPECT_LE(static_cast<double>(grown.summary().grid_cells.prod()), double{1u << 18});
  EXPECT_GT(grown.summary().cell_mm, 0.1);
  EXPECT_TRUE(agrees_with_tree(grown, Vector3d::Constant(-12), Vector3d::Constant(12)));

  // A tilted 1000 mm square with 1 mm cells: cells are walked over the triangles' slab, not
  // their bounding boxes' volume (10⁹ cells each), so the grid is built at once.
  TriangleMesh big;
  big.vertices = {{0, 0, 0}, {1000, 0, 300}, {1000, 1000, 700}, {0, 1000, 400}};
  big.faces = {{0, 1, 2}, {0, 2, 3}};
  MeshDistanceOptions fine;
  fine.cell_mm = 1.0;
  fine.band_mm = 0.5;
  fine.max_cells = 1u << 22;
  const MeshDistance slab(big, fine);
  EXPECT_TRUE(slab.summary().grid) << slab.summary().grid_note;
  EXPECT_GT(slab.summary().grid_entries, 0u);
  EXPECT_LT(slab.summary().grid_entries, std::size_t{1} << 24);
  EXPECT_TRUE(agrees_with_tree(slab, Vector3d(0, 0, 0), Vector3d(1000, 1000, 700)));

  // Limits of the 32-bit indices are option errors.
  MeshDistanceOptions too_many;
  too_many.max_cells = kMaxGridCells + 1;
  EXPECT_THROW(too_many.validate(), InputError);
  too_many = {};
  too_many.max_entries = kMaxGridEntries + 1;
  EXPECT_THROW(too_many.validate(), InputError);
  // Coordinates whose edge lengths overflow double: no usable triangle, an error, no crash.
  TriangleMesh huge;
  huge.vertices = {{-1e300, 0, 0}, {1e300, 0, 0}, {0, 1e300, 0}};
  huge.faces = {{0, 1, 2}};
  EXPECT_THROW((void)MeshDistance(huge), InputError);
}

// Sign at faces, edges and corners of a box: + exactly where the point is outside the box
// (the golden value is the point-in-box test), and the distance equals the analytic one.
TEST(MeshDistance, SignedDistanceToABoxIsExactAtFacesEdgesAndCorners) {
  Rng rng(test::seed_from_test_name());
  const Vector3d lo(-10, -5, 0), hi(30, 15, 8);
  const MeshDistance cad(make_box_mesh(lo, hi), MeshDistanceOptions{});
  int outside = 0, inside = 0;
  for (int i = 0; i < 5000; ++i) {
    const Vector3d p = random_in_box(rng, lo - Vector3d::Constant(6), hi + Vector3d::Constant(6));
    const bool in = (p.array() > lo.array()).all() && (p.array() < hi.array()).all();
    // Analytic distance to the box surface.
    const Vector3d outside_by = (lo - p).cwiseMax(p - hi).cwiseMax(0.0);
    const double expected = in ? (p - lo).cwiseMin(hi - p).minCoeff() : outside_by.norm();
    const SurfacePoint s = cad.closest(p);
    ASSERT_NEAR(s.distance_mm, expected, 1e-12) << "point " << i;
    ASSERT_EQ(s.signed_distance_mm > 0.0, !in) << "point " << i << " feature "
                                               << static_cast<int>(s.feature);
    (in ? inside : outside)++;
  }
  EXPECT_GT(inside, 200);
  EXPECT_GT(outside, 2000);
}

TEST(MeshDistance, SignIsPositiveOutsideASphere) {
  Rng rng(test::seed_from_test_name());
  const MeshDistance cad(make_icosphere_mesh({0, 0, 0}, 10.0, 3));
  for (int i = 0; i < 2000; ++i) {
    const Vector3d dir = Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
    const double r = 10.0 + (i % 2 ? 1.0 : -1.0) * (0.05 + 2.0 * rng.uniform());
    const SurfacePoint s = cad.closest(r * dir);
    ASSERT_EQ(s.signed_distance_mm > 0.0, r > 10.0) << "point " << i;
  }
}

TEST(MeshDistance, BadMeshesAreErrorsAndNanQueriesAreUndefined) {
  TriangleMesh empty;
  EXPECT_THROW((void)MeshDistance(empty), InputError);
  TriangleMesh flat;  // all faces degenerate (collinear vertices)
  flat.vertices = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  flat.faces = {{0, 1, 2}, {0, 0, 1}};
  try {
    (void)MeshDistance(flat);
    ADD_FAILURE() << "no error for a mesh of degenerate faces";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no non-degenerate triangle"), std::string::npos);
  }
  TriangleMesh bad_index = make_box_mesh({0, 0, 0}, {1, 1, 1});
  bad_index.faces[5][1] = 8;
  try {
    (void)MeshDistance(bad_index);
    ADD_FAILURE() << "no error for an index out of range";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("face 5"), std::string::npos) << e.what();
  }
  TriangleMesh nan_vertex = make_box_mesh({0, 0, 0}, {1, 1, 1});
  nan_vertex.vertices[3].y() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW((void)MeshDistance(nan_vertex), InputError);

  // A degenerate face among good ones is skipped and counted.
  TriangleMesh with_sliver = make_box_mesh({0, 0, 0}, {1, 1, 1});
  with_sliver.faces.push_back({0, 0, 1});
  const MeshDistance cad(with_sliver);
  EXPECT_EQ(cad.summary().degenerate_faces, 1u);
  const SurfacePoint s = cad.closest(Vector3d(0.5, 0.5, std::numeric_limits<double>::quiet_NaN()));
  EXPECT_TRUE(std::isnan(s.distance_mm));
  EXPECT_EQ(s.face, -1);
  EXPECT_NEAR(cad.closest({0.5, 0.5, 3}).signed_distance_mm, 2.0, 1e-12);
}

}  // namespace
}  // namespace tracemet
