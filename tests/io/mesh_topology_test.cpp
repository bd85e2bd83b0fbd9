// Topology checks (geometry/mesh_topology.h) on meshes with known defects, and that the mesh
// reader's summary reports them as warnings while still returning the mesh.
#include "geometry/mesh_topology.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

#include "geometry/mesh_shapes.h"
#include "io/mesh_io.h"

namespace tracemet {
namespace {

using ::testing::HasSubstr;

// Volume tolerance: a few double roundings of ~10 mm³ terms.
constexpr double kVolumeTolMm3 = 1e-12;

bool any_warning_has(const std::vector<std::string>& warnings, const std::string& text) {
  for (const auto& w : warnings)
    if (w.find(text) != std::string::npos) return true;
  return false;
}

TEST(MeshTopology, ClosedMeshesHaveNoDefects) {
  const MeshTopology box = analyse_mesh_topology(make_box_mesh({0, 0, 0}, {2, 3, 4}));
  EXPECT_EQ(box.vertices, 8u);
  EXPECT_EQ(box.triangles, 12u);
  EXPECT_EQ(box.edges, 18u);  // Euler: E = V + F - 2 = 8 + 12 - 2
  EXPECT_TRUE(box.closed());
  EXPECT_TRUE(box.consistently_oriented());
  EXPECT_EQ(box.degenerate_triangles + box.duplicate_vertices + box.unreferenced_vertices, 0u);
  EXPECT_NEAR(box.signed_volume_mm3, 24.0, kVolumeTolMm3);
  EXPECT_TRUE(topology_warnings(box, "box").empty());
  const MeshTopology sphere = analyse_mesh_topology(make_icosphere_mesh({1, 2, 3}, 5.0, 2));
  EXPECT_EQ(sphere.triangles, 320u);
  EXPECT_TRUE(sphere.closed());
  EXPECT_TRUE(sphere.consistently_oriented());
  EXPECT_GT(sphere.signed_volume_mm3, 0.0);
}

TEST(MeshTopology, OpenMeshCountsItsBoundary) {
  TriangleMesh m = make_box_mesh({0, 0, 0}, {1, 1, 1});
  m.faces.erase(m.faces.begin(), m.faces.begin() + 2);  // remove one side (two triangles)
  const MeshTopology t = analyse_mesh_topology(m);
  EXPECT_EQ(t.boundary_edges, 4u);  // the square hole
  EXPECT_EQ(t.non_manifold_edges, 0u);
  EXPECT_FALSE(t.closed());
  EXPECT_TRUE(any_warning_has(topology_warnings(t, "open"), "open: open mesh: 4 boundary edges"));
}

TEST(MeshTopology, NonManifoldEdgeIsCounted) {
  // Three triangles on the edge (0, 1): a "book" with three pages.
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}};
  m.faces = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  const MeshTopology t = analyse_mesh_topology(m);
  EXPECT_EQ(t.non_manifold_edges, 1u);
  EXPECT_EQ(t.boundary_edges, 6u);  // the other two edges of each page
  EXPECT_EQ(t.edges, 7u);
  EXPECT_TRUE(any_warning_has(topology_warnings(t, "book"), "1 non-manifold edges"));
}

TEST(MeshTopology, FlippedTriangleGivesInconsistentEdges) {
  TriangleMesh m = make_box_mesh({0, 0, 0}, {1, 1, 1});
  std::swap(m.faces[5][1], m.faces[5][2]);
  const MeshTopology t = analyse_mesh_topology(m);
  EXPECT_EQ(t.inconsistently_oriented_edges, 3u);  // all three edges of the flipped triangle
  EXPECT_TRUE(t.closed());
  EXPECT_TRUE(any_warning_has(topology_warnings(t, "flip"), "flip: inconsistent normals: 3 edges"));
  // All flipped: consistent but inward, which the volume tells.
  TriangleMesh inward = make_box_mesh({0, 0, 0}, {1, 1, 1});
  for (auto& f : inward.faces) std::swap(f[1], f[2]);
  const MeshTopology in = analyse_mesh_topology(inward);
  EXPECT_EQ(in.inconsistently_oriented_edges, 0u);
  EXPECT_NEAR(in.signed_volume_mm3, -1.0, kVolumeTolMm3);
  EXPECT_TRUE(any_warning_has(topology_warnings(in, "in"), "wound clockwise seen from outside"));
}

TEST(MeshTopology, DegenerateDuplicateAndUnreferencedVertices) {
  TriangleMesh m = make_box_mesh({0, 0, 0}, {1, 1, 1});
  m.vertices.push_back(m.vertices[0]);  // 8: a duplicate of 0, used by a new sliver
  m.vertices.push_back({5, 5, 5});      // 9: unreferenced
  m.faces.push_back({0, 1, 1});         // repeated index
  m.faces.push_back({8, 1, 3});         // a proper triangle through the duplicate
  m.faces.push_back({0, 1, 0});         // repeated index
  TriangleMesh collinear = m;
  collinear.vertices.push_back({0.5, 0, 0});  // 10: on the edge 0-1
  collinear.faces.push_back({0, 10, 1});      // zero area, distinct indices
  const MeshTopology t = analyse_mesh_topology(collinear);
  EXPECT_EQ(t.degenerate_triangles, 3u);  // two with repeated indices, one of zero area
  EXPECT_EQ(t.duplicate_vertices, 1u);
  EXPECT_EQ(t.unreferenced_vertices, 1u);
  const auto w = topology_warnings(t, "d");
  EXPECT_TRUE(any_warning_has(w, "d: 3 of 16 triangles are degenerate"));
  EXPECT_TRUE(any_warning_has(w, "d: 1 vertices repeat the coordinates"));
  EXPECT_TRUE(any_warning_has(w, "d: 1 vertices belong to no triangle"));
}

TEST(MeshTopology, UnmergedStlVerticesAreDuplicates) {
  // STL writes each triangle's corners again; merging (the default) makes the box closed.
  const std::string stl = encode_stl(make_box_mesh({0, 0, 0}, {2, 2, 2}), true);
  MeshSummary merged, raw;
  (void)parse_mesh(stl, "m.stl", MeshFormat::kStl, {}, &merged);
  EXPECT_EQ(merged.merged_vertices, 28u);  // 36 corners, 8 distinct
  EXPECT_TRUE(merged.topology.closed());
  MeshReadOptions keep;
  keep.merge_stl_vertices = false;
  (void)parse_mesh(stl, "r.stl", MeshFormat::kStl, keep, &raw);
  EXPECT_EQ(raw.topology.duplicate_vertices, 28u);
  EXPECT_EQ(raw.topology.boundary_edges, 36u);
  EXPECT_TRUE(any_warning_has(raw.warnings, "r.stl: 28 vertices repeat"));
  EXPECT_TRUE(any_warning_has(raw.warnings, "r.stl: open mesh: 36 boundary edges"));
}

TEST(MeshTopology, ReaderWarnsButReturnsMeshesWithDefects) {
  // A box with one side missing and one triangle flipped, as an OBJ: read, with warnings.
  TriangleMesh m = make_box_mesh({0, 0, 0}, {10, 10, 10});
  m.faces.erase(m.faces.begin(), m.faces.begin() + 2);
  std::swap(m.faces[4][1], m.faces[4][2]);
  MeshSummary summary;
  const TriangleMesh back = parse_mesh(encode_obj(m), "defect.obj", MeshFormat::kObj, {}, &summary);
  EXPECT_EQ(back.faces.size(), 10u);
  EXPECT_EQ(summary.topology.boundary_edges, 4u);
  EXPECT_EQ(summary.topology.inconsistently_oriented_edges, 3u);
  EXPECT_EQ(summary.warnings.size(), 2u);
  EXPECT_TRUE(any_warning_has(summary.warnings, "defect.obj: open mesh"));
  EXPECT_TRUE(any_warning_has(summary.warnings, "defect.obj: inconsistent normals"));
}

}  // namespace
}  // namespace tracemet
