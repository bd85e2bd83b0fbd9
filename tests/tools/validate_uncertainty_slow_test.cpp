// Acceptance of issue 8's uncertainty validation (ctest label "slow", not in the default run):
// `tracemet verify artefacts/plans/default_step_master.json --validate-uncertainty 200` on the
// nominal simulated system (seeds 1..200, the step master's true heights drawn from its
// certificate per repeat) must give, for every step-height check (kind step_error), a coverage
// of |E| <= U(E) in [0.93, 0.98].
//
// Where the band comes from: the acceptance; U is stated at k from ν_eff for p = 95 %
// (GUM 6.2, G.6: k = 2 ≈ 95 % for a normal error), and 200 repeats estimate a true 0.95 with a
// binomial standard deviation of 0.015, so the band is about −1.3σ .. +2σ around 0.95. Even
// a perfectly stated U (true coverage 0.95) puts one check outside the band with probability
// 0.087 (binomial, 186..196 of 200 inside), so four independent checks would miss it in ~30 %
// of seed sets; the seeds are fixed, so this test's outcome is reproducible, and its figures
// are printed.
// Measured 2026-12-24 (seeds 1..200): before the robust fit's u became the M-estimator
// sandwich (evaluate/parallel_planes.h) L1 0.930, L2 0.960, L3 0.940, L4 0.925 (one repeat
// below the band); after it L1 0.935, L2 0.965, L3 0.940, L4 0.940 (29 min for the step master's
// 200 repeats on two shared cores, measured with a copy of the plan without the ball bar, whose
// repeats are independent of the step checks'). The band is the and is not widened.
// The linearity and sphere-spacing checks' coverages are printed, not asserted (the issue
// accepts step heights). Since the run above the linearity's U is the 95 % simultaneous bound of
// the deviations (evaluate/verification_checks.h; before, 2u at the worst level covered 0.84),
// and the default plan has a ball bar (whose true distance is drawn from its certificate too),
// so the run takes about twice as long (~1 h on two cores).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "core/file_util.h"
#include "core/json_reader.h"
#include "test_util.h"
#include "tools/cli_run.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;

constexpr int kRepeats = 200;          // issue 8 acceptance: --validate-uncertainty 200
constexpr double kCoverageMin = 0.93;  // issue 8 acceptance band, see the file comment
constexpr double kCoverageMax = 0.98;

// TRACEMET_VALIDATE_UNCERTAINTY_REPEATS overrides kRepeats for a quick look while developing
// (the band is only asserted at kRepeats or more).
int repeats() {
  const char* env = std::getenv("TRACEMET_VALIDATE_UNCERTAINTY_REPEATS");
  return env ? std::max(10, std::atoi(env)) : kRepeats;
}

TEST(ValidateUncertaintySlow, DefaultPlanStepHeightCoverageIsNearNinetyFivePercent) {
  const fs::path d = test::binary_dir() / "test-scratch" / "ValidateUncertaintySlow";
  fs::remove_all(d);
  fs::create_directories(d);
  const int n = repeats();
  const std::string plan =
      (fs::path(TRACEMET_SOURCE_DIR) / "artefacts/plans/default_step_master.json").string();
  const auto t0 = std::chrono::steady_clock::now();
  const auto r =
      test::run_tracemet("verify '" + plan + "' --validate-uncertainty " + std::to_string(n) +
                             " --out '" + (d / "out").string() + "' --threads 2",
                         d);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(r.exit_code == 0 || r.exit_code == 1) << r.err;  // 1: some check flagged
  const fs::path json = d / "out/uncertainty_validation.json";
  EXPECT_EQ(test::json_schema_errors(
                fs::path(TRACEMET_SOURCE_DIR) / "reports/schema/uncertainty_validation.schema.json",
                json),
            "");
  const Json v = read_json_file(json.string());
  std::printf("%d repeats (seeds %llu..%llu) in %.0f s\n", n,
              v["scans"][0]["repeats"][0]["seed"].get<unsigned long long>(),
              v["scans"][0]["repeats"][n - 1]["seed"].get<unsigned long long>(), seconds);
  int step_checks = 0;
  for (const Json& c : v["checks"]) {
    const std::string id = c["check_id"];
    const double coverage = c["coverage"];
    std::printf(
        "  %-16s n %d coverage %.3f [%.3f, %.3f]  k %.2f..%.2f  E_n mean %+.3f std %.3f "
        "q05 %+.3f q95 %+.3f  %s\n",
        id.c_str(), c["n"].get<int>(), coverage, c["coverage_interval_95"][0].get<double>(),
        c["coverage_interval_95"][1].get<double>(), c["k"]["min"].get<double>(),
        c["k"]["max"].get<double>(), c["en"]["mean"].get<double>(), c["en"]["std"].get<double>(),
        c["en"]["q05"].get<double>(), c["en"]["q95"].get<double>(),
        c["flag"].get<std::string>().c_str());
    EXPECT_EQ(c["n"], n) << id;
    if (c["kind"] != "step_error") continue;
    ++step_checks;
    if (n < kRepeats) continue;
    EXPECT_GE(coverage, kCoverageMin) << id << ": " << c["reason"];
    EXPECT_LE(coverage, kCoverageMax) << id << ": " << c["reason"];
  }
  EXPECT_EQ(step_checks, 4);  // L1..L4 of the certificate
  if (n < kRepeats) GTEST_SKIP() << "only " << n << " repeats: the band is not asserted";
}

}  // namespace
}  // namespace tracemet
