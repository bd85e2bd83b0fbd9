// Real data (label realdata): the Stanford bunny (shared/data/README.md), a mesh and a laser
// triangulation range scan in metres, read through io/mesh_io.h and io/cloud_io.h. Skipped when
// ../shared/data is absent.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "core/length_unit.h"
#include "geometry/triangle_mesh.h"
#include "io/cloud_io.h"
#include "io/mesh_io.h"
#include "test_util.h"

namespace tracemet {
namespace {

using ::testing::HasSubstr;

std::filesystem::path bunny_dir() {
  const std::filesystem::path data = test::shared_data_dir();
  if (data.empty()) return {};
  const std::filesystem::path dir = data / "stanford-bunny";
  return std::filesystem::is_directory(dir) ? dir : std::filesystem::path();
}

bool any_warning_has(const std::vector<std::string>& warnings, const std::string& text) {
  for (const auto& w : warnings)
    if (w.find(text) != std::string::npos) return true;
  return false;
}

TEST(BunnyRealData, ZipperMeshReadsWithTheHeaderCountsInMetres) {
  const auto dir = bunny_dir();
  if (dir.empty())
    GTEST_SKIP() << "../shared/data/stanford-bunny not found: real-data test skipped";
  const std::string path = (dir / "bun_zipper.ply").string();
  MeshReadOptions metres;
  metres.units.unit = LengthUnit::kMetre;
  MeshSummary summary;
  const TriangleMesh mesh = read_mesh(path, metres, &summary);
  // The header's counts: element vertex 35947, element face 69451 (all triangles).
  EXPECT_EQ(mesh.vertices.size(), 35947u);
  EXPECT_EQ(mesh.faces.size(), 69451u);
  EXPECT_EQ(summary.format, "ASCII PLY");
  // The bunny is ~155 mm wide (0.155 m in the file).
  EXPECT_GT(summary.extent_mm.maxCoeff(), 100.0);
  EXPECT_LT(summary.extent_mm.maxCoeff(), 250.0);
  // The zipper reconstruction has holes in its base and 1113 vertices no face uses; it is
  // manifold and consistently oriented, outward (positive volume). Counts cross-checked with an
  // independent edge count over the file's face lines (a 20-line Python script, not kept).
  const MeshTopology& t = summary.topology;
  EXPECT_EQ(t.edges, 104288u);
  EXPECT_EQ(t.boundary_edges, 223u);
  EXPECT_EQ(t.unreferenced_vertices, 1113u);
  EXPECT_EQ(t.non_manifold_edges, 0u);
  EXPECT_EQ(t.inconsistently_oriented_edges, 0u);
  EXPECT_GT(t.signed_volume_mm3, 0.0);
  EXPECT_TRUE(any_warning_has(summary.warnings, "open mesh: 223 boundary edges"));
  EXPECT_FALSE(any_warning_has(summary.warnings, "implausibly"));
  // Declared as mm (the default), its extent is implausible and the warning says metres.
  MeshSummary as_mm;
  (void)read_mesh(path, {}, &as_mm);
  EXPECT_TRUE(any_warning_has(as_mm.warnings, "is the file in metres"));
}

TEST(BunnyRealData, RangeScanReadsAsACloudAndTheScaleMismatchIsCaught) {
  const auto dir = bunny_dir();
  if (dir.empty())
    GTEST_SKIP() << "../shared/data/stanford-bunny not found: real-data test skipped";
  CloudSummary summary;
  // Declared wrongly as mm (the default): the cloud's extent is ~0.16.
  const PointCloud scan = read_cloud((dir / "bun045.ply").string(), {}, &summary);
  EXPECT_EQ(scan.size(), 40097u);  // header: element vertex 40097 (range_grid skipped)
  EXPECT_EQ(summary.format, "ASCII PLY");
  EXPECT_TRUE(any_warning_has(summary.warnings, "is the file in metres"));
  MeshReadOptions metres;
  metres.units.unit = LengthUnit::kMetre;
  const TriangleMesh mesh = read_mesh((dir / "bun_zipper.ply").string(), metres);
  const auto mismatch =
      scale_mismatch_warning(largest_extent(scan.xyz), largest_extent(mesh.vertices));
  ASSERT_TRUE(mismatch.has_value());
  EXPECT_THAT(*mismatch, HasSubstr("looks like metres against a mesh in mm"));
  // Declared correctly, the two agree.
  CloudReadOptions cloud_metres;
  cloud_metres.units.unit = LengthUnit::kMetre;
  const PointCloud scan_mm = read_cloud((dir / "bun045.ply").string(), cloud_metres);
  EXPECT_FALSE(scale_mismatch_warning(largest_extent(scan_mm.xyz), largest_extent(mesh.vertices)));
}

}  // namespace
}  // namespace tracemet
