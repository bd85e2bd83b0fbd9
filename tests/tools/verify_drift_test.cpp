// Issue 8 acceptance: ten `tracemet verify` runs of a slowly drifting simulated scanner build a
// history whose control chart flags the drift before the values leave their MPE.
//
// The drift: the magnification error grows by 0.005 % per run (run i: −5e-5·i), seen by the
// sphere spacing of the default ball bar (preset default_ball_bar, 8.85 mm): −0.1 % gives
// −4.85 µm (seed 1), so each run adds about −0.24 µm to SD (nominal −0.06 µm, U 0.30 µm, MPE
// 2 µm as in the shipped plan) and the value leaves ±2 µm at run 9 or 10. Each run has its own
// seed (1 + i), as nightly scans have their own noise. The chart (evaluate/control_chart.h,
// expanding baseline, ≥ 5 points, ±3σ from MR̄/1.128, run of 7) first judges run 6; a drift of
// 0.24 µm per run puts run 6 about 0.6 µm from the mean of runs 1-5 against 3σ ≈ 0.65 µm, so
// the flag is expected at run 6 or 7 — 2 to 4 runs before the MPE is exceeded.
#include <gtest/gtest.h>

#include <filesystem>

#include "core/file_util.h"
#include "core/json_reader.h"
#include "evaluate/verification_history.h"
#include "test_util.h"
#include "tools/cli_run.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;
using test::run_tracemet;

constexpr int kRuns = 10;
constexpr double kMagnificationDriftPerRun = -5e-5;  // relative, per run
constexpr double kMpeMm = 2e-3;                      // the shipped plan's sphere-spacing MPE

std::string source(const std::string& rel) { return (fs::path(TRACEMET_SOURCE_DIR) / rel).string(); }

TEST(VerifyDrift, ControlChartFlagsASlowDriftBeforeTheMpeIsExceeded) {
  const fs::path d = test::binary_dir() / "test-scratch" / "VerifyDrift";
  fs::remove_all(d);
  fs::create_directories(d);
  const fs::path history = d / "history.sqlite";
  Json last;
  for (int i = 0; i < kRuns; ++i) {
    const Json plan = {
        {"schema", "tracemet.verification_plan/1"},
        {"id", "drift"},
        {"description", "ball bar, magnification drifting by 0.005 % per run"},
        {"decision_rule", "iso14253_guard_banded"},
        {"artefacts",
         {{"ball_bar", {{"certificate", source("artefacts/certificates/sim_ball_bar_8p85mm.json")}}}}},
        {"scans",
         {{"bar",
           {{"type", "simulated"},
            {"preset", "default_ball_bar"},
            {"seed", 1 + i},
            {"fault", {{"magnification_relative", kMagnificationDriftPerRun * i}}}}}}},
        {"checks",
         Json::array({{{"id", "sphere_spacing"},
                       {"kind", "sphere_spacing"},
                       {"artefact", "ball_bar"},
                       {"scan", "bar"},
                       {"mpe_um", kMpeMm * 1e3}}})}};
    const fs::path plan_path = d / ("plan-" + std::to_string(i) + ".json");
    write_file_atomic(plan_path.string(), plan.dump(2));
    const fs::path out = d / ("run-" + std::to_string(i));
    const auto r = run_tracemet("verify '" + plan_path.string() + "' --history '" +
                                    history.string() + "' --out '" + out.string() + "'",
                                d);
    // 0 pass, 1 fail, 6 inconclusive: all are runs that finished.
    ASSERT_TRUE(r.exit_code == 0 || r.exit_code == 1 || r.exit_code == 6) << r.out << r.err;
    last = read_json_file((out / "verification.json").string());
  }
  EXPECT_EQ(VerificationHistory(history.string()).record_count(), kRuns);
  ASSERT_EQ(last["checks"].size(), 1u);
  const Json& chart = last["checks"][0]["control_chart"];
  const Json& summary = chart["summary"];
  ASSERT_EQ(summary["points"], kRuns);
  for (const Json& p : chart["points"])
    std::printf("%-40s SD %+.3f um  U %.3f um  flagged %d  exceeds MPE %d\n",
                p["label"].get<std::string>().c_str(), p["value"].get<double>() * 1e3,
                p["U"].get<double>() * 1e3, p["flagged"].get<bool>(), p["exceeds_mpe"].get<bool>());
  // The drift does leave the MPE within the ten runs, and the chart flags it earlier.
  ASSERT_FALSE(summary["first_mpe_exceeded_index"].is_null());
  ASSERT_FALSE(summary["first_flagged_index"].is_null());
  const int flagged = summary["first_flagged_index"], exceeded = summary["first_mpe_exceeded_index"];
  EXPECT_LT(flagged, exceeded);
  // At the first flag the value is still inside its MPE and the run's verdict was a pass.
  const Json& p = chart["points"][flagged];
  EXPECT_LT(std::abs(p["value"].get<double>()), kMpeMm);
  const Json first_flagged_run =
      read_json_file((d / ("run-" + std::to_string(flagged)) / "verification.json").string());
  EXPECT_EQ(first_flagged_run["checks"][0]["verdict"], "pass");
  EXPECT_TRUE(first_flagged_run["checks"][0]["control_chart"]["summary"]["latest_flagged"]);
  // The report of the last run shows the flag.
  const std::string html = read_file((d / ("run-" + std::to_string(kRuns - 1)) / "verification.html").string());
  EXPECT_NE(html.find("id=\"chart-sphere_spacing\""), std::string::npos);
}

}  // namespace
}  // namespace tracemet
