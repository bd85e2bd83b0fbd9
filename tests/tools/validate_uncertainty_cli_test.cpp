// `tracemet verify --validate-uncertainty N` end to end, the mechanics (issue 8; ~1-2 min): 10
// repeats of the shipped default plan give uncertainty_validation.json (validated against
// reports/schema/uncertainty_validation.schema.json by Debian python3-jsonschema) with n = 10
// per check, seeds plan seed + i, drawn artefact heights, statistics consistent with the
// per-repeat values, an exit code that follows the flags, and the history untouched; bad N, a
// plan of recorded scans only and a certificate that is not the simulator's truth are errors
// that leave nothing behind. The coverage itself is asserted by validate_uncertainty_slow_test.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "core/file_util.h"
#include "core/json_reader.h"
#include "test_util.h"
#include "tools/cli_run.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;
using test::run_tracemet;

constexpr int kExitFlagged = 1, kExitUsage = 2, kExitInvalidInput = 3;
constexpr int kRepeats = 10;  // the smallest N the command accepts

fs::path scratch(const std::string& name) {
  const fs::path d = test::binary_dir() / "test-scratch" / ("ValidateUncertaintyCli." + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}
std::string source(const std::string& rel) {
  return (fs::path(TRACEMET_SOURCE_DIR) / rel).string();
}
std::string q(const std::string& s) { return "'" + s + "'"; }
std::string default_plan() { return source("artefacts/plans/default_step_master.json"); }

TEST(ValidateUncertaintyCli, TenRepeatsOfTheDefaultPlanWriteConsistentStatisticsAndNoHistory) {
  const fs::path d = scratch("Default");
  // A history with one verification run in it, to prove it stays byte for byte.
  ASSERT_EQ(run_tracemet("verify " + q(default_plan()) + " --history " +
                             q((d / "h.sqlite").string()) + " --out " + q((d / "verify").string()),
                         d)
                .exit_code,
            0);
  const std::string history_bytes = read_file((d / "h.sqlite").string());

  const auto r =
      run_tracemet("verify " + q(default_plan()) + " --validate-uncertainty " +
                       std::to_string(kRepeats) + " --history " + q((d / "h.sqlite").string()) +
                       " --out " + q((d / "out").string()) + " --threads 2",
                   d);
  ASSERT_TRUE(r.exit_code == 0 || r.exit_code == kExitFlagged) << r.out << r.err;
  const fs::path json = d / "out/uncertainty_validation.json";
  EXPECT_EQ(
      test::json_schema_errors(source("reports/schema/uncertainty_validation.schema.json"), json),
      "");
  const Json v = read_json_file(json.string());
  EXPECT_EQ(read_file((d / "h.sqlite").string()), history_bytes);
  EXPECT_EQ(v["history"]["appended"], false);
  // Only the validation's two files: no per-repeat scans or reports left, no verification.json.
  EXPECT_FALSE(fs::exists(d / "out/verification.json"));
  EXPECT_FALSE(fs::exists(d / "out/repeats"));
  EXPECT_TRUE(fs::exists(d / "out/uncertainty_validation.html"));

  // Seeds: the plan's seed 1 + i; the artefact's true heights drawn per repeat from the
  // certificate (U = 0.05 µm at k = 2 per step, so within 5u = 0.125 µm of 20/70/170/470 µm).
  // The default plan's two scans in name order: the ball bar, then the step master.
  ASSERT_EQ(v["scans"].size(), 2u);
  ASSERT_EQ(v["scans"][0]["id"], "sim_ball_bar");
  ASSERT_EQ(v["scans"][1]["id"], "sim_default");
  const Json& scan = v["scans"][1];
  EXPECT_EQ(scan["artefact_draw"]["drawn"], true);
  ASSERT_EQ(scan["repeats"].size(), static_cast<std::size_t>(kRepeats));
  const double certified_um[] = {0, 20, 70, 170, 470};
  for (int i = 0; i < kRepeats; ++i) {
    const Json& rep = scan["repeats"][i];
    EXPECT_EQ(rep["seed"].get<std::uint64_t>(), 1u + static_cast<std::uint64_t>(i));
    ASSERT_EQ(rep["artefact_heights_mm"].size(), 5u);
    EXPECT_EQ(rep["artefact_heights_mm"][0].get<double>(), 0.0);  // the reference level
    for (int j = 1; j < 5; ++j) {
      const double h_um = 1e3 * rep["artefact_heights_mm"][j].get<double>();
      EXPECT_NEAR(h_um, certified_um[j], 5 * 0.025) << "repeat " << i << " level " << j;
      EXPECT_NE(h_um, certified_um[j]);
    }
  }
  EXPECT_NE(scan["repeats"][0]["artefact_heights_mm"], scan["repeats"][1]["artefact_heights_mm"]);
  // The ball bar's true centre distance likewise (U = 0.3 µm at k = 2: within 5u = 0.75 µm).
  const Json& bar = v["scans"][0];
  EXPECT_EQ(bar["artefact_draw"]["drawn"], true);
  ASSERT_EQ(bar["repeats"].size(), static_cast<std::size_t>(kRepeats));
  for (const Json& rep : bar["repeats"]) {
    ASSERT_EQ(rep["artefact_heights_mm"].size(), 1u);
    EXPECT_NEAR(rep["artefact_heights_mm"][0].get<double>(), 8.845903006477066, 5 * 0.15e-3);
  }

  // Every check of the plan, n = 10, and the statistics follow from the recorded repeats.
  ASSERT_EQ(v["checks"].size(), 6u);  // sphere_spacing, step_error.L1..L4, linearity
  Json flagged = Json::array();
  for (const Json& c : v["checks"]) {
    const std::string id = c["check_id"];
    EXPECT_EQ(c["n"], kRepeats) << id;
    ASSERT_EQ(c["repeats"].size(), static_cast<std::size_t>(kRepeats)) << id;
    int covered = 0,
        binned = c["histogram"]["below"].get<int>() + c["histogram"]["above"].get<int>();
    double sum_en = 0;
    for (const Json& rep : c["repeats"]) {
      covered += std::abs(rep["value_mm"].get<double>()) <= rep["U_mm"].get<double>();
      sum_en += rep["value_mm"].get<double>() / rep["U_mm"].get<double>();
    }
    for (const Json& n : c["histogram"]["counts"]) binned += n.get<int>();
    EXPECT_EQ(c["covered"], covered) << id;
    EXPECT_DOUBLE_EQ(c["coverage"].get<double>(), covered / static_cast<double>(kRepeats)) << id;
    EXPECT_NEAR(c["en"]["mean"].get<double>(), sum_en / kRepeats, 1e-12) << id;
    EXPECT_EQ(binned, kRepeats) << id;
    EXPECT_LE(c["en"]["q05"].get<double>(), c["en"]["q50"].get<double>()) << id;
    EXPECT_LE(c["en"]["q50"].get<double>(), c["en"]["q95"].get<double>()) << id;
    const double cov = c["coverage"];
    EXPECT_EQ(c["flag"], cov < 0.90 ? "too_small" : cov > 0.995 ? "too_large" : "ok") << id;
    if (c["flag"] != "ok") flagged.push_back(id);
  }
  EXPECT_EQ(v["checks"][0]["check_id"], "sphere_spacing");
  EXPECT_EQ(v["checks"][1]["check_id"], "step_error.L1");
  EXPECT_EQ(v["checks"][5]["check_id"], "linearity");
  EXPECT_EQ(v["overall"]["flagged"], flagged);
  EXPECT_EQ(r.exit_code, flagged.empty() ? 0 : kExitFlagged);
  EXPECT_EQ(v["overall"]["exit_code"], r.exit_code);

  const std::string html = read_file((d / "out/uncertainty_validation.html").string());
  for (const char* id :
       {"id=\"validation-overall\"", "id=\"coverage-table\"", "id=\"coverage-row-step_error_L1\"",
        "id=\"histogram-linearity\"", "id=\"validation-scans-table\"", "default-src 'none'"})
    EXPECT_NE(html.find(id), std::string::npos) << id;
  EXPECT_EQ(html.find("<script"), std::string::npos);
}

TEST(ValidateUncertaintyCli, BadRepeatCountsAreUsageErrors) {
  const fs::path d = scratch("BadN");
  for (const char* n : {"0", "1", "9", "ten", "-5"}) {
    const auto r = run_tracemet("verify " + q(default_plan()) + " --validate-uncertainty " + n +
                                    " --out " + q((d / "out").string()),
                                d);
    EXPECT_EQ(r.exit_code, kExitUsage) << n << r.err;
    EXPECT_NE(r.err.find("--validate-uncertainty"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(d / "out")) << n;
  }
  const auto r = run_tracemet(
      "verify " + q(default_plan()) + " --validate-uncertainty 5 --out " + q((d / "out").string()),
      d);
  EXPECT_NE(r.err.find("at least 10"), std::string::npos) << r.err;
  // A verification run (no --validate-uncertainty) still needs its history.
  const auto h =
      run_tracemet("verify " + q(default_plan()) + " --out " + q((d / "out").string()), d);
  EXPECT_EQ(h.exit_code, kExitUsage);
  EXPECT_NE(h.err.find("--history"), std::string::npos) << h.err;
}

TEST(ValidateUncertaintyCli, RecordedScansAndAForeignCertificateAreInputErrors) {
  const fs::path d = scratch("BadPlan");
  const std::string cert = source("artefacts/certificates/sim_step_master_20_50_100_300um.json");
  // A "recorded" scan directory: the plan reader needs scan.json and a calibration file to
  // exist; the validation refuses before reading them.
  fs::create_directories(d / "recorded");
  write_file_atomic((d / "recorded/scan.json").string(), "{}");
  const std::string recorded = (d / "recorded.json").string();
  write_file_atomic(recorded,
                    "{\"schema\": \"tracemet.verification_plan/1\", \"id\": \"rec\", "
                    "\"decision_rule\": \"iso14253_guard_banded\", \"artefacts\": {\"m\": "
                    "{\"certificate\": \"" +
                        cert +
                        "\"}}, \"scans\": {\"bench\": {\"type\": "
                        "\"recorded\", \"dir\": \"recorded\", \"calibration\": \"" +
                        cert +
                        "\"}}, "
                        "\"checks\": [{\"kind\": \"linearity\", \"artefact\": \"m\", \"scan\": "
                        "\"bench\", \"mpe_percent\": 0.1}]}");
  auto r = run_tracemet(
      "verify " + q(recorded) + " --validate-uncertainty 10 --out " + q((d / "out").string()), d);
  EXPECT_EQ(r.exit_code, kExitInvalidInput) << r.err;
  EXPECT_NE(r.err.find("recorded scans cannot be repeated"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("bench"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d / "out"));

  // The Cera step master example certificate (20, 50, 100, 300 µm above its reference level) on
  // the simulator's levels 20, 70, 170, 470 µm above level 0: the values would not be errors.
  const std::string foreign = (d / "foreign.json").string();
  write_file_atomic(
      foreign,
      "{\"schema\": \"tracemet.verification_plan/1\", \"id\": \"foreign\", "
      "\"decision_rule\": \"iso14253_guard_banded\", \"artefacts\": {\"m\": "
      "{\"certificate\": \"" +
          source("artefacts/certificates/mitutoyo_cera_step_master_300c_example.json") +
          "\"}}, \"scans\": {\"sim\": {\"type\": \"simulated\", \"preset\": "
          "\"default_step_master\", \"seed\": 1}}, \"checks\": [{\"kind\": "
          "\"linearity\", \"artefact\": \"m\", \"scan\": \"sim\", \"mpe_percent\": "
          "0.1}]}");
  r = run_tracemet(
      "verify " + q(foreign) + " --validate-uncertainty 10 --out " + q((d / "out").string()), d);
  EXPECT_EQ(r.exit_code, kExitInvalidInput) << r.err;
  EXPECT_NE(r.err.find("no level of the simulated artefact"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("mitutoyo_cera_step_master_300c_example.json"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d / "out"));
}

}  // namespace
}  // namespace tracemet
