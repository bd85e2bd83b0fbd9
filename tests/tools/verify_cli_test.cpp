// `tracemet verify` end to end (issue 8): the shipped default plan on the nominal simulated
// system and with each simulated sensor fault of the issue (laser plane tilted 0.5°, stage
// direction off by 0.2°, magnification off by ±0.1 %), two concurrent runs on one history, and
// bad input. The
// report is validated against reports/schema/verification.schema.json (Debian
// python3-jsonschema, as report_cli_test does); the history is read back through
// evaluate/verification_history.h.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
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

constexpr int kExitFail = 1, kExitInvalidInput = 3;

fs::path scratch(const std::string& name) {
  const fs::path d = test::binary_dir() / "test-scratch" / ("VerifyCli." + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}
std::string source(const std::string& rel) { return (fs::path(TRACEMET_SOURCE_DIR) / rel).string(); }
std::string certificate() { return source("artefacts/certificates/sim_step_master_20_50_100_300um.json"); }
std::string q(const std::string& s) { return "'" + s + "'"; }

std::string verify_args(const std::string& plan, const fs::path& history, const fs::path& out) {
  return "verify " + q(plan) + " --history " + q(history.string()) + " --out " + q(out.string());
}

std::string schema_errors(const std::string& schema, const fs::path& file) {
  return test::json_schema_errors(schema, file);
}

// A plan of the default step-master scan (preset default_step_master, seed 1) with `fault`
// (a JSON object, "" for none) and `checks` (a JSON array).
std::string write_plan(const fs::path& dir, const std::string& id, const std::string& fault,
                       const std::string& checks) {
  const std::string text =
      "{\"schema\": \"tracemet.verification_plan/1\", \"id\": \"" + id +
      "\", \"decision_rule\": \"iso14253_guard_banded\", \"artefacts\": {\"step_master\": "
      "{\"certificate\": \"" + certificate() + "\"}}, \"scans\": {\"sim\": {\"type\": "
      "\"simulated\", \"preset\": \"default_step_master\", \"seed\": 1" +
      (fault.empty() ? "" : ", \"fault\": " + fault) + "}}, \"checks\": " + checks + "}";
  const fs::path p = dir / (id + ".json");
  write_file_atomic(p.string(), text);
  return p.string();
}

// The checks of the shipped default plan: step error MPE 1 µm, linearity 0.1 % (their sources
// are in artefacts/plans/default_step_master.json).
constexpr const char* kDefaultChecks =
    "[{\"id\": \"step_error\", \"kind\": \"step_error\", \"artefact\": \"step_master\", "
    "\"scan\": \"sim\", \"steps\": \"all\", \"mpe_um\": 1.0}, {\"id\": \"linearity\", \"kind\": "
    "\"linearity\", \"artefact\": \"step_master\", \"scan\": \"sim\", \"mpe_percent\": 0.1}]";

// The shipped default plan (step master and ball bar) with `fault` applied to every simulated
// scan, written into `dir` (certificate paths made absolute).
std::string write_default_plan_with_fault(const fs::path& dir, const std::string& id,
                                          const Json& fault) {
  Json plan = read_json_file(source("artefacts/plans/default_step_master.json"));
  plan["id"] = id;
  for (auto& [name, artefact] : plan["artefacts"].items())
    artefact["certificate"] =
        (fs::path(source("artefacts/plans")) / artefact["certificate"].get<std::string>())
            .lexically_normal()
            .string();
  for (auto& [name, scan] : plan["scans"].items()) scan["fault"] = fault;
  const fs::path p = dir / (id + ".json");
  write_file_atomic(p.string(), plan.dump(2));
  return p.string();
}

Json scan(const Json& verification, const std::string& id) {
  for (const auto& s : verification["scans"])
    if (s["id"] == id) return s;
  ADD_FAILURE() << "no scan " << id;
  return Json();
}

// The ids of the failed checks, sorted (their order in the report follows the scans').
std::vector<std::string> sorted_ids(const Json& ids) {
  std::vector<std::string> v = ids.get<std::vector<std::string>>();
  std::sort(v.begin(), v.end());
  return v;
}

Json check(const Json& verification, const std::string& id) {
  for (const auto& c : verification["checks"])
    if (c["check_id"] == id) return c;
  ADD_FAILURE() << "no check " << id;
  return Json();
}

constexpr double kNominalProbingSizeMm = 0.108e-3, kProbingSizeScatterMm = 0.026e-3;
constexpr double kNominalProbingFormMm = 7.030e-3, kProbingFormScatterMm = 0.175e-3;

TEST(VerifyCli, DefaultPlanPassesOnTheNominalSystemAndRecordsEveryCheck) {
  const fs::path d = scratch("Default");
  const auto r = run_tracemet(verify_args(source("artefacts/plans/default_step_master.json"),
                                          d / "h.sqlite", d / "out"), d);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const fs::path json = d / "out/verification.json";
  EXPECT_EQ(schema_errors(source("reports/schema/verification.schema.json"), json), "");
  const Json v = read_json_file(json.string());
  EXPECT_EQ(v["overall"]["verdict"], "pass");
  // step_error.L1..L4, linearity, sphere_spacing, flatness_error, probing_size, probing_form
  ASSERT_EQ(v["checks"].size(), 9u);
  for (const auto& c : v["checks"]) EXPECT_EQ(c["verdict"], "pass") << c["check_id"];
  EXPECT_EQ(check(v, "step_error.L2")["mpe_zone_mm"], Json::array({-1e-3, 1e-3}));
  // Linearity's zone: 0.1 % of the certified full scale (470 µm) = 0.47 µm.
  EXPECT_NEAR(check(v, "linearity")["mpe_zone_mm"][1].get<double>(), 0.47e-3, 1e-12);
  EXPECT_EQ(check(v, "sphere_spacing")["mpe_zone_mm"], Json::array({-2e-3, 2e-3}));
  EXPECT_EQ(check(v, "sphere_spacing")["kind"], "sphere_spacing");
  EXPECT_EQ(scan(v, "sim_ball_bar")["evaluation"], "scans/sim_ball_bar/spheres.json");
  EXPECT_TRUE(scan(v, "sim_ball_bar")["report"].is_null());
  // F's one-sided zone [0, 3 µm] and its value: the nominal F is 1.99 µm (seed 1), well above 0
  // (the noise range) and below the MPE with its U.
  const Json f = check(v, "flatness_error");
  EXPECT_EQ(f["kind"], "flatness_error");
  EXPECT_EQ(f["mpe_zone_mm"], Json::array({0.0, 3e-3}));
  EXPECT_GT(f["value_mm"].get<double>(), 0.0);
  EXPECT_LT(f["value_mm"].get<double>() + f["U_mm"].get<double>(), 3e-3);
  EXPECT_EQ(scan(v, "sim_flat")["evaluation"], "scans/sim_flat/flatness_error.json");
  EXPECT_TRUE(scan(v, "sim_flat")["report"].is_null());
  // The sphere's two checks come from one evaluation: P_S in ±1 µm, P_F in [0, 10 µm]. The
  // nominal P_S is the sensor's curved-surface stripe bias (+0.11 µm, seed 1) and P_F the range of
  // its grazing-incidence noise (7.03 µm): both pass with their U.
  const Json ps = check(v, "probing_size"), pf = check(v, "probing_form");
  EXPECT_EQ(ps["kind"], "probing_size");
  EXPECT_EQ(ps["mpe_zone_mm"], Json::array({-1e-3, 1e-3}));
  EXPECT_EQ(pf["kind"], "probing_form");
  EXPECT_EQ(pf["mpe_zone_mm"], Json::array({0.0, 10e-3}));
  // Seed 1 gives P_S +0.108 µm and P_F 7.030 µm (`tracemet verify` of the default plan); held to
  // 3 standard deviations of their scatter between seeds (0.026 µm and 0.175 µm over 10 seeds,
  // evaluate.sphere_evaluation_test), which a change of the stripe extraction or the fits on a
  // curved surface would leave.
  EXPECT_NEAR(ps["value_mm"].get<double>(), kNominalProbingSizeMm, 3 * kProbingSizeScatterMm);
  EXPECT_NEAR(pf["value_mm"].get<double>(), kNominalProbingFormMm, 3 * kProbingFormScatterMm);
  EXPECT_GT(pf["U_mm"].get<double>(), 0.0);
  EXPECT_LT(pf["value_mm"].get<double>() + pf["U_mm"].get<double>(), 10e-3);
  EXPECT_EQ(scan(v, "sim_sphere")["evaluation"], "scans/sim_sphere/spheres.json");
  EXPECT_TRUE(scan(v, "sim_sphere")["report"].is_null());

  VerificationHistory h((d / "h.sqlite").string());
  EXPECT_EQ(h.record_count(), 9);
  const auto flat = h.history("flatness_error");
  ASSERT_EQ(flat.size(), 1u);
  EXPECT_EQ(flat[0].value_mm, f["value_mm"].get<double>());
  EXPECT_EQ(flat[0].mpe_zone_mm.lower, 0.0);
  const auto l4 = h.history("step_error.L4");
  ASSERT_EQ(l4.size(), 1u);
  EXPECT_EQ(l4[0].plan_id, "default_step_master");
  EXPECT_EQ(l4[0].verdict, Verdict::kPass);
  EXPECT_EQ(l4[0].value_mm, check(v, "step_error.L4")["value_mm"].get<double>());
  EXPECT_EQ(l4[0].scan_id, scan(v, "sim_default")["scan_id"]);
  EXPECT_EQ(l4[0].software_version, std::string("tracemet ") + TRACEMET_VERSION);

  // The per-scan report and the HTML with a chart per check.
  EXPECT_EQ(schema_errors(source("reports/schema/report.schema.json"),
                          d / "out/scans/sim_default/report.json"), "");
  const std::string html = read_file((d / "out/verification.html").string());
  for (const char* id : {"id=\"overall-verdict\"", "data-verdict=\"pass\"", "id=\"checks-table\"",
                         "id=\"chart-step_error_L1\"", "id=\"chart-linearity\"",
                         "id=\"chart-flatness_error\"", "id=\"check-row-flatness_error\"",
                         "id=\"chart-probing_form\"", "id=\"chart-probing_size\"",
                         "default-src 'none'"})
    EXPECT_NE(html.find(id), std::string::npos) << id;
  EXPECT_EQ(html.find("<script"), std::string::npos);
}

// The three faults on the shipped default plan, each applied to both simulated scans
// and reconstructed with the nominal calibration. Measured on seed 1 (step MPE 1 µm, sphere
// spacing MPE 2 µm; nominal L4 −0.155 µm, SD −0.03 µm, U(SD) 0.30 µm):
//   laser plane tilted 0.5° about its stripe line: the triangulation angle changes and heights
//     scale by ~1.5 % (L3 +2.4 µm, L4 +6.9 µm) and the bar lengthens (SD +25 µm);
//   stage direction off by 0.2° (rotated about the stripe line): a shear along the scan that
//     leaves parallel planes parallel, so every step passes, but SD −5.8 µm;
//   magnification ±0.1 %: heights ±0.47 µm on L4 (inside 1 µm), SD ∓4.9 µm.
// On the 3 mm sphere (P_S MPE 1 µm, nominal +0.11 µm, U 0.20 µm; P_F MPE 10 µm, nominal 7.03 µm,
// U 0.43 µm): the tilt gives P_S −19.9 µm and P_F 11.07 µm (both fail), the stage direction
// P_S +2.20 µm (P_F 8.44 µm passes), the magnification −/+0.1 % P_S −1.75/+2.00 µm (P_F 7.57/
// 7.28 µm): affine errors make the sphere a slight ellipsoid, which changes its diameter more
// than its form.
// The flatness measurement error F (MPE 3 µm, nominal 1.9932 µm with U 0.153 µm) passes under
// every fault: each fault is an affine map of the scan, which keeps the flat's plane a plane,
// so F stays the noise range: laser tilt 2.0012 µm, stage direction 1.9848 µm, magnification
// −/+0.1 % 1.9881/1.9933 µm (seed 1). The test holds F to the nominal within
// kAffineFaultFToleranceMm.
// The report names exactly the failing checks.
// F of a fault against the nominal F: the measured differences are <= 0.0084 µm (above), the
// scatter of F between seeds ~0.02 µm; a non-affine effect of a fault, or F losing the
// flat's form or its noise, would exceed it.
constexpr double kNominalFlatnessErrorMm = 1.9932e-3;  // seed 1, `tracemet verify` above
constexpr double kAffineFaultFToleranceMm = 0.03e-3;

TEST(VerifyCli, EachSimulatedFaultFailsTheDefaultPlan) {
  const fs::path d = scratch("Faults");
  struct Case {
    std::string id;
    Json fault;
    std::vector<std::string> failed;  // sorted
  };
  const std::vector<Case> cases = {
      {"laser_tilt", {{"laser_plane_tilt_deg", 0.5}},
       {"probing_form", "probing_size", "sphere_spacing", "step_error.L3", "step_error.L4"}},
      {"stage_direction", {{"stage_direction_deg", 0.2}}, {"probing_size", "sphere_spacing"}},
      {"magnification_minus", {{"magnification_relative", -0.001}},
       {"probing_size", "sphere_spacing"}},
      {"magnification_plus", {{"magnification_relative", 0.001}},
       {"probing_size", "sphere_spacing"}}};
  for (const Case& c : cases) {
    const std::string plan = write_default_plan_with_fault(d, c.id, c.fault);
    const fs::path out = d / ("out-" + c.id);
    const auto r = run_tracemet(verify_args(plan, d / "h.sqlite", out), d);
    ASSERT_EQ(r.exit_code, kExitFail) << c.id << r.out << r.err;
    const Json v = read_json_file((out / "verification.json").string());
    EXPECT_EQ(v["overall"]["verdict"], "fail") << c.id;
    EXPECT_EQ(sorted_ids(v["overall"]["failed"]), c.failed) << c.id;
    EXPECT_EQ(check(v, "flatness_error")["verdict"], "pass") << c.id;
    EXPECT_NEAR(check(v, "flatness_error")["value_mm"].get<double>(), kNominalFlatnessErrorMm,
                kAffineFaultFToleranceMm)
        << c.id;
    for (const Json& s : v["scans"]) {
      for (const auto& [key, value] : c.fault.items()) EXPECT_EQ(s["fault"][key], value) << c.id;
      EXPECT_EQ(s["calibration"]["source"], "nominal truth (the unfaulted sensor)") << c.id;
    }
    const std::string html = read_file((out / "verification.html").string());
    EXPECT_NE(html.find("id=\"failed-checks\""), std::string::npos) << c.id;
    for (const std::string& f : c.failed) EXPECT_NE(html.find(f), std::string::npos) << f;
  }
  EXPECT_EQ(VerificationHistory((d / "h.sqlite").string()).record_count(),
            9 * static_cast<long long>(cases.size()));
}

// A plan of the simulated flat (preset default_flat, seed 1, or `config`) against `cert` with
// the default plan's flatness_error check (MPE 3 µm).
std::string write_flat_plan(const fs::path& dir, const std::string& id, const std::string& cert,
                            const std::string& config) {
  const Json plan = {
      {"schema", "tracemet.verification_plan/1"},
      {"id", id},
      {"decision_rule", "iso14253_guard_banded"},
      {"artefacts", {{"flat", {{"certificate", cert}}}}},
      {"scans",
       {{"sim_flat", config.empty() ? Json({{"type", "simulated"}, {"preset", "default_flat"}, {"seed", 1}})
                                    : Json({{"type", "simulated"}, {"config", config}, {"seed", 1}})}}},
      {"checks",
       {{{"id", "flatness_error"}, {"kind", "flatness_error"}, {"artefact", "flat"},
         {"scan", "sim_flat"}, {"mpe_um", 3.0}}}}};
  const fs::path p = dir / (id + ".json");
  write_file_atomic(p.string(), plan.dump(2));
  return p.string();
}

// A flat that is far from its certificate: the simulated flat bowed by 12 µm instead of 0.5 µm
// (over the 5 mm aperture 12·(2.5/5)² = 3 µm of form, certified 0.125 µm) adds its form to the
// 1.99 µm noise range: F = 4.17 µm (seed 1) > MPE 3 µm + U (0.15 µm), a fail. The other way round, a certificate
// claiming 2.5 µm of form for the nominal flat makes the artefact term of U(F) √(2.5² +
// 0.01²)/√3 · 2 = 2.9 µm, so the nominal F of 1.99 µm cannot be proven below 3 µm: inconclusive.
TEST(VerifyCli, FlatFarFromItsCertificateIsNotAPass) {
  const fs::path d = scratch("FlatCertificate");
  const std::string cert = source("artefacts/certificates/sim_optical_flat_r5mm_bow0p5um.json");
  Json config = read_json_file(source("acquire/sim/configs/default_flat.json"));
  config["artefact"]["bow_mm"] = 0.012;
  write_file_atomic((d / "bowed_flat_config.json").string(), config.dump(2));
  const auto r = run_tracemet(
      verify_args(write_flat_plan(d, "bowed", cert, (d / "bowed_flat_config.json").string()), d / "h.sqlite",
                  d / "out-bowed"),
      d);
  ASSERT_EQ(r.exit_code, kExitFail) << r.out << r.err;
  Json v = read_json_file((d / "out-bowed/verification.json").string());
  EXPECT_EQ(v["overall"]["failed"], Json::array({"flatness_error"}));
  EXPECT_GT(check(v, "flatness_error")["value_mm"].get<double>() -
                check(v, "flatness_error")["U_mm"].get<double>(),
            3e-3);

  Json claim = read_json_file(cert);
  claim["flatness"]["calibrated_um"] = 2.5;
  write_file_atomic((d / "claim_certificate.json").string(), claim.dump(2));
  const auto r2 = run_tracemet(
      verify_args(write_flat_plan(d, "claim", (d / "claim_certificate.json").string(), ""), d / "h.sqlite",
                  d / "out-claim"),
      d);
  constexpr int kExitInconclusive = 6;
  ASSERT_EQ(r2.exit_code, kExitInconclusive) << r2.out << r2.err;
  v = read_json_file((d / "out-claim/verification.json").string());
  EXPECT_EQ(v["overall"]["inconclusive"], Json::array({"flatness_error"}));
  EXPECT_NEAR(check(v, "flatness_error")["extras"]["u_artefact_mm"].get<double>(),
              std::sqrt((2.5e-3 * 2.5e-3 + 0.01e-3 * 0.01e-3) / 3.0), 1e-12);
}

// Magnification off by 0.1 % seen by the step heights alone: they scale by 0.1 % (0.47 µm on
// the 470 µm step), inside the default plan's 1 µm MPE, so a tighter plan for the largest step. Its MPE from the
// nominal system (preset default_step_master, seed 1, `tracemet verify` of the default plan):
// L4 error −0.155 µm with U(k=2) 0.126 µm, so |E| + U = 0.281 µm; the MPE is that rounded up
// to 0.3 µm, the smallest that the nominal system passes under the guard-banded rule.
// −0.1 % adds −0.47 µm (E ≈ −0.63 µm, E + U < −0.3 µm: fail). +0.1 % would partly cancel the
// nominal −0.155 µm (E ≈ +0.32 µm, E − U < 0.3 µm: inconclusive), shown by the second run.
constexpr const char* kTightL4Checks =
    "[{\"id\": \"step_error\", \"kind\": \"step_error\", \"artefact\": \"step_master\", "
    "\"scan\": \"sim\", \"steps\": [\"L4\"], \"mpe_um\": 0.3}]";

TEST(VerifyCli, MagnificationErrorFailsTheTightStepCheck) {
  const fs::path d = scratch("Magnification");
  const std::string minus = write_plan(d, "mag_minus", "{\"magnification_relative\": -0.001}", kTightL4Checks);
  const auto r = run_tracemet(verify_args(minus, d / "h.sqlite", d / "out"), d);
  ASSERT_EQ(r.exit_code, kExitFail) << r.out << r.err;
  Json v = read_json_file((d / "out/verification.json").string());
  EXPECT_EQ(v["overall"]["failed"], Json::array({"step_error.L4"}));
  EXPECT_LT(check(v, "step_error.L4")["value_mm"].get<double>(), -0.3e-3);

  const std::string plus = write_plan(d, "mag_plus", "{\"magnification_relative\": 0.001}", kTightL4Checks);
  const auto r2 = run_tracemet(verify_args(plus, d / "h.sqlite", d / "out2"), d);
  constexpr int kExitInconclusive = 6;
  ASSERT_EQ(r2.exit_code, kExitInconclusive) << r2.out << r2.err;
  v = read_json_file((d / "out2/verification.json").string());
  EXPECT_EQ(v["overall"]["inconclusive"], Json::array({"step_error.L4"}));
}

// Two runs at once on one history: both succeed (SQLite's lock serialises the appends) and the
// database holds both runs' records.
TEST(VerifyCli, ConcurrentRunsOnOneHistoryBothRecord) {
  const fs::path d = scratch("Concurrent");
  const std::string plan = write_plan(d, "concurrent", "", kTightL4Checks);
  const std::string bin = test::tracemet_binary().string();
  std::string cmd;
  for (const char* n : {"a", "b"})
    cmd += "(" + bin + " " + verify_args(plan, d / "h.sqlite", d / n) + " >" +
           q((d / (std::string(n) + ".log")).string()) + " 2>&1; echo $? >" +
           q((d / (std::string(n) + ".rc")).string()) + ") & ";
  cmd += "wait";
  ASSERT_EQ(std::system(("bash -c " + q(cmd)).c_str()), 0);
  for (const char* n : {"a", "b"})
    EXPECT_EQ(read_file((d / (std::string(n) + ".rc")).string()), "0\n")
        << read_file((d / (std::string(n) + ".log")).string());
  VerificationHistory h((d / "h.sqlite").string());
  const auto records = h.history("step_error.L4", "concurrent");
  ASSERT_EQ(records.size(), 2u);
  EXPECT_NE(records[0].run_id, records[1].run_id);
  EXPECT_EQ(h.integrity_check(), "ok");
}

// Bad input: exit code 3, the history's bytes unchanged, no DIR.
TEST(VerifyCli, BadInputLeavesHistoryAndOutputUntouched) {
  const fs::path d = scratch("BadInput");
  // A valid history with one run in it, to prove it stays byte for byte.
  const std::string good = write_plan(d, "good", "", kTightL4Checks);
  ASSERT_EQ(run_tracemet(verify_args(good, d / "h.sqlite", d / "first"), d).exit_code, 0);
  const std::string history_bytes = read_file((d / "h.sqlite").string());

  const std::string missing_cert = d / "missing_cert.json";
  write_file_atomic(missing_cert,
                    "{\"schema\": \"tracemet.verification_plan/1\", \"id\": \"x\", "
                    "\"decision_rule\": \"iso14253_guard_banded\", \"artefacts\": {\"m\": "
                    "{\"certificate\": \"no_such_certificate.json\"}}, \"scans\": {\"s\": "
                    "{\"type\": \"simulated\", \"preset\": \"default_step_master\", \"seed\": 1}}, "
                    "\"checks\": [{\"kind\": \"linearity\", \"artefact\": \"m\", \"scan\": \"s\", "
                    "\"mpe_percent\": 0.1}]}");
  const std::string missing_scan = d / "missing_scan.json";
  write_file_atomic(missing_scan,
                    "{\"schema\": \"tracemet.verification_plan/1\", \"id\": \"x\", "
                    "\"decision_rule\": \"iso14253_guard_banded\", \"artefacts\": {\"m\": "
                    "{\"certificate\": \"" + certificate() + "\"}}, \"scans\": {\"s\": "
                    "{\"type\": \"recorded\", \"dir\": \"no_such_scan\", \"calibration\": \"" +
                    certificate() + "\"}}, \"checks\": [{\"kind\": \"linearity\", \"artefact\": "
                    "\"m\", \"scan\": \"s\", \"mpe_percent\": 0.1}]}");
  const std::string no_unit = write_plan(
      d, "no_unit", "",
      "[{\"kind\": \"step_error\", \"artefact\": \"step_master\", \"scan\": \"sim\", \"steps\": "
      "\"all\", \"mpe\": 2.5}]");
  const std::string wrong_artefact = write_plan(
      d, "wrong_artefact", "",
      "[{\"kind\": \"linearity\", \"artefact\": \"step_master\", \"scan\": \"sim\", "
      "\"mpe_percent\": 0.1}, {\"kind\": \"probing_form\", \"artefact\": \"step_master\", "
      "\"scan\": \"sim\", \"mpe_um\": 1}]");
  struct Case {
    std::string plan, expect;
  };
  for (const Case& c : {Case{missing_cert, "no_such_certificate.json"},
                        Case{missing_scan, "no_such_scan"}, Case{no_unit, "without a unit"}}) {
    const auto r = run_tracemet(verify_args(c.plan, d / "h.sqlite", d / "out"), d);
    EXPECT_EQ(r.exit_code, kExitInvalidInput) << c.plan << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(d / "out")) << c.plan;
    EXPECT_EQ(read_file((d / "h.sqlite").string()), history_bytes) << c.plan;
  }
  // A check on an artefact of the wrong type is named (exit 3, the plan's other checks not run).
  const auto u = run_tracemet(verify_args(wrong_artefact, d / "h.sqlite", d / "out"), d);
  EXPECT_EQ(u.exit_code, kExitInvalidInput) << u.err;
  EXPECT_TRUE(u.err.find("probing_form") != std::string::npos) << u.err;
  EXPECT_FALSE(fs::exists(d / "out"));
  // A probing_form check on a sphere whose certificate states no form: named by the plan reader,
  // before any scan.
  Json sphere_cert = read_json_file(source("artefacts/certificates/sim_sphere_3mm.json"));
  sphere_cert.erase("form");
  const fs::path formless = d / "sphere_without_form.json";
  write_file_atomic(formless.string(), sphere_cert.dump(2));
  const Json formless_plan = {
      {"schema", "tracemet.verification_plan/1"},
      {"id", "formless"},
      {"decision_rule", "iso14253_guard_banded"},
      {"artefacts", {{"sphere", {{"certificate", formless.string()}}}}},
      {"scans", {{"sim_sphere", {{"type", "simulated"}, {"preset", "default_sphere"}, {"seed", 1}}}}},
      {"checks",
       {{{"id", "probing_form"}, {"kind", "probing_form"}, {"artefact", "sphere"},
         {"scan", "sim_sphere"}, {"mpe_um", 10.0}}}}};
  write_file_atomic((d / "formless.json").string(), formless_plan.dump(2));
  const auto fl = run_tracemet(verify_args((d / "formless.json").string(), d / "h.sqlite", d / "out"), d);
  EXPECT_EQ(fl.exit_code, kExitInvalidInput) << fl.err;
  EXPECT_NE(fl.err.find("checks[0].artefact"), std::string::npos) << fl.err;
  EXPECT_NE(fl.err.find("sphere_without_form.json of 'sphere' has no \"form\""), std::string::npos)
      << fl.err;
  EXPECT_FALSE(fs::exists(d / "out"));
  EXPECT_EQ(read_file((d / "h.sqlite").string()), history_bytes);

  // A history file that is not a tracemet database.
  const fs::path text = d / "not_a_history.sqlite";
  write_file_atomic(text.string(), "ply\nformat ascii 1.0\nend_header\n");
  const std::string text_bytes = read_file(text.string());
  const auto r = run_tracemet(verify_args(good, text, d / "out"), d);
  EXPECT_EQ(r.exit_code, kExitInvalidInput) << r.err;
  EXPECT_EQ(read_file(text.string()), text_bytes);
  EXPECT_FALSE(fs::exists(d / "out"));
  EXPECT_EQ(read_file((d / "h.sqlite").string()), history_bytes);
}

}  // namespace
}  // namespace tracemet
