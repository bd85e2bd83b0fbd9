// Signed distances with pseudo-normals (evaluate/mesh_distance.h) on shapes with concave edges
// and corners, where the sign of the nearest face's normal alone is wrong: an L-block (concave
// edge, and the saddle vertices where it meets the end caps), a block with a deep V-groove
// (concave edge sharper than 90°), a wedge (convex edge sharper than 90°), a block with a corner
// notch (a vertex where three concave edges meet), and the V-groove split into two region files
// along its groove bottom and welded again by merge_identical_vertices (the seam cmd_align
// welds). Both query paths are checked: the narrow-band grid (closest) and the CGAL AABB tree
// (closest_by_tree).
//
// Golden values: the exact signed distance of a prism P × [0, L] (P a polygon): with d₂ the
// signed 2D distance to P (< 0 inside, the minimum over P's edges, the side from a crossing-
// number test) and d_y = max(−y, y − L), sd = min(max(d₂, d_y), 0) + |(max(d₂, 0), max(d_y, 0))|
// (exact for an extrusion: the closest point of the prism to an outside point is the pair of the
// closest points of P and of [0, L]); for the notched block near its inner corner, the distance
// to the notch box (inside the material) or to its nearest inner face (in the notch).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "evaluate/mesh_distance.h"
#include "geometry/mesh_topology.h"
#include "geometry/triangle_mesh.h"
#include "test_util.h"

namespace tracemet {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

// Triangle arithmetic on coordinates of tens of mm: exact to ~1e-13 mm.
constexpr double kDistanceToleranceMm = 1e-10;
// Points closer to the surface than this are not sign-checked (the sign of 0 is arbitrary).
constexpr double kSignFreeBandMm = 1e-9;
constexpr int kPointsPerSite = 3000;

// A polygon in the (x, z) plane, counter-clockwise with x to the right and z up.
using Polygon = std::vector<Vector2d>;

// The prism polygon × [0, length] along y as a closed, outward-wound mesh. The caps are fanned
// from polygon vertex `fan_from`, which must see every other vertex (the reflex vertex of an L
// or a groove does).
TriangleMesh extrude(const Polygon& polygon, double length, int fan_from) {
  const int n = static_cast<int>(polygon.size());
  TriangleMesh m;
  for (double y : {0.0, length})
    for (const Vector2d& q : polygon) m.vertices.push_back({q.x(), y, q.y()});
  for (int j = 1; j + 1 < n; ++j) {
    const int a = fan_from, b = (fan_from + j) % n, c = (fan_from + j + 1) % n;
    m.faces.push_back({a, b, c});              // y = 0: CCW in (x, z) is outward (−y)
    m.faces.push_back({n + a, n + c, n + b});  // y = length: reversed
  }
  for (int i = 0; i < n; ++i) {
    const int k = (i + 1) % n;
    m.faces.push_back({i, n + k, k});
    m.faces.push_back({i, n + i, n + k});
  }
  return m;
}

double segment_distance(const Vector2d& p, const Vector2d& a, const Vector2d& b) {
  const Vector2d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - (a + t * ab)).norm();
}

double polygon_signed_distance(const Polygon& polygon, const Vector2d& p) {
  double d = std::numeric_limits<double>::infinity();
  bool inside = false;
  for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
    const Vector2d& a = polygon[j];
    const Vector2d& b = polygon[i];
    d = std::min(d, segment_distance(p, a, b));
    if ((a.y() > p.y()) != (b.y() > p.y()) &&
        p.x() < a.x() + (p.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y()))
      inside = !inside;
  }
  return inside ? -d : d;
}

double prism_signed_distance(const Polygon& polygon, double length, const Vector3d& p) {
  const double d2 = polygon_signed_distance(polygon, {p.x(), p.z()});
  const double dy = std::max(-p.y(), p.y() - length);
  return std::min(std::max(d2, dy), 0.0) + std::hypot(std::max(d2, 0.0), std::max(dy, 0.0));
}

// Uniform in the ball of `radius` about `centre`.
Vector3d random_in_ball(Rng& rng, const Vector3d& centre, double radius) {
  while (true) {
    const Vector3d u(2 * rng.uniform() - 1, 2 * rng.uniform() - 1, 2 * rng.uniform() - 1);
    if (u.squaredNorm() <= 1.0) return centre + radius * u;
  }
}

// The mesh is closed, consistently and outward oriented: the premise of the pseudo-normal sign.
void expect_closed_outward(const TriangleMesh& mesh) {
  const MeshTopology t = analyse_mesh_topology(mesh);
  EXPECT_EQ(t.boundary_edges, 0u);
  EXPECT_EQ(t.non_manifold_edges, 0u);
  EXPECT_EQ(t.inconsistently_oriented_edges, 0u);
  EXPECT_GT(t.signed_volume_mm3, 0.0);
}

// Points around each site against the analytic signed distance, through both query paths.
// `min_side_fraction`: of the points, at least this share inside and outside the material.
void check_sites(const TriangleMesh& mesh, const std::vector<Vector3d>& sites, double radius,
                 const std::function<double(const Vector3d&)>& truth, const std::string& shape,
                 double min_side_fraction = 0.1) {
  Rng rng(seed_from_name(shape));
  const MeshDistance cad(mesh);
  int inside = 0, outside = 0, at_edge_or_vertex = 0;
  for (std::size_t s = 0; s < sites.size(); ++s)
    for (int i = 0; i < kPointsPerSite; ++i) {
      const Vector3d p = random_in_ball(rng, sites[s], radius);
      const double expected = truth(p);
      for (const bool tree : {false, true}) {
        const SurfacePoint q = tree ? cad.closest_by_tree(p) : cad.closest(p);
        const std::string where = shape + " site " + std::to_string(s) + " point " +
                                  std::to_string(i) + (tree ? " (tree)" : " (grid)");
        ASSERT_NEAR(q.distance_mm, std::abs(expected), kDistanceToleranceMm) << where;
        if (std::abs(expected) > kSignFreeBandMm) {
          ASSERT_EQ(q.signed_distance_mm > 0.0, expected > 0.0)
              << where << ": p = " << p.transpose() << ", expected " << expected << ", got "
              << q.signed_distance_mm << ", feature " << static_cast<int>(q.feature)
              << ", pseudo-normal " << q.normal.transpose();
        }
      }
      (expected > 0 ? outside : inside)++;
      at_edge_or_vertex += cad.closest(p).feature != SurfaceFeature::kFace;
    }
  // Both sides were sampled, the pseudo-normals of edges and vertices (where the sign of the
  // face normal alone can be wrong) decided many of them, and the grid (not only its fallback)
  // answered most queries.
  const int total = static_cast<int>(sites.size()) * kPointsPerSite;
  EXPECT_GT(inside, min_side_fraction * total) << shape;
  EXPECT_GT(outside, min_side_fraction * total) << shape;
  EXPECT_GT(at_edge_or_vertex, total / 20) << shape;
  EXPECT_GT(cad.grid_queries(), static_cast<std::size_t>(total)) << shape;
}

// L profile: 40 × 10 foot, 10 × 30 upright; the concave edge at (x, z) = (10, 10).
const Polygon kL = {{0, 0}, {40, 0}, {40, 10}, {10, 10}, {10, 30}, {0, 30}};
constexpr int kLReflexVertex = 3;
constexpr double kLength = 50.0;

TEST(MeshDistanceConcave, LBlockConcaveEdgeAndItsSaddleVertices) {
  const TriangleMesh l = extrude(kL, kLength, kLReflexVertex);
  expect_closed_outward(l);
  // Along the concave edge (middle), and where it meets the two end caps (saddle vertices).
  check_sites(l, {{10, 25, 10}, {10, 0, 10}, {10, kLength, 10}}, 3.0,
              [](const Vector3d& p) { return prism_signed_distance(kL, kLength, p); }, "L-block");
}

// A 40 × 20 block with a V-groove 12 mm deep and 6 mm wide at the top (walls 14° from vertical):
// inside the material below the groove bottom, the nearest feature is the bottom edge and the
// normal of either wall points the wrong way for part of that sector.
const Polygon kGroove = {{0, 0}, {40, 0}, {40, 20}, {23, 20}, {20, 8}, {17, 20}, {0, 20}};
constexpr int kGrooveBottomVertex = 4;

TEST(MeshDistanceConcave, DeepVGrooveBottomAndRims) {
  const TriangleMesh groove = extrude(kGroove, kLength, kGrooveBottomVertex);
  expect_closed_outward(groove);
  check_sites(groove, {{20, 25, 8}, {20, 0, 8}, {17, 25, 20}, {23, 25, 20}}, 2.5,
              [](const Vector3d& p) { return prism_signed_distance(kGroove, kLength, p); },
              "V-groove");
}

// A wedge of 15°: beyond its sharp convex edge the nearest feature is the edge, and outside
// points there lie behind one of the two faces' planes. The material fills ~15° of the ball
// around the edge: at least 2 % of the points inside.
const Polygon kWedge = {{0, 0}, {30, 0}, {0, 8}};

TEST(MeshDistanceConcave, SharpWedgeEdge) {
  const TriangleMesh wedge = extrude(kWedge, kLength, 0);
  expect_closed_outward(wedge);
  check_sites(wedge, {{30, 25, 0}, {30, 0, 0}}, 2.0,
              [](const Vector3d& p) { return prism_signed_distance(kWedge, kLength, p); },
              "wedge", 0.02);
}

// A 40 × 40 × 40 block with the notch [20, 40]³ removed, meshed as the boundary of its seven
// 20 mm cells (all vertices shared on the lattice): at (20, 20, 20) three concave edges meet.
TriangleMesh notched_block() {
  const double step = 20.0;
  auto filled = [](int i, int j, int k) {
    return i >= 0 && j >= 0 && k >= 0 && i < 2 && j < 2 && k < 2 && !(i == 1 && j == 1 && k == 1);
  };
  TriangleMesh m;
  auto vertex = [&](int i, int j, int k) { return i + 3 * (j + 3 * k); };
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 3; ++i) m.vertices.push_back(step * Vector3d(i, j, k));
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 2; ++i) {
        if (!filled(i, j, k)) continue;
        for (int axis = 0; axis < 3; ++axis)
          for (int side = 0; side < 2; ++side) {
            Eigen::Vector3i c(i, j, k), n = Eigen::Vector3i::Zero();
            n[axis] = side ? 1 : -1;
            if (filled(i + n.x(), j + n.y(), k + n.z())) continue;
            // The cell face's four corners, in the plane of `axis` at `side`.
            const int u = (axis + 1) % 3, v = (axis + 2) % 3;
            std::array<int, 4> q;
            for (int corner = 0; corner < 4; ++corner) {
              Eigen::Vector3i at = c;
              at[axis] += side;
              at[u] += corner == 1 || corner == 2;
              at[v] += corner >= 2;
              q[corner] = vertex(at.x(), at.y(), at.z());
            }
            std::array<int, 3> t1 = {q[0], q[1], q[2]}, t2 = {q[0], q[2], q[3]};
            const Vector3d normal = (m.vertices[q[1]] - m.vertices[q[0]])
                                        .cross(m.vertices[q[2]] - m.vertices[q[0]]);
            if (normal.dot(n.cast<double>()) < 0) {
              std::swap(t1[1], t1[2]);
              std::swap(t2[1], t2[2]);
            }
            m.faces.push_back(t1);
            m.faces.push_back(t2);
          }
      }
  return m;
}

TEST(MeshDistanceConcave, InnerCornerOfANotch) {
  const TriangleMesh block = notched_block();
  expect_closed_outward(block);
  const Vector3d corner = Vector3d::Constant(20.0);
  // Within 3 mm of the corner (17 mm from every other feature): in the notch the distance to
  // its nearest inner face, elsewhere (material) minus the distance to the notch box.
  const auto truth = [&](const Vector3d& p) {
    const Vector3d from_corner = p - corner;
    if ((from_corner.array() > 0).all()) return from_corner.minCoeff();
    return -from_corner.cwiseMin(0.0).norm();
  };
  check_sites(block, {corner}, 3.0, truth, "notched block");
}

// The V-groove as two region files that meet at the groove bottom (each with its own copy of
// the seam's vertices, as separate CAD files have), joined and welded as cmd_align does: the
// welded mesh is closed again and gives the same exact signs and distances at the seam.
TEST(MeshDistanceConcave, SeamAtTheGrooveBottomWeldedByMergeIdenticalVertices) {
  const TriangleMesh groove = extrude(kGroove, kLength, kGrooveBottomVertex);
  TriangleMesh joined;
  for (const bool left : {true, false}) {
    TriangleMesh part;
    std::vector<int> index(groove.vertices.size(), -1);
    for (const auto& f : groove.faces) {
      const double centroid_x = (groove.vertices[f[0]] + groove.vertices[f[1]] +
                                 groove.vertices[f[2]]).x() / 3.0;
      if ((centroid_x < 20.0) != left) continue;
      std::array<int, 3> g;
      for (int c = 0; c < 3; ++c) {
        if (index[f[c]] < 0) {
          index[f[c]] = static_cast<int>(part.vertices.size());
          part.vertices.push_back(groove.vertices[f[c]]);
        }
        g[c] = index[f[c]];
      }
      part.faces.push_back(g);
    }
    const int base = static_cast<int>(joined.vertices.size());
    joined.vertices.insert(joined.vertices.end(), part.vertices.begin(), part.vertices.end());
    for (const auto& f : part.faces) joined.faces.push_back({f[0] + base, f[1] + base, f[2] + base});
  }
  // Unwelded, the seam is open: its edges are boundary edges.
  const MeshTopology split = analyse_mesh_topology(joined);
  EXPECT_GT(split.boundary_edges, 0u);
  EXPECT_GT(split.duplicate_vertices, 0u);
  const std::size_t duplicates = split.duplicate_vertices;
  EXPECT_EQ(merge_identical_vertices(joined), duplicates);
  EXPECT_EQ(joined.vertices.size(), groove.vertices.size());
  expect_closed_outward(joined);
  check_sites(joined, {{20, 25, 8}, {20, 0, 8}, {20, kLength, 8}}, 2.5,
              [](const Vector3d& p) { return prism_signed_distance(kGroove, kLength, p); },
              "welded V-groove");
}

}  // namespace
}  // namespace tracemet
