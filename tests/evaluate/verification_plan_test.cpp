// Verification plan reader (evaluate/verification_plan.h): the shipped default plan, relative
// paths, MPE units and tolerance zones, and errors that name the plan file and the member.
#include "evaluate/verification_plan.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "acquire/sim/sim_config.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "test_util.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;

const fs::path kSource = TRACEMET_SOURCE_DIR;
// MPEs are converted µm → mm by one multiplication: equal to a few ulps.
constexpr double kMpeTolMm = 1e-15;

PlanReadOptions with_presets() {
  PlanReadOptions o;
  o.known_sensor_presets = sim::preset_names();
  return o;
}

TEST(VerificationPlan, TheDefaultPlanReads) {
  const std::string path = (kSource / "artefacts/plans/default_step_master.json").string();
  const VerificationPlan plan = read_verification_plan(path, with_presets());
  EXPECT_EQ(plan.id, "default_step_master");
  EXPECT_EQ(plan.decision_rule, DecisionRule::kGuardBanded);
  // Members of a JSON object come in name order: ball_bar, flat, sphere, step_master;
  // sim_ball_bar, sim_default, sim_flat, sim_sphere.
  ASSERT_EQ(plan.artefacts.size(), 4u);
  EXPECT_EQ(plan.artefact("step_master").certificate.id, "virtual-step-master-20-50-100-300um");
  EXPECT_TRUE(
      fs::equivalent(plan.artefact("step_master").certificate_path,
                     kSource / "artefacts/certificates/sim_step_master_20_50_100_300um.json"));
  EXPECT_EQ(plan.artefact("ball_bar").certificate.type, ArtefactType::kBallBar);
  ASSERT_EQ(plan.scans.size(), 4u);
  EXPECT_EQ(plan.scans[1].id, "sim_default");
  EXPECT_EQ(plan.scans[1].source, ScanSource::kSimulated);
  EXPECT_EQ(plan.scans[1].sensor_preset, "default_step_master");
  EXPECT_EQ(plan.scans[1].seed, 1u);
  EXPECT_EQ(plan.scans[0].sensor_preset, "default_ball_bar");
  ASSERT_EQ(plan.checks.size(), 6u);
  const PlanCheck& steps = plan.checks[0];
  EXPECT_EQ(steps.kind, CheckKind::kStepError);
  EXPECT_EQ(steps.steps, (std::vector<std::string>{"L1", "L2", "L3", "L4"}));
  EXPECT_NEAR(steps.mpe, 1e-3, kMpeTolMm);
  EXPECT_FALSE(steps.mpe_is_percent);
  EXPECT_NEAR(steps.tolerance.lower, -1e-3, kMpeTolMm);
  EXPECT_NEAR(steps.tolerance.upper, 1e-3, kMpeTolMm);
  EXPECT_FALSE(steps.mpe_source.empty());
  EXPECT_EQ(steps.history_check_ids(),
            (std::vector<std::string>{"step_error.L1", "step_error.L2", "step_error.L3",
                                      "step_error.L4"}));
  const PlanCheck& lin = plan.checks[1];
  EXPECT_EQ(lin.kind, CheckKind::kLinearity);
  EXPECT_TRUE(lin.mpe_is_percent);
  EXPECT_EQ(lin.mpe, 0.1);
  EXPECT_EQ(lin.tolerance.lower, 0.0);  // linearity is a range: one-sided zone
  EXPECT_EQ(lin.tolerance.upper, 0.1);
  EXPECT_EQ(lin.history_check_ids(), (std::vector<std::string>{"linearity"}));
  const PlanCheck& spacing = plan.checks[2];
  EXPECT_EQ(spacing.kind, CheckKind::kSphereSpacing);
  EXPECT_EQ(spacing.artefact_id, "ball_bar");
  EXPECT_EQ(spacing.scan_id, "sim_ball_bar");
  EXPECT_NEAR(spacing.tolerance.upper, 2e-3, kMpeTolMm);
  EXPECT_FALSE(spacing.mpe_source.empty());
  EXPECT_EQ(plan.artefact("flat").certificate.type, ArtefactType::kOpticalFlat);
  EXPECT_EQ(plan.scans[2].sensor_preset, "default_flat");
  const PlanCheck& flatness = plan.checks[3];
  EXPECT_EQ(flatness.kind, CheckKind::kFlatnessError);
  EXPECT_EQ(flatness.scan_id, "sim_flat");
  EXPECT_EQ(flatness.tolerance.lower, 0.0);  // F is a range: one-sided zone
  EXPECT_NEAR(flatness.tolerance.upper, 3e-3, kMpeTolMm);
  EXPECT_FALSE(flatness.mpe_source.empty());
  // The sphere: P_S two-sided in ±1 µm, P_F one-sided in [0, 10 µm], one scan, a certified form.
  EXPECT_EQ(plan.artefact("sphere").certificate.type, ArtefactType::kSphere);
  EXPECT_TRUE(plan.artefact("sphere").certificate.form.has_value());
  EXPECT_EQ(plan.scans[3].sensor_preset, "default_sphere");
  const PlanCheck& size = plan.checks[4];
  EXPECT_EQ(size.kind, CheckKind::kProbingSize);
  EXPECT_EQ(size.scan_id, "sim_sphere");
  EXPECT_NEAR(size.tolerance.lower, -1e-3, kMpeTolMm);
  EXPECT_NEAR(size.tolerance.upper, 1e-3, kMpeTolMm);
  const PlanCheck& form = plan.checks[5];
  EXPECT_EQ(form.kind, CheckKind::kProbingForm);
  EXPECT_EQ(form.scan_id, "sim_sphere");
  EXPECT_EQ(form.tolerance.lower, 0.0);  // P_F is a range: one-sided zone
  EXPECT_NEAR(form.tolerance.upper, 10e-3, kMpeTolMm);
  EXPECT_FALSE(size.mpe_source.empty());
  EXPECT_FALSE(form.mpe_source.empty());
}

// A plan in DIR/plans/ whose certificates are in DIR/certs/ (paths relative to the plan).
struct PlanFixture {
  fs::path dir = test::scratch_dir();
  std::string plan_path = (dir / "plans" / "plan.json").string();
  Json plan;

  PlanFixture() {
    fs::create_directories(dir / "plans");
    fs::create_directories(dir / "certs");
    for (const char* cert : {"sim_step_master_20_50_100_300um.json", "optical_flat_example.json"})
      fs::copy_file(kSource / "artefacts/certificates" / cert, dir / "certs" / cert);
    plan = parse_json(R"({
      "schema": "tracemet.verification_plan/1",
      "id": "test-plan",
      "decision_rule": "simple_acceptance",
      "artefacts": {
        "step_master": {"certificate": "../certs/sim_step_master_20_50_100_300um.json"},
        "flat": {"certificate": "../certs/optical_flat_example.json"}
      },
      "scans": {"sim": {"type": "simulated", "preset": "default_step_master", "seed": 7}},
      "checks": [
        {"kind": "step_error", "artefact": "step_master", "scan": "sim", "steps": ["L2", "L4"],
         "mpe": {"value": 0.002, "unit": "mm"}, "decision_rule": "iso14253_guard_banded"},
        {"id": "flat_F", "kind": "flatness_error", "artefact": "flat", "scan": "sim",
         "mpe_um": 2.5}
      ]})",
                      "fixture");
  }
  VerificationPlan read() const {
    write_file_atomic(plan_path, dump_json(plan));
    return read_verification_plan(plan_path, with_presets());
  }
  // The InputError of reading the plan; it must name the plan file and `member`.
  std::string error(const std::string& member) const {
    const std::string m = test::input_error_message([&] { (void)read(); });
    EXPECT_NE(m.find(plan_path), std::string::npos) << m;
    EXPECT_NE(m.find(member), std::string::npos) << m;
    return m;
  }
};

TEST(VerificationPlan, ReadsUnitsZonesRulesAndRelativePaths) {
  PlanFixture f;
  const VerificationPlan plan = f.read();
  ASSERT_EQ(plan.checks.size(), 2u);
  EXPECT_EQ(plan.checks[0].id, "step_error");  // defaults to the kind
  EXPECT_EQ(plan.checks[0].steps, (std::vector<std::string>{"L2", "L4"}));
  EXPECT_NEAR(plan.checks[0].mpe, 0.002, kMpeTolMm);
  EXPECT_EQ(plan.checks[0].decision_rule, DecisionRule::kGuardBanded);       // the check's own
  EXPECT_EQ(plan.checks[1].decision_rule, DecisionRule::kSimpleAcceptance);  // the plan's
  EXPECT_NEAR(plan.checks[1].mpe, 2.5e-3, kMpeTolMm);
  EXPECT_EQ(plan.checks[1].tolerance.lower, 0.0);  // flatness error F is a range
  EXPECT_NEAR(plan.checks[1].tolerance.upper, 2.5e-3, kMpeTolMm);
  EXPECT_EQ(plan.artefact("flat").certificate.type, ArtefactType::kOpticalFlat);
  EXPECT_TRUE(fs::equivalent(plan.artefact("flat").certificate_path,
                             f.dir / "certs" / "optical_flat_example.json"));
  EXPECT_EQ(plan.scan("sim").seed, 7u);
}

TEST(VerificationPlan, UnknownFieldsAreErrorsNamingTheField) {
  PlanFixture f;
  f.plan["checks"][1]["mpe_sorce"] = "typo";
  EXPECT_NE(f.error("checks[1]").find("mpe_sorce"), std::string::npos);
  PlanFixture g;
  g.plan["owner"] = "someone";
  g.error("owner");
  PlanFixture h;
  h.plan["scans"]["sim"]["sead"] = 3;
  h.error("scans.sim");
}

TEST(VerificationPlan, AnMpeWithoutAUnitIsAnError) {
  PlanFixture f;
  f.plan["checks"][1].erase("mpe_um");
  f.plan["checks"][1]["mpe"] = 2.5;
  EXPECT_NE(f.error("checks[1].mpe").find("without a unit"), std::string::npos);

  PlanFixture g;
  g.plan["checks"][1].erase("mpe_um");
  EXPECT_NE(g.error("checks[1]").find("missing MPE"), std::string::npos);

  PlanFixture h;
  h.plan["checks"][0]["mpe"] = parse_json(R"({"value": 2})", "t");
  h.error("checks[0].mpe.unit");

  PlanFixture i;
  i.plan["checks"][0]["mpe"] = parse_json(R"({"value": 2, "unit": "furlong"})", "t");
  EXPECT_NE(i.error("checks[0].mpe.unit").find("unknown length unit"), std::string::npos);

  // A length MPE on linearity (a percentage of full scale), and a percentage on a length.
  PlanFixture j;
  j.plan["checks"][0] = parse_json(
      R"({"kind": "linearity", "artefact": "step_master", "scan": "sim", "mpe_um": 1})", "t");
  EXPECT_NE(j.error("checks[0].mpe_um").find("percentage"), std::string::npos);
  PlanFixture k;
  k.plan["checks"][1].erase("mpe_um");
  k.plan["checks"][1]["mpe_percent"] = 0.1;
  EXPECT_NE(k.error("checks[1].mpe_percent").find("a length"), std::string::npos);

  PlanFixture l;
  l.plan["checks"][1]["mpe_um"] = 0;
  EXPECT_NE(l.error("checks[1].mpe_um").find("> 0"), std::string::npos);
}

TEST(VerificationPlan, MissingFilesAreErrorsNamingTheField) {
  PlanFixture f;
  fs::remove(f.dir / "certs" / "optical_flat_example.json");
  EXPECT_NE(f.error("artefacts.flat.certificate").find("no such file"), std::string::npos);

  PlanFixture g;
  g.plan["scans"]["bench"] = parse_json(
      R"({"type": "recorded", "dir": "../scans/2025-01-01", "calibration": "../calib.json"})", "t");
  EXPECT_NE(g.error("scans.bench.dir").find("no such directory"), std::string::npos);

  // A directory that is not a scan, and a recorded scan without its calibration file.
  PlanFixture h;
  fs::create_directories(h.dir / "scans" / "empty");
  h.plan["scans"]["bench"] = parse_json(
      R"({"type": "recorded", "dir": "../scans/empty", "calibration": "../calib.json"})", "t");
  EXPECT_NE(h.error("scans.bench.dir").find("no scan.json"), std::string::npos);
  write_file_atomic((h.dir / "scans" / "empty" / "scan.json").string(), "{}");
  EXPECT_NE(h.error("scans.bench.calibration").find("no such file"), std::string::npos);
  h.plan["scans"]["bench"].erase("calibration");
  EXPECT_NE(h.error("scans.bench.calibration").find("missing"), std::string::npos);

  PlanFixture i;
  i.plan["scans"]["sim"].erase("preset");
  i.plan["scans"]["sim"]["config"] = "../sensor.json";
  EXPECT_NE(i.error("scans.sim.config").find("no such file"), std::string::npos);
}

TEST(VerificationPlan, InconsistentReferencesAreErrors) {
  PlanFixture f;
  f.plan["checks"][0]["artefact"] = "ball_bar";
  EXPECT_NE(f.error("checks[0].artefact").find("flat, step_master"), std::string::npos);

  PlanFixture g;
  g.plan["checks"][1]["artefact"] = "step_master";
  EXPECT_NE(g.error("checks[1].artefact").find("needs an optical_flat"), std::string::npos);

  PlanFixture h;
  h.plan["checks"][0]["steps"] = parse_json(R"(["L2", "L9"])", "t");
  EXPECT_NE(h.error("checks[0].steps").find("'L9' is not in the certificate"), std::string::npos);

  PlanFixture i;
  i.plan["checks"][1]["id"] = "step_error";
  EXPECT_NE(i.error("checks[1].id").find("used twice"), std::string::npos);

  PlanFixture j;
  j.plan["scans"]["sim"]["preset"] = "no_such_preset";
  EXPECT_NE(j.error("scans.sim.preset").find("default_step_master"), std::string::npos);

  PlanFixture k;
  k.plan["checks"][0]["kind"] = "roundness";
  EXPECT_NE(k.error("checks[0].kind").find("sphere_spacing"), std::string::npos);

  PlanFixture l;
  l.plan["schema"] = "tracemet.verification_plan/2";
  l.error("schema");

  PlanFixture m;
  m.plan["scans"]["sim"]["config"] = "../sensor.json";  // both a preset and a config
  m.error("scans.sim");
}

TEST(VerificationPlan, ToleranceZonesPerKind) {
  for (CheckKind kind :
       {CheckKind::kStepError, CheckKind::kProbingSize, CheckKind::kSphereSpacing}) {
    EXPECT_EQ(mpe_tolerance_zone(kind, 2.0).lower, -2.0) << to_string(kind);
    EXPECT_EQ(parse_check_kind(to_string(kind), "t"), kind);
  }
  for (CheckKind kind :
       {CheckKind::kLinearity, CheckKind::kFlatnessError, CheckKind::kProbingForm}) {
    EXPECT_EQ(mpe_tolerance_zone(kind, 2.0).lower, 0.0) << to_string(kind);
    EXPECT_EQ(mpe_tolerance_zone(kind, 2.0).upper, 2.0);
  }
  EXPECT_THROW((void)mpe_tolerance_zone(CheckKind::kStepError, 0.0), InputError);
}

}  // namespace
}  // namespace tracemet
