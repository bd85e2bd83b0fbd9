// `tracemet scan` and `tracemet report` end to end (issue 7): a simulated step-master scan is
// reconstructed, evaluated against its certificate and reported; the report is validated against
// reports/schema/report.schema.json (Debian python3-jsonschema, installed by install-deps.sh) and
// its fields are checked against the inputs they trace (hashes recomputed here), the simulator's
// truth (step errors) and the certificate file.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <regex>

#include "core/file_util.h"
#include "core/json_reader.h"
#include "core/sha256.h"
#include "test_util.h"
#include "tools/cli_run.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;
using test::run_tracemet;

// Issue 2 acceptance: every step height of the default step master within 1 µm of the truth.
constexpr double kStepErrorToleranceMm = 1.0e-3;
// Smallest Type A ν of a step height: the central third of every 0.5 mm level of the default
// step master holds ~16 frames of ~700+ columns (11077 points − 1 measured on seed 1's
// smallest level); 1000 leaves room for other seeds while proving it is not a handful.
constexpr double kMinTypeADof = 1000.0;
// The MPE of the demo and of this test (µm), the issue-2 accuracy above.
constexpr const char* kMpeUm = "1";
constexpr const char* kPart = "<script>alert(1)</script>";
constexpr const char* kOperator = "\"><img src=x onerror=alert(1)>";

fs::path shared() { return test::binary_dir() / "test-scratch" / "ReportCli.shared"; }
std::string certificate() {
  return (fs::path(TRACEMET_SOURCE_DIR) / "artefacts/certificates/sim_step_master_20_50_100_300um.json")
      .string();
}

// '…' around an argument for the shell (the strings here contain no single quote).
std::string q(const std::string& s) { return "'" + s + "'"; }

std::string scan_args(const fs::path& scan, const fs::path& out) {
  return "scan " + q(scan.string()) + " --calib " + q((scan / "truth.json").string()) +
         " --artefact " + q(certificate()) + " --mpe-um " + kMpeUm + " --part " + q(kPart) +
         " --operator " + q(kOperator) + " --station 'bench 3' --notes 'A & B' --pdf off --out " + q(out.string());
}

// "" when `report` validates against the shipped schema, else the validator's message.
std::string schema_errors(const fs::path& report) {
  return test::json_schema_errors(fs::path(TRACEMET_SOURCE_DIR) / "reports/schema/report.schema.json",
                                  report);
}

class ReportCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    fs::remove_all(shared());
    fs::create_directories(shared());
    const auto sim = run_tracemet("simulate --out " + q((shared() / "scan").string()) + " --seed 1",
                                  shared());
    ASSERT_EQ(sim.exit_code, 0) << sim.err;
    const auto r = run_tracemet(scan_args(shared() / "scan", shared() / "out"), shared());
    ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  }
  static Json report() { return read_json_file((shared() / "out/report.json").string()); }
};

TEST_F(ReportCli, ReportValidatesAgainstTheSchemaAndHoldsRealValues) {
  const fs::path scan = shared() / "scan";
  const Json r = report();
  EXPECT_EQ(schema_errors(shared() / "out/report.json"), "");
  EXPECT_EQ(r["schema"], "tracemet.report/1");

  // Identification.
  const Json& id = r["identification"];
  EXPECT_EQ(id["scan_id"], sha256_file_hex((scan / "scan.json").string()));
  EXPECT_EQ(id["part_id"], kPart);
  EXPECT_EQ(id["operator"], kOperator);
  EXPECT_EQ(id["station"], "bench 3");
  EXPECT_EQ(id["artefact_id"], "virtual-step-master-20-50-100-300um");

  // Provenance: software, every frame's hash as on disk, calibration, certificate.
  const Json& p = r["provenance"];
  EXPECT_EQ(p["software"]["version"], TRACEMET_VERSION);
  EXPECT_TRUE(std::regex_match(p["software"]["git_commit"].get<std::string>(),
                               std::regex("[0-9a-f]{40}|unknown")));
  const Json manifest = read_json_file((scan / "scan.json").string());
  int frames = 0;
  bool stage_log = false;
  for (const auto& in : p["inputs"]) {
    if (in["role"] == "frame") {
      ++frames;
      EXPECT_EQ(in["sha256"], sha256_file_hex(in["file"].get<std::string>())) << in["file"];
    }
    if (in["role"] == "stage_log") stage_log = in["sha256"] == sha256_file_hex((scan / "stage.csv").string());
  }
  EXPECT_EQ(frames, manifest["frame_count"].get<int>());
  EXPECT_TRUE(stage_log);
  const Json truth = read_json_file((scan / "truth.json").string());
  EXPECT_EQ(p["calibration"]["id"], truth["calibration"]["id"]);
  EXPECT_EQ(p["calibration"]["camera_model"], "telecentric");
  EXPECT_EQ(p["calibration"]["parameters"].size(), 14u);  // 7 camera + 4 plane + 3 stage
  const Json cert = read_json_file(certificate());
  EXPECT_EQ(p["certificate"]["certificate_number"], cert["certificate_number"]);
  EXPECT_EQ(p["certificate"]["calibrating_lab"], cert["calibrating_lab"]);
  EXPECT_EQ(p["certificate"]["date"], cert["date"]);
  EXPECT_EQ(p["certificate"]["sha256"], sha256_file_hex(certificate()));
  ASSERT_EQ(p["pipeline"].size(), 2u);
  EXPECT_EQ(p["pipeline"][0]["step"], "reconstruct");
  EXPECT_EQ(p["pipeline"][1]["step"], "evaluate step");
  EXPECT_EQ(p["command_line"][1], "scan");

  // Results: every certified step, within the issue-2 accuracy, with u, U, k, ν.
  const Json& steps = r["results"]["steps"]["steps"];
  ASSERT_EQ(steps.size(), 4u);
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const Json& s = steps[i];
    EXPECT_EQ(s["name"], "L" + std::to_string(i + 1));
    EXPECT_EQ(s["certified"]["value"], cert["steps"][i]["calibrated_um"].get<double>() * 1e-3);
    EXPECT_LT(std::abs(s["error"]["value"].get<double>()), kStepErrorToleranceMm) << s["name"];
    EXPECT_GT(s["height"]["u"].get<double>(), 0.0);
    EXPECT_NEAR(s["height"]["U"].get<double>(),
                s["height"]["k"].get<double>() * s["height"]["u"].get<double>(), 1e-15);
    // ν = ∞ when the random term is propagated from the point covariances; the Type A estimate
    // (chosen when its trace is the larger) has ν = min over the levels of (points − 1), over
    // kMinTypeADof on this scan, and ν_eff cannot be smaller (the other inputs have ν = ∞).
    if (!s["height"]["dof"].is_null()) {
      EXPECT_GT(s["height"]["dof"].get<double>(), kMinTypeADof) << s["name"];
    }
    EXPECT_EQ(s["verdict"], "pass");
  }

  // Budgets: one per height and per error, largest contribution first, only the inputs the
  // quantity depends on (height.L1 depends on the fit of L1 only: no calibration covariance,
  // no temperature).
  ASSERT_EQ(r["budgets"].size(), 8u);
  const Json& h1 = r["budgets"][0];
  EXPECT_EQ(h1["quantity"], "height.L1");
  ASSERT_EQ(h1["entries"].size(), 1u);
  EXPECT_EQ(h1["entries"][0]["input"], "fit.L1");
  EXPECT_NEAR(h1["entries"][0]["share"].get<double>(), 1.0, 1e-12);
  for (const auto& b : r["budgets"])
    for (std::size_t i = 1; i < b["entries"].size(); ++i)
      EXPECT_GE(std::abs(b["entries"][i - 1]["contribution"].get<double>()),
                std::abs(b["entries"][i]["contribution"].get<double>()));
  const Json& e4 = r["budgets"][7];
  EXPECT_EQ(e4["quantity"], "error.L4");
  ASSERT_EQ(e4["entries"].size(), 2u);  // fit.L4 and certificate.L4

  // Verdicts with the rule and the tolerance.
  EXPECT_EQ(r["verdicts"]["overall"]["verdict"], "pass");
  ASSERT_EQ(r["verdicts"]["quantities"].size(), 4u);
  for (const auto& v : r["verdicts"]["quantities"]) {
    EXPECT_EQ(v["rule"], "iso14253_guard_banded");
    EXPECT_EQ(v["tolerance_mm"], Json::array({-1e-3, 1e-3}));
  }
  // Warnings: what the evaluation left out is there, with its source.
  bool thermal = false;
  for (const auto& w : r["warnings"])
    thermal |= w["source"] == "step_evaluation" &&
               w["message"].get<std::string>().find("temperature") != std::string::npos;
  EXPECT_TRUE(thermal);
  EXPECT_EQ(r["timestamp_fields"], Json::array({"identification.report_time_utc"}));
}

TEST_F(ReportCli, HtmlHasEverySectionAndUserStringsOnlyAsText) {
  const std::string html = read_file((shared() / "out/report.html").string());
  for (const char* id : {"id=\"overall-verdict\"", "data-verdict=\"pass\"", "id=\"steps-table\"",
                         "id=\"step-row-L1\"", "id=\"step-row-L4\"", "id=\"fig-step-profile\"",
                         "id=\"fig-depth-map\"", "id=\"fig-budget-0\"", "id=\"fig-budget-7\"",
                         "id=\"calibration-table\"", "id=\"inputs-table\"", "id=\"warnings\""})
    EXPECT_NE(html.find(id), std::string::npos) << id;
  EXPECT_NE(html.find("&lt;script&gt;alert(1)&lt;/script&gt;"), std::string::npos);
  EXPECT_NE(html.find("&quot;&gt;&lt;img src=x onerror=alert(1)&gt;"), std::string::npos);
  EXPECT_NE(html.find("A &amp; B"), std::string::npos);
  // Never as markup: the report has no script element and no image other than data: URIs.
  EXPECT_EQ(html.find("<script"), std::string::npos);
  EXPECT_EQ(html.find("<img src=x"), std::string::npos);
  EXPECT_EQ(html.find("onerror=alert(1)>"), std::string::npos);
  const std::regex external(R"((src|href)\s*=\s*"(?!data:|#))");
  EXPECT_FALSE(std::regex_search(html, external));
  EXPECT_NE(html.find("default-src 'none'"), std::string::npos);
}

// Re-running on the same inputs: report.json is byte-identical apart from the timestamp fields.
TEST_F(ReportCli, RerunIsByteIdenticalApartFromTimestamps) {
  const fs::path out = shared() / "out", first = shared() / "out.first";
  fs::remove_all(first);
  fs::rename(out, first);
  const auto r = run_tracemet(scan_args(shared() / "scan", out), shared());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::string a = read_file((first / "report.json").string());
  std::string b = read_file((out / "report.json").string());
  const Json ts = read_json_file((out / "report.json").string())["timestamp_fields"];
  ASSERT_EQ(ts, Json::array({"identification.report_time_utc"}));
  const std::regex stamp(R"("report_time_utc": "[^"]*")");
  a = std::regex_replace(a, stamp, "\"report_time_utc\": \"T\"");
  b = std::regex_replace(b, stamp, "\"report_time_utc\": \"T\"");
  EXPECT_EQ(a, b);
  EXPECT_GT(a.size(), 10000u);
}

// One frame modified (a new, consistent scan): its hash in the report and the scan id change,
// every other frame's hash stays. The same frame modified without its manifest is refused.
TEST_F(ReportCli, ChangedFrameChangesItsHashAndTheScanId) {
  const fs::path scan2 = shared() / "scan-changed";
  fs::remove_all(scan2);
  fs::copy(shared() / "scan", scan2, fs::copy_options::recursive);
  const std::string frame = "frames/000010.png";
  cv::Mat img = cv::imread((scan2 / frame).string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(img.empty());
  img.at<std::uint8_t>(0, 0) = static_cast<std::uint8_t>(img.at<std::uint8_t>(0, 0) ^ 1);
  ASSERT_TRUE(cv::imwrite((scan2 / frame).string(), img));

  // Without a new manifest: the raw data no longer match it.
  const auto refused = run_tracemet(scan_args(scan2, shared() / "out-refused"), shared());
  EXPECT_EQ(refused.exit_code, 3) << refused.err;
  EXPECT_NE(refused.err.find("000010.png"), std::string::npos) << refused.err;
  EXPECT_FALSE(fs::exists(shared() / "out-refused"));

  Json manifest = read_json_file((scan2 / "scan.json").string());
  manifest["files"][frame] = sha256_file_hex((scan2 / frame).string());
  write_file_atomic((scan2 / "scan.json").string(), dump_json(manifest));
  const fs::path out2 = shared() / "out-changed";
  fs::remove_all(out2);
  const auto r = run_tracemet(scan_args(scan2, out2), shared());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json a = report(), b = read_json_file((out2 / "report.json").string());
  EXPECT_NE(a["identification"]["scan_id"], b["identification"]["scan_id"]);
  EXPECT_EQ(b["identification"]["scan_id"], sha256_file_hex((scan2 / "scan.json").string()));
  std::map<std::string, std::string> ha, hb;
  for (const auto& in : a["provenance"]["inputs"])
    if (in["role"] == "frame") ha[fs::path(in["file"].get<std::string>()).filename().string()] = in["sha256"];
  for (const auto& in : b["provenance"]["inputs"])
    if (in["role"] == "frame") hb[fs::path(in["file"].get<std::string>()).filename().string()] = in["sha256"];
  ASSERT_EQ(ha.size(), hb.size());
  int changed = 0;
  for (const auto& [name, hash] : ha) changed += hb[name] != hash ? 1 : 0;
  EXPECT_EQ(changed, 1);
  EXPECT_NE(ha["000010.png"], hb["000010.png"]);
}

TEST_F(ReportCli, ReportRefusesResultsWhoseInputsChangedOrAreUnknown) {
  const fs::path dir = shared() / "tampered";
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (const char* f : {"steps.json", "cloud.ply", "cloud.json"})
    fs::copy_file(shared() / "out" / f, dir / f);
  {
    std::string bytes = read_file((dir / "cloud.ply").string());
    bytes.back() = static_cast<char>(bytes.back() ^ 1);
    write_file_atomic((dir / "cloud.ply").string(), bytes);
  }
  auto r = run_tracemet("report " + q((dir / "steps.json").string()) + " --out " +
                            q((dir / "report").string()) + " --pdf off",
                        shared());
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("cloud.sha256"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("has changed since the result was written"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "report" / "report.json"));

  // A reconstruction summary that names another cloud's hash is not this cloud's.
  fs::copy_file(shared() / "out/cloud.ply", dir / "cloud.ply", fs::copy_options::overwrite_existing);
  Json summary = read_json_file((dir / "cloud.json").string());
  ASSERT_EQ(summary["cloud_sha256"], sha256_file_hex((dir / "cloud.ply").string()));
  summary["cloud_sha256"] = std::string(64, '0');
  write_file_atomic((dir / "cloud.json").string(), dump_json(summary));
  r = run_tracemet("report " + q((dir / "steps.json").string()) + " --out " +
                       q((dir / "report").string()) + " --pdf off",
                   shared());
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("cloud.json: cloud_sha256"), std::string::npos) << r.err;

  write_file_atomic((dir / "other.json").string(), "{\"schema\": \"tracemet.scan/1\"}\n");
  r = run_tracemet("report " + q((dir / "other.json").string()) + " --out " +
                       q((dir / "report").string()),
                   shared());
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("other.json: schema 'tracemet.scan/1'"), std::string::npos) << r.err;

  r = run_tracemet("report --out " + q((dir / "report").string()), shared());
  EXPECT_EQ(r.exit_code, 2) << r.err;
  r = run_tracemet("scan " + q((shared() / "scan").string()) + " --calib x.json --out " +
                       q((dir / "s").string()),
                   shared());
  EXPECT_EQ(r.exit_code, 2) << r.err;  // nothing to evaluate
  EXPECT_FALSE(fs::exists(dir / "s"));
}

// A malformed member of a result is an InputError naming it (exit 3), not a crash; an unknown
// verdict string is refused rather than counted as "not evaluated".
TEST_F(ReportCli, MalformedResultMembersAreErrorsNamingTheMember) {
  const fs::path dir = shared() / "malformed";
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (const char* f : {"cloud.ply", "cloud.json"}) fs::copy_file(shared() / "out" / f, dir / f);
  const Json good = read_json_file((shared() / "out/steps.json").string());
  struct Case {
    const char* member;
    std::function<void(Json&)> spoil;
  };
  const std::vector<Case> cases = {
      {"result.levels[0].offset_mm", [](Json& j) { j["result"]["levels"][0].erase("offset_mm"); }},
      {"result.levels[1].reference", [](Json& j) { j["result"]["levels"][1]["reference"] = "yes"; }},
      {"result.steps[2].decision.verdict",
       [](Json& j) { j["result"]["steps"][2]["decision"]["verdict"] = "PASS"; }},
      {"result.summary.up", [](Json& j) { j["result"]["summary"]["up"] = Json::array({1, 2}); }},
      {"result.linearity.slope", [](Json& j) { j["result"]["linearity"]["slope"] = "<b>"; }},
  };
  for (const Case& c : cases) {
    Json bad = good;
    c.spoil(bad);
    write_file_atomic((dir / "steps.json").string(), dump_json(bad));
    const auto r = run_tracemet("report " + q((dir / "steps.json").string()) + " --out " +
                                    q((dir / "report").string()) + " --pdf off",
                                shared());
    EXPECT_EQ(r.exit_code, 3) << c.member << ": " << r.err;
    EXPECT_NE(r.err.find(c.member), std::string::npos) << c.member << ": " << r.err;
    EXPECT_FALSE(fs::exists(dir / "report" / "report.json")) << c.member;
  }
}

// `tracemet report` on the results of the one-shot run gives the same results (a report can be
// made again later from the saved files).
TEST_F(ReportCli, ReportFromSavedResultsMatchesTheOneShotRun) {
  const fs::path dir = shared() / "again";
  fs::remove_all(dir);
  const auto r = run_tracemet("report " + q((shared() / "out/steps.json").string()) + " --out " +
                                  q(dir.string()) + " --pdf off --part P",
                              shared());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json a = report(), b = read_json_file((dir / "report.json").string());
  EXPECT_EQ(a["results"]["steps"]["steps"], b["results"]["steps"]["steps"]);
  EXPECT_EQ(a["results"]["steps"]["levels"], b["results"]["steps"]["levels"]);
  EXPECT_EQ(a["budgets"], b["budgets"]);
  EXPECT_EQ(a["verdicts"], b["verdicts"]);
  EXPECT_EQ(b["identification"]["part_id"], "P");
  EXPECT_EQ(schema_errors(dir / "report.json"), "");
}

}  // namespace
}  // namespace tracemet
