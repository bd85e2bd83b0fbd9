// `tracemet align` end to end: a simulated scan of a box with a bump against the box's STL, and
// the bad inputs of issue 6 (truncated STL, inconsistent orientation, metres against mm).
// Golden values: the bump height and the pose put into the simulated scan.
#include <gtest/gtest.h>

#include <cmath>

#include "core/file_util.h"
#include "core/json_reader.h"
#include "geometry/mesh_shapes.h"
#include "io/mesh_io.h"
#include "io/ply.h"
#include "test_util.h"
#include "tools/cli_run.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;

// Top face and two walls of the box [0,80]×[0,60]×[0,20] (enough to fix all six pose
// parameters), 20 µm bump at (20, 30) on top, 2 µm noise, moved by a small known pose.
PointCloud scan_of_box(Rng& rng, const Eigen::Isometry3d& scan_from_cad, double unit_scale) {
  PointCloud c;
  auto add = [&](const Vector3d& p) { c.xyz.push_back(unit_scale * (scan_from_cad * p)); };
  for (double x = 1; x < 79; x += 0.7)
    for (double y = 1; y < 59; y += 0.7) {
      const double bump = 0.020 * std::exp(-((x - 20) * (x - 20) + (y - 30) * (y - 30)) / 18.0);
      add({x, y, 20.0 + bump + 0.002 * rng.normal()});
    }
  for (double z = 1; z < 19; z += 0.7)
    for (double t = 1; t < 79; t += 0.7) {
      add({t, 0.002 * rng.normal(), z});
      if (t < 59) add({0.002 * rng.normal(), t, z});
    }
  return c;
}

struct Files {
  fs::path dir, stl, cloud, init;
};

Files write_inputs(const std::string& test, double cloud_unit_scale) {
  Files f;
  f.dir = test::scratch_dir();
  Rng rng(seed_from_name(test));
  f.stl = f.dir / "box.stl";
  write_file_atomic(f.stl.string(), encode_stl(make_box_mesh({0, 0, 0}, {80, 60, 20}), true));
  Eigen::Isometry3d scan_from_cad = Eigen::Isometry3d::Identity();
  scan_from_cad.linear() = Eigen::AngleAxisd(0.01, Vector3d(0.2, 1, 0.4).normalized()).toRotationMatrix();
  scan_from_cad.translation() = Vector3d(0.3, -0.2, 0.5);
  f.cloud = f.dir / "scan.ply";
  write_ply(f.cloud.string(), scan_of_box(rng, scan_from_cad, cloud_unit_scale));
  f.init = f.dir / "init.json";  // identity start: the small pose is ICP's to find
  write_file_atomic(f.init.string(),
                    R"({"rotation": [[1,0,0],[0,1,0],[0,0,1]], "translation_mm": [0,0,0]})");
  return f;
}

TEST(AlignCli, WritesResultAndMapWithTheBumpPositive) {
  const Files f = write_inputs("AlignCli.Writes", 1.0);
  const fs::path out = f.dir / "result.json", map = f.dir / "map.png";
  const auto r = test::run_tracemet("align " + f.cloud.string() + " --cad " + f.stl.string() +
                                        " --init " + f.init.string() + " --tolerance-mm 0.05" +
                                        " --out " + out.string() + " --deviation-map " +
                                        map.string(),
                                    f.dir);
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  const Json j = read_json_file(out.string());
  EXPECT_EQ(j.at("schema"), "tracemet.alignment/1");
  const Json& o = j.at("deviation").at("overall");
  EXPECT_NEAR(o.at("max_mm").get<double>(), 0.020, 0.008);  // the bump, + outside
  EXPECT_NEAR(o.at("p50_mm").get<double>(), 0.0, 0.001);
  EXPECT_EQ(o.at("verdict"), "pass");
  EXPECT_EQ(j.at("verdict").at("value"), "pass");
  EXPECT_EQ(j.at("point_covariance"), "none");  // write_ply of a cloud without covariances
  EXPECT_TRUE(j.at("icp").at("summary").at("converged").get<bool>());
  EXPECT_TRUE(fs::exists(map));
  EXPECT_GT(fs::file_size(map), 1000u);

  // ±10 µm: the 20 µm bump fails; the exit code says so.
  const fs::path out2 = f.dir / "tight.json";
  const auto tight = test::run_tracemet("align " + f.cloud.string() + " --cad " + f.stl.string() +
                                            " --init " + f.init.string() +
                                            " --tolerance-mm 0.01 --out " + out2.string(),
                                        f.dir);
  EXPECT_EQ(tight.exit_code, 1) << tight.err;
  EXPECT_EQ(read_json_file(out2.string()).at("deviation").at("overall").at("verdict"), "fail");
}

TEST(AlignCli, CloudInMetresAgainstMmIsWarned) {
  const Files f = write_inputs("AlignCli.Metres", 1e-3);
  const fs::path out = f.dir / "result.json";
  // Read as mm (wrongly): the alignment cannot succeed, but the warning names the cause.
  const auto r = test::run_tracemet("align " + f.cloud.string() + " --cad " + f.stl.string() +
                                        " --init " + f.init.string() + " --out " + out.string(),
                                    f.dir);
  EXPECT_NE((r.out + r.err).find("looks like metres"), std::string::npos) << r.out << r.err;
  // Declared as metres: it aligns.
  const fs::path ok = f.dir / "ok.json";
  const auto good = test::run_tracemet("align " + f.cloud.string() + " --cloud-units m --cad " +
                                           f.stl.string() + " --init " + f.init.string() +
                                           " --out " + ok.string(),
                                       f.dir);
  ASSERT_EQ(good.exit_code, 0) << good.err;
  EXPECT_NEAR(read_json_file(ok.string()).at("deviation").at("overall").at("p50_mm").get<double>(),
              0.0, 0.001);
}

TEST(AlignCli, BadMeshesAreErrorsWithoutOutput) {
  const Files f = write_inputs("AlignCli.Bad", 1.0);
  const fs::path out = f.dir / "result.json";
  // Truncated binary STL.
  const std::string stl = read_file(f.stl.string());
  const fs::path cut = f.dir / "cut.stl";
  write_file_atomic(cut.string(), stl.substr(0, stl.size() - 17));
  auto r = test::run_tracemet("align " + f.cloud.string() + " --cad " + cut.string() + " --out " +
                                  out.string(),
                              f.dir);
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("cut.stl"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  // One face wound the other way: no consistent outside, signed deviations undefined.
  TriangleMesh flipped = make_box_mesh({0, 0, 0}, {80, 60, 20});
  std::swap(flipped.faces[3][1], flipped.faces[3][2]);
  const fs::path bad = f.dir / "flipped.ply";
  write_file_atomic(bad.string(), encode_ply_mesh(flipped, false));
  r = test::run_tracemet("align " + f.cloud.string() + " --cad " + bad.string() + " --out " +
                             out.string(),
                         f.dir);
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("opposite directions"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace tracemet
