// The tracemet program on good and bad input: every bad input gives "error: ..." naming the
// file/line/field/frame, the documented exit code, and no output file.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "acquire/sim/sim_config.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "core/sha256.h"
#include "io/scan_dir.h"
#include "test_util.h"
#include "tools/cli_run.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

using test::RunResult;

RunResult run(const std::string& args, const fs::path& scratch) {
  return test::run_tracemet(args, scratch);
}

// A small scan of the default sensor: 6 frames across the middle of the step master.
class CliTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = test::binary_dir() / "test-scratch" / "CliTest.suite";
    fs::remove_all(root_);
    fs::create_directories(root_);
    sim::SimConfig config = sim::default_sim_config();
    const auto artefact = sim::make_artefact(config.artefact);
    const sim::ScanPlan plan = sim::plan_scan(config, *artefact);
    config.stage.frames = 6;
    config.stage.start_mm = plan.position_mm(plan.frames / 2);
    config.stage.auto_margin_mm = 0;
    write_file_atomic((root_ / "small.json").string(), dump_json(sim::to_json(config)));
    const RunResult r = run("simulate --config " + (root_ / "small.json").string() + " --out " +
                                (root_ / "scan").string() + " --seed 7",
                            root_);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static fs::path scan() { return root_ / "scan"; }
  static fs::path truth() { return root_ / "scan" / "truth.json"; }

  // A copy of the small scan to damage.
  fs::path copy_scan(const fs::path& dir) {
    fs::copy(scan(), dir, fs::copy_options::recursive);
    return dir;
  }
  // Makes scan.json agree with a deliberately changed file, so the damage reaches the reader
  // behind the hash check.
  static void rehash(const fs::path& dir, const std::string& rel) {
    Json m = read_json_file((dir / "scan.json").string());
    m["files"][rel] = sha256_file_hex((dir / rel).string());
    write_file_atomic((dir / "scan.json").string(), dump_json(m));
  }
  RunResult reconstruct(const fs::path& scan_dir, const fs::path& out) {
    return run("reconstruct " + scan_dir.string() + " --calib " + truth().string() + " --out " +
                   out.string(),
               out.parent_path());
  }

  static fs::path root_;
};
fs::path CliTest::root_;

TEST_F(CliTest, ReconstructsTheSmallScan) {
  const fs::path dir = test::scratch_dir();
  const RunResult r = reconstruct(scan(), dir / "cloud.ply");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "cloud.ply"));
  const Json summary = read_json_file((dir / "cloud.json").string());
  EXPECT_EQ(summary.at("frames").get<int>(), 6);
  // The default ROI is 1024 columns and the step master is wider than the ROI, so nearly
  // every column of every frame sees the stripe (the middle frames are not in a blind corner).
  EXPECT_GT(summary.at("points").get<int>(), 6 * 1000);
  EXPECT_EQ(summary.at("scan_id").get<std::string>(), sha256_file_hex((scan() / "scan.json").string()));
}

TEST_F(CliTest, MissingFrameIsNamed) {
  const fs::path dir = test::scratch_dir();
  const fs::path s = copy_scan(dir / "scan");
  fs::remove(s / "frames" / "000003.png");
  const RunResult r = reconstruct(s, dir / "cloud.ply");
  EXPECT_EQ(r.exit_code, 5);
  EXPECT_THAT(r.err, HasSubstr("error: "));
  EXPECT_THAT(r.err, HasSubstr("000003.png"));
  EXPECT_FALSE(fs::exists(dir / "cloud.ply"));
  EXPECT_FALSE(fs::exists(dir / "cloud.json"));
}

TEST_F(CliTest, CorruptPngIsNamedWithItsFrame) {
  const fs::path dir = test::scratch_dir();
  const fs::path s = copy_scan(dir / "scan");
  const fs::path frame = s / "frames" / "000002.png";
  const std::string bytes = read_file(frame.string());
  write_file_atomic(frame.string(), bytes.substr(0, bytes.size() / 3));
  // Behind an intact hash list the modification itself is caught first...
  RunResult r = reconstruct(s, dir / "cloud.ply");
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_THAT(r.err, HasSubstr("000002.png: SHA-256 does not match"));
  // ...and with a matching hash the PNG decoder names the frame.
  rehash(s, "frames/000002.png");
  r = reconstruct(s, dir / "cloud.ply");
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_THAT(r.err, HasSubstr("000002.png (frame 2)"));
  EXPECT_FALSE(fs::exists(dir / "cloud.ply"));
}

void rewrite_stage(const fs::path& s, const std::string& text) {
  write_file_atomic((s / "stage.csv").string(), text);
}

TEST_F(CliTest, StageLogProblemsNameTheLine) {
  const fs::path dir = test::scratch_dir();
  const std::string original = read_file((scan() / "stage.csv").string());
  std::vector<std::string> lines;
  {
    std::istringstream is(original);
    for (std::string l; std::getline(is, l);) lines.push_back(l);
  }
  ASSERT_EQ(lines.size(), 7u);  // header + 6 frames
  auto join = [](const std::vector<std::string>& v) {
    std::string s;
    for (const auto& l : v) s += l + "\n";
    return s;
  };
  struct Case {
    std::string name, text, expect;
  };
  std::vector<std::string> fewer(lines.begin(), lines.end() - 1);
  std::vector<std::string> swapped = lines;
  std::swap(swapped[3], swapped[4]);
  // Swapping rows also swaps frame indices; keep indices in order and swap only positions.
  swapped[3] = "2," + lines[4].substr(lines[4].find(',') + 1);
  swapped[4] = "3," + lines[3].substr(lines[3].find(',') + 1);
  std::vector<std::string> nan = lines;
  nan[2] = "1,nan,0.01";
  const std::vector<Case> cases = {
      {"fewer", join(fewer), "has 5 rows but the scan has 6 frames"},
      {"nonmonotonic", join(swapped), "stage.csv:5: position_mm"},
      {"nan", join(nan), "stage.csv:3: position_mm"},
  };
  for (const auto& c : cases) {
    const fs::path s = copy_scan(dir / ("scan-" + c.name));
    rewrite_stage(s, c.text);
    rehash(s, "stage.csv");
    const fs::path out = dir / (c.name + ".ply");
    const RunResult r = reconstruct(s, out);
    EXPECT_EQ(r.exit_code, 3) << c.name << ": " << r.err;
    EXPECT_THAT(r.err, HasSubstr(c.expect)) << c.name;
    EXPECT_FALSE(fs::exists(out)) << c.name;
    EXPECT_FALSE(fs::exists(fs::path(out).replace_extension(".json"))) << c.name;
  }
}

TEST_F(CliTest, ConfigErrorsNameTheField) {
  const fs::path dir = test::scratch_dir();
  Json base = read_json_file((root_ / "small.json").string());
  struct Case {
    std::string name;
    Json config;
    std::string expect;
  };
  Json unknown = base;
  unknown["stage"]["pich_mm"] = 0.01;
  Json non_unit = base;
  non_unit["laser"]["plane"]["normal"] = {0.0, -0.9, 0.5};
  Json bad_depth = base;
  bad_depth["bit_depth"] = 10;
  const std::vector<Case> cases = {{"unknown", unknown, "pich_mm"},
                                   {"nonunit", non_unit, "normal"},
                                   {"depth", bad_depth, "bit_depth"}};
  for (const auto& c : cases) {
    const fs::path cfg = dir / (c.name + ".json");
    write_file_atomic(cfg.string(), dump_json(c.config));
    const fs::path out = dir / ("scan-" + c.name);
    const RunResult r = run("simulate --config " + cfg.string() + " --out " + out.string(), dir);
    EXPECT_EQ(r.exit_code, 3) << c.name << ": " << r.err;
    EXPECT_THAT(r.err, HasSubstr(cfg.string())) << c.name;
    EXPECT_THAT(r.err, HasSubstr(c.expect)) << c.name;
    EXPECT_FALSE(fs::exists(out)) << c.name;
  }
}

TEST_F(CliTest, CalibrationWithNonUnitNormalIsRejected) {
  const fs::path dir = test::scratch_dir();
  Json truth_json = read_json_file(truth().string());
  Json calib = truth_json.at("calibration");
  calib["laser_plane"]["normal"] = {0.0, 0.0, 2.0};
  write_file_atomic((dir / "calib.json").string(), dump_json(calib));
  const RunResult r = run("reconstruct " + scan().string() + " --calib " + (dir / "calib.json").string() +
                              " --out " + (dir / "c.ply").string(),
                          dir);
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_THAT(r.err, HasSubstr("calib.json: laser_plane.normal: must be a unit vector"));
  EXPECT_FALSE(fs::exists(dir / "c.ply"));
}

TEST_F(CliTest, NeverOverwritesAScanAndNeverWritesIntoOne) {
  const fs::path dir = test::scratch_dir();
  const std::string before = read_file((scan() / "scan.json").string());
  RunResult r = run("simulate --config " + (root_ / "small.json").string() + " --out " + scan().string(), dir);
  EXPECT_EQ(r.exit_code, 5);
  EXPECT_THAT(r.err, HasSubstr("already exists"));
  EXPECT_EQ(read_file((scan() / "scan.json").string()), before);
  r = reconstruct(scan(), scan() / "cloud.ply");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_FALSE(fs::exists(scan() / "cloud.ply"));
}

TEST_F(CliTest, OutputsNeverOverwriteInputs) {
  const fs::path dir = test::scratch_dir();
  // The summary path defaults to CLOUD.json: with --calib cal.json and --out cal.ply it would
  // replace the calibration.
  const fs::path calib = dir / "cal.json";
  fs::copy_file(truth(), calib);
  const std::string before = read_file(calib.string());
  RunResult r = run("reconstruct " + scan().string() + " --calib " + calib.string() + " --out " +
                        (dir / "cal.ply").string(),
                    dir);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("would overwrite the input"));
  EXPECT_EQ(read_file(calib.string()), before);
  EXPECT_FALSE(fs::exists(dir / "cal.ply"));
  // steps --out onto its own cloud.
  ASSERT_EQ(reconstruct(scan(), dir / "cloud.ply").exit_code, 0);
  const std::string cloud_before = read_file((dir / "cloud.ply").string());
  r = run("steps " + (dir / "cloud.ply").string() + " --out " + (dir / "cloud.ply").string(), dir);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(read_file((dir / "cloud.ply").string()), cloud_before);
}

// The small scan crosses only the middle of the step master: one level, so "steps" must
// refuse with the numerical-failure code rather than invent a step.
TEST_F(CliTest, StepsOnASingleLevelIsANumericalFailure) {
  const fs::path dir = test::scratch_dir();
  ASSERT_EQ(reconstruct(scan(), dir / "cloud.ply").exit_code, 0);
  const RunResult r = run("steps " + (dir / "cloud.ply").string() + " --truth " +
                              truth().string() + " --out " + (dir / "steps.json").string(),
                          dir);
  EXPECT_EQ(r.exit_code, 4) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr("level"));
  EXPECT_FALSE(fs::exists(dir / "steps.json"));
}

TEST_F(CliTest, HostileInputsAreErrorsNotCrashes) {
  const fs::path dir = test::scratch_dir();
  // A PLY header claiming more vertices than the file holds.
  write_file_atomic((dir / "huge.ply").string(),
                    "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\n"
                    "property double x\nproperty double y\nproperty double z\nend_header\n");
  RunResult r = run("steps " + (dir / "huge.ply").string(), dir);
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_THAT(r.err, HasSubstr("huge.ply"));
  // A number beyond double range in a config.
  std::string cfg = read_file((root_ / "small.json").string());
  cfg.replace(cfg.find("\"pitch_mm\": "), 12, "\"pitch_mm\": 1e999, \"x\": ");
  write_file_atomic((dir / "overflow.json").string(), cfg);
  r = run("simulate --config " + (dir / "overflow.json").string() + " --out " +
              (dir / "scan").string(),
          dir);
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_THAT(r.err, HasSubstr("overflow.json"));
  EXPECT_FALSE(fs::exists(dir / "scan"));
}

// `evaluate spheres` on bad input: bad option values are usage errors naming the option (exit 2),
// a certificate of the wrong type or a cloud without the certified sphere input errors (exit 3);
// never an output file.
TEST_F(CliTest, EvaluateSpheresBadInputNamesTheProblem) {
  const fs::path dir = test::scratch_dir();
  ASSERT_EQ(reconstruct(scan(), dir / "cloud.ply").exit_code, 0);
  const fs::path certs = fs::path(TRACEMET_SOURCE_DIR) / "artefacts" / "certificates";
  const std::string base = "evaluate spheres " + (dir / "cloud.ply").string() + " --out " +
                           (dir / "r.json").string() + " --artefact ";
  const std::string sphere = (certs / "sim_sphere_3mm.json").string();
  struct Case {
    std::string args;
    int exit_code;
    std::string says;
  };
  for (const Case& c :
       {Case{sphere + " --form-mpe-um -1", 2, "--form-mpe-um"},
        Case{sphere + " --mc-trials 5", 2, "--mc-trials"},
        Case{sphere + " --threads many", 2, "--threads"},
        Case{(certs / "sim_step_master_20_50_100_300um.json").string(), 3, "not a ball_bar or sphere"},
        // The small scan shows the step master: no 3 mm sphere in it.
        Case{sphere, 3, "found 0 of the 1 spheres"}}) {
    const RunResult r = run(base + c.args, dir);
    EXPECT_EQ(r.exit_code, c.exit_code) << c.args << r.err;
    EXPECT_THAT(r.err, HasSubstr(c.says)) << c.args;
    EXPECT_FALSE(fs::exists(dir / "r.json")) << c.args;
  }
}

TEST_F(CliTest, UsageErrors) {
  const fs::path dir = test::scratch_dir();
  EXPECT_EQ(run("frobnicate", dir).exit_code, 2);
  RunResult r = run("reconstruct " + scan().string() + " --calib x.json --out y.ply --bogus 1", dir);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("unknown option --bogus"));
  r = run("reconstruct " + scan().string() + " --out y.ply", dir);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--calib"));
  r = run("reconstruct " + scan().string() + " --calib " + truth().string() + " --out " +
              (dir / "y.ply").string() + " --extractor median",
          dir);
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_THAT(r.err, HasSubstr("median"));
}

}  // namespace
}  // namespace tracemet
