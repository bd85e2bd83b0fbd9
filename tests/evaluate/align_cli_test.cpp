// `tracemet align` end to end: a simulated scan of a box with a bump against the box's STL, and
// the bad inputs of issue 6 (truncated STL, inconsistent orientation, metres against mm); the
// 3-2-1 datum alignment (--datums, --alignment) and --init from an earlier result.
// Golden values: the bump height and the pose put into the simulated scan.
#include <gtest/gtest.h>

#include <cmath>

#include "core/file_util.h"
#include "core/json_reader.h"
#include "evaluate/uncertain_transform.h"
#include "geometry/mesh_shapes.h"
#include "io/mesh_io.h"
#include "io/ply.h"
#include "test_util.h"
#include "tools/cli_run.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;

// The simulated scan (scan_of_box): bump height and noise σ put into it.
constexpr double kBumpHeightMm = 0.020;
constexpr double kNoiseMm = 0.002;
// The largest deviation is the bump's top plus the largest noise among the ~100 points near it
// (up to ~4σ = 8 µm; the 0.7 mm grid samples the σ = 3 mm bump within 0.3 µm of its top).
constexpr double kExtremeToleranceMm = 4.0 * kNoiseMm;
// The median deviation of ~10⁴ points of 2 µm noise: within 0.03 µm of 0, the bump (a few %
// of the top's points) shifts it by < 0.1 µm; 1 µm leaves room for the fit.
constexpr double kMedianToleranceMm = 0.001;
// Datum alignment: thousands of points per datum with 2 µm noise fix the frame to ~1e-5 rad and
// ~0.3 µm at the scan's far corner (σ/√N over the datum's extent); the bounds are an order
// above that and far below a wrong datum (a 1 mm or 0.01 rad error).
constexpr double kDatumRotationToleranceRad = 1e-4;
constexpr double kDatumTranslationToleranceMm = 0.002;
// Each component of the datum pose error within this many of its reported σ.
constexpr double kMaxNormalisedError = 4.5;
// The robust σ (1.4826·MAD) of a datum plane fit of >= 10³ points estimates the noise σ to a
// few %; 25 % leaves room for the Tukey weights and still fails on a plane through two faces.
constexpr double kSigmaRelativeTolerance = 0.25;
// Two ICP runs from starts that differ by noise converge to one pose to within their
// convergence tolerances (IcpOptions: 1e-8 mm, 1e-10 rad per step).
constexpr double kSamePoseMm = 1e-5;
constexpr double kSamePoseRad = 1e-7;

// Top face and two walls of the box [0,80]×[0,60]×[0,20] (enough to fix all six pose
// parameters), 20 µm bump at (20, 30) on top, 2 µm noise, moved by a small known pose.
PointCloud scan_of_box(Rng& rng, const Eigen::Isometry3d& scan_from_cad, double unit_scale) {
  PointCloud c;
  auto add = [&](const Vector3d& p) { c.xyz.push_back(unit_scale * (scan_from_cad * p)); };
  for (double x = 1; x < 79; x += 0.7)
    for (double y = 1; y < 59; y += 0.7) {
      const double bump =
          kBumpHeightMm * std::exp(-((x - 20) * (x - 20) + (y - 30) * (y - 30)) / 18.0);
      add({x, y, 20.0 + bump + kNoiseMm * rng.normal()});
    }
  for (double z = 1; z < 19; z += 0.7)
    for (double t = 1; t < 79; t += 0.7) {
      add({t, kNoiseMm * rng.normal(), z});
      if (t < 59) add({kNoiseMm * rng.normal(), t, z});
    }
  return c;
}

struct Files {
  fs::path dir, stl, cloud, init;
  Eigen::Isometry3d cad_from_scan_truth = Eigen::Isometry3d::Identity();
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
  f.cad_from_scan_truth = scan_from_cad.inverse();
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
  EXPECT_EQ(j.at("schema"), "tracemet.alignment/1.1");
  EXPECT_EQ(j.at("alignment").at("mode"), "best-fit");
  EXPECT_EQ(j.at("alignment").at("start"), "init");
  EXPECT_TRUE(j.at("datums").is_null());
  const Json& o = j.at("deviation").at("overall");
  EXPECT_NEAR(o.at("max_mm").get<double>(), kBumpHeightMm, kExtremeToleranceMm);  // + outside
  EXPECT_NEAR(o.at("p50_mm").get<double>(), 0.0, kMedianToleranceMm);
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

// The per-scan report of an alignment (issue 7): deviation extremes as quantities with U, the
// verdict with its tolerance, the histogram with tolerance lines and the embedded map; a fail
// verdict makes `tracemet report` exit 1.
TEST(AlignCli, ReportOfTheAlignmentHasHistogramMapAndVerdict) {
  const Files f = write_inputs("AlignCli.Report", 1.0);
  const fs::path out = f.dir / "result.json", map = f.dir / "map.png", rep = f.dir / "report";
  auto r = test::run_tracemet("align " + f.cloud.string() + " --cad " + f.stl.string() +
                                  " --init " + f.init.string() + " --tolerance-mm 0.05 --out " +
                                  out.string() + " --deviation-map " + map.string(),
                              f.dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_tracemet("report " + out.string() + " --out " + rep.string() + " --pdf off", f.dir);
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  const Json j = read_json_file((rep / "report.json").string());
  const Json& max = j.at("results").at("deviation").at("overall").at("max");
  EXPECT_NEAR(max.at("value").get<double>(), kBumpHeightMm, kExtremeToleranceMm);
  EXPECT_GT(max.at("U").get<double>(), 0.0);
  EXPECT_EQ(j.at("verdicts").at("overall").at("verdict"), "pass");
  const Json& v = j.at("verdicts").at("quantities").at(0);
  EXPECT_EQ(v.at("quantity"), "deviation");
  EXPECT_EQ(v.at("tolerance_mm"), Json::array({-0.05, 0.05}));
  bool cad = false, map_input = false;
  for (const auto& in : j.at("provenance").at("inputs")) {
    cad |= in.at("role") == "cad";
    map_input |= in.at("role") == "deviation_map";
  }
  EXPECT_TRUE(cad);
  EXPECT_TRUE(map_input);
  const std::string html = read_file((rep / "report.html").string());
  for (const char* id : {"id=\"fig-deviation-histogram\"", "id=\"fig-deviation-map\"",
                         "lower tolerance", "upper tolerance", "id=\"deviation-table\""})
    EXPECT_NE(html.find(id), std::string::npos) << id;

  // ±10 µm: the 20 µm bump fails, and so does the report.
  const fs::path tight = f.dir / "tight.json";
  r = test::run_tracemet("align " + f.cloud.string() + " --cad " + f.stl.string() + " --init " +
                             f.init.string() + " --tolerance-mm 0.01 --out " + tight.string(),
                         f.dir);
  ASSERT_EQ(r.exit_code, 1) << r.err;
  r = test::run_tracemet("report " + tight.string() + " --out " + (f.dir / "tight").string() +
                             " --pdf off",
                         f.dir);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(read_json_file((f.dir / "tight/report.json").string())
                .at("verdicts").at("overall").at("verdict"),
            "fail");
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
              0.0, kMedianToleranceMm);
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

// cad_from_scan of a RESULT.json, with its covariance.
UncertainTransform result_pose(const fs::path& result) {
  Json pose = read_json_file(result.string()).at("cad_from_scan");
  pose.erase("convention");
  return uncertain_transform_from_json(pose, result.string());
}

test::RunResult run_align(const Files& f, const std::string& cad, const std::string& options) {
  return test::run_tracemet("align " + f.cloud.string() + " --cad " + cad + " " + options, f.dir);
}

// The datums of the simulated box in scan coordinates (the pose is small: the boxes hold each
// face with a margin and leave the others out): A the top (away from the bump), B the wall
// y = 0, C the wall x = 0, as explicit nominal planes; the sensor above the corner x = y = 0.
const char* kPlaneDatums = R"({
  "schema": "tracemet.datums/1",
  "scan_viewpoint_mm": [-200, -200, 300],
  "primary":   {"label": "A", "cad": {"plane": {"point_mm": [0, 0, 20], "normal": [0, 0, 1]}},
                "scan": {"box_mm": {"min": [40, 3, 19], "max": [76, 57, 22]}}},
  "secondary": {"label": "B", "cad": {"plane": {"point_mm": [0, 0, 0], "normal": [0, -2, 0]}},
                "scan": {"box_mm": {"min": [3, -2, 2], "max": [76, 2, 18]}}},
  "tertiary":  {"label": "C", "cad": {"plane": {"point_mm": [0, 0, 0], "normal": [-1, 0, 0]}},
                "scan": {"box_mm": {"min": [-2, 3, 2], "max": [2, 57, 18]}}}
})";

void expect_pose_near_truth(const UncertainTransform& estimate, const Eigen::Isometry3d& truth,
                            bool check_covariance) {
  const Vector6d err = pose_difference(estimate.value, truth);
  EXPECT_LT(err.head<3>().norm(), kDatumRotationToleranceRad) << err.transpose();
  EXPECT_LT(err.tail<3>().norm(), kDatumTranslationToleranceMm) << err.transpose();
  if (!check_covariance) return;
  for (int k = 0; k < 6; ++k) {
    const double sigma = std::sqrt(estimate.covariance(k, k));
    ASSERT_GT(sigma, 0.0) << "component " << k;
    EXPECT_LT(std::abs(err(k)) / sigma, kMaxNormalisedError) << "component " << k;
  }
}

// --alignment datums: the datum reference frame is the final pose (no ICP), its covariance from
// the datum fits; the deviations in that frame still show the bump.
TEST(AlignCli, DatumReferenceFrameIsTheAlignment) {
  const Files f = write_inputs("AlignCli.DatumFrame", 1.0);
  const fs::path datums = f.dir / "datums.json", out = f.dir / "datum.json";
  write_file_atomic(datums.string(), kPlaneDatums);
  const auto r = run_align(f, f.stl.string(),
                           "--datums " + datums.string() + " --alignment datums --out " +
                               out.string() + " --tolerance-mm 0.05");
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  const Json j = read_json_file(out.string());
  EXPECT_EQ(j.at("alignment").at("mode"), "datums");
  EXPECT_TRUE(j.at("icp").is_null());
  expect_pose_near_truth(result_pose(out), f.cad_from_scan_truth, true);
  const Json& summary = j.at("datums").at("summary");
  EXPECT_EQ(summary.at("orientation"), "scan_viewpoint_mm");
  ASSERT_EQ(summary.at("features").size(), 3u);
  for (const Json& feature : summary.at("features")) {
    EXPECT_GT(feature.at("selected_points").get<std::size_t>(), 1000u) << feature.dump();
    const Json& fit = feature.at("scan_fit");
    EXPECT_EQ(fit.at("points"), feature.at("selected_points"));
    // The residual σ of each datum plane is the scan noise.
    EXPECT_NEAR(fit.at("sigma_mm").get<double>(), kNoiseMm, kSigmaRelativeTolerance * kNoiseMm)
        << fit.dump();
  }
  EXPECT_EQ(summary.at("features").at(1).at("label"), "B");
  const Json& o = j.at("deviation").at("overall");
  EXPECT_NEAR(o.at("max_mm").get<double>(), kBumpHeightMm, kExtremeToleranceMm);
  EXPECT_NEAR(o.at("p50_mm").get<double>(), 0.0, kMedianToleranceMm);
  EXPECT_EQ(j.at("verdict").at("value"), "pass");

  // best-fit (default) from the same datums: the ICP starts there and ends where it ends from
  // the identity start.
  const fs::path fitted = f.dir / "fitted.json", from_init = f.dir / "from_init.json";
  ASSERT_EQ(run_align(f, f.stl.string(), "--datums " + datums.string() + " --out " + fitted.string())
                .exit_code,
            0);
  ASSERT_EQ(run_align(f, f.stl.string(), "--init " + f.init.string() + " --out " + from_init.string())
                .exit_code,
            0);
  const Json jf = read_json_file(fitted.string());
  EXPECT_EQ(jf.at("alignment").at("start"), "datums");
  EXPECT_TRUE(jf.at("icp").at("summary").at("converged").get<bool>());
  const Vector6d d = pose_difference(result_pose(fitted).value, result_pose(from_init).value);
  EXPECT_LT(d.head<3>().norm(), kSamePoseRad) << d.transpose();
  EXPECT_LT(d.tail<3>().norm(), kSamePoseMm) << d.transpose();
}

// The CAD as named regions (one STL each) with datums on the regions, selected in the scan as
// the points near the nominal planes placed by --init, which is the RESULT.json of a first
// run; a region that the scan does not see has no statistics, and says why.
TEST(AlignCli, DatumsOnCadRegionsFromAnEarlierResult) {
  const Files f = write_inputs("AlignCli.DatumRegions", 1.0);
  const TriangleMesh box = make_box_mesh({0, 0, 0}, {80, 60, 20});
  const std::vector<std::pair<std::string, Vector3d>> region_normals = {
      {"top", Vector3d::UnitZ()}, {"front", -Vector3d::UnitY()}, {"left", -Vector3d::UnitX()}};
  std::vector<TriangleMesh> parts(region_normals.size() + 1);  // the last: "rest"
  for (const auto& face : box.faces) {
    const Vector3d n = (box.vertices[face[1]] - box.vertices[face[0]])
                           .cross(box.vertices[face[2]] - box.vertices[face[0]])
                           .normalized();
    std::size_t k = 0;
    while (k < region_normals.size() && n.dot(region_normals[k].second) < 0.99) ++k;
    TriangleMesh& part = parts[k];
    std::array<int, 3> renumbered;
    for (int c = 0; c < 3; ++c) {
      renumbered[c] = static_cast<int>(part.vertices.size());
      part.vertices.push_back(box.vertices[face[c]]);
    }
    part.faces.push_back(renumbered);
  }
  std::string cad;
  for (std::size_t k = 0; k < parts.size(); ++k) {
    const std::string name = k < region_normals.size() ? region_normals[k].first : "rest";
    const fs::path path = f.dir / (name + ".stl");
    write_file_atomic(path.string(), encode_stl(parts[k], true));
    cad += (cad.empty() ? "" : ",") + path.string();
  }
  const fs::path first = f.dir / "first.json";
  ASSERT_EQ(run_align(f, cad, "--init " + f.init.string() + " --out " + first.string()).exit_code, 0);

  const fs::path datums = f.dir / "datums.json", out = f.dir / "result.json";
  write_file_atomic(datums.string(), R"({
    "schema": "tracemet.datums/1",
    "primary":   {"label": "A", "cad": {"region": "top"},   "scan": {"within_mm": 0.3}},
    "secondary": {"label": "B", "cad": {"region": "front"}, "scan": {"within_mm": 0.3}},
    "tertiary":  {"label": "C", "cad": {"region": "left"},  "scan": {"within_mm": 0.3}}
  })");
  const auto r = run_align(f, cad,
                           "--init " + first.string() + " --datums " + datums.string() +
                               " --alignment datums --out " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  const Json j = read_json_file(out.string());
  EXPECT_EQ(j.at("datums").at("summary").at("orientation"), "start pose");
  EXPECT_EQ(j.at("init").at("file"), first.string());
  expect_pose_near_truth(result_pose(out), f.cad_from_scan_truth, true);
  // The nominal planes come from the regions' triangles.
  const Json& a = j.at("datums").at("summary").at("features").at(0);
  EXPECT_EQ(a.at("cad_feature"), "region 'top'");
  EXPECT_NEAR(a.at("nominal_point_mm").at(2).get<double>(), 20.0, 1e-12);
  EXPECT_NEAR(a.at("nominal_normal").at(2).get<double>(), 1.0, 1e-12);
  // Regions: "rest" (bottom, back and right faces) is not scanned.
  const Json& regions = j.at("deviation").at("regions");
  ASSERT_EQ(regions.size(), 4u);
  EXPECT_EQ(regions.at(3).at("name"), "rest");
  EXPECT_EQ(regions.at(3).at("points"), 0);
  EXPECT_TRUE(regions.at(3).at("statistics").is_null());
  EXPECT_NE(regions.at(3).at("no_statistics_reason").get<std::string>().find("no matched scan point"),
            std::string::npos);
  EXPECT_GT(regions.at(0).at("statistics").at("points").get<std::size_t>(), 1000u);
  EXPECT_TRUE(regions.at(0).at("no_statistics_reason").is_null());
}

// --init takes an earlier RESULT.json: the ICP from the converged pose stays there; a result
// whose pose is in another convention, or a JSON of another schema, is refused.
TEST(AlignCli, InitAcceptsAnEarlierResult) {
  const Files f = write_inputs("AlignCli.InitResult", 1.0);
  const fs::path first = f.dir / "first.json", second = f.dir / "second.json";
  ASSERT_EQ(run_align(f, f.stl.string(), "--init " + f.init.string() + " --out " + first.string())
                .exit_code,
            0);
  const auto r = run_align(f, f.stl.string(), "--init " + first.string() + " --out " + second.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Vector6d d = pose_difference(result_pose(second).value, result_pose(first).value);
  EXPECT_LT(d.head<3>().norm(), kSamePoseRad) << d.transpose();
  EXPECT_LT(d.tail<3>().norm(), kSamePoseMm) << d.transpose();
  EXPECT_EQ(read_json_file(second.string()).at("alignment").at("start"), "init");

  Json other = read_json_file(first.string());
  other["cad_from_scan"]["convention"] = "scan_from_cad";
  const fs::path wrong = f.dir / "wrong_convention.json", out = f.dir / "out.json";
  write_file_atomic(wrong.string(), dump_json(other));
  auto bad = run_align(f, f.stl.string(), "--init " + wrong.string() + " --out " + out.string());
  EXPECT_EQ(bad.exit_code, 3) << bad.err;
  EXPECT_NE(bad.err.find("wrong_convention.json: cad_from_scan.convention"), std::string::npos)
      << bad.err;
  EXPECT_FALSE(fs::exists(out));
  const fs::path cert = f.dir / "cert.json";
  write_file_atomic(cert.string(), R"({"schema": "tracemet.master_part/1", "id": "x"})");
  bad = run_align(f, f.stl.string(), "--init " + cert.string() + " --out " + out.string());
  EXPECT_EQ(bad.exit_code, 3) << bad.err;
  EXPECT_NE(bad.err.find("cert.json: schema"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(out));
}

// Bad datums files: the error names the file and the field, the exit code is 3 (2 for the
// command line), and neither the result nor the map is written.
TEST(AlignCli, BadDatumsAreErrorsNamingFileAndField) {
  const Files f = write_inputs("AlignCli.BadDatums", 1.0);
  const std::string good = kPlaneDatums;
  auto edited = [&](const std::string& from, const std::string& to) {
    const std::size_t at = good.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return std::string(good).replace(at, from.size(), to);
  };
  struct Case {
    std::string name, text, options;
    int exit_code;
    std::vector<std::string> needles;
  };
  const std::vector<Case> cases = {
      {"unknown_field", edited(R"("scan": {"box_mm": {"min": [3)", R"("scan": {"colour": 1, "box_mm": {"min": [3)"),
       "", 3, {"unknown_field.json: secondary.scan", "'colour'"}},
      {"missing_region", edited(R"({"plane": {"point_mm": [0, 0, 20], "normal": [0, 0, 1]}})", R"({"region": "topp"})"),
       "", 3, {"missing_region.json: primary (datum 'A'): cad.region", "'topp' is not a CAD region", "'box'"}},
      {"too_few_points", edited(R"("min": [-2, 3, 2], "max": [2, 57, 18])", R"("min": [-2, 3, 2], "max": [2, 4, 3])"),
       "", 3, {"too_few_points.json: tertiary (datum 'C'): scan", "at least 30"}},
      {"parallel", edited(R"("normal": [-1, 0, 0])", R"("normal": [0, 0.1, 1])"),
       "", 3, {"parallel.json: in the CAD", "tertiary datum 'C'", "nearly parallel"}},
      {"no_viewpoint", edited(R"("scan_viewpoint_mm": [-200, -200, 300],)", ""),
       "", 3, {"no_viewpoint.json: scan_viewpoint_mm: missing"}},
      {"within_without_init", edited(R"({"box_mm": {"min": [40, 3, 19], "max": [76, 57, 22]}})", R"({"within_mm": 0.3})"),
       "", 3, {"within_without_init.json: primary (datum 'A'): scan.within_mm", "--init"}},
      {"no_selection", edited(R"({"box_mm": {"min": [40, 3, 19], "max": [76, 57, 22]}})", "{}"),
       "", 3, {"no_selection.json: primary.scan: selects nothing"}},
      {"wrong_schema", edited("tracemet.datums/1", "tracemet.datum/1"), "", 3,
       {"wrong_schema.json: schema"}},
      {"mode_without_datums", good, "--alignment datums", 2, {"--alignment datums needs --datums"}},
      {"unknown_mode", good, "--alignment fancy", 2, {"--alignment", "best-fit or datums"}},
  };
  for (const Case& c : cases) {
    const fs::path datums = f.dir / (c.name + ".json");
    const fs::path out = f.dir / (c.name + "_result.json"), map = f.dir / (c.name + "_map.png");
    write_file_atomic(datums.string(), c.text);
    const std::string datums_option =
        c.options.empty() ? "--datums " + datums.string() + " --alignment datums" : c.options;
    const auto r = run_align(f, f.stl.string(),
                             datums_option + " --out " + out.string() + " --deviation-map " +
                                 map.string());
    EXPECT_EQ(r.exit_code, c.exit_code) << c.name << ": " << r.err;
    EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << c.name << ": " << r.err;
    for (const std::string& needle : c.needles)
      EXPECT_NE(r.err.find(needle), std::string::npos) << c.name << ": " << r.err;
    EXPECT_FALSE(fs::exists(out)) << c.name;
    EXPECT_FALSE(fs::exists(map)) << c.name;
  }
}

}  // namespace
}  // namespace tracemet
