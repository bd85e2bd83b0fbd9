// tracemet verify: runs every check of a verification plan, appends one history record per
// check and writes the verification report (issue 8).
//   verify PLAN.json --history HISTORY.sqlite --out DIR [--threads N]
//
// DIR (new; staged like `tracemet scan` and renamed into place at the end):
//   verification.json / verification.html   the run's checks with their control charts
//   scans/<id>/scan/                         a simulated scan (recorded scans stay where they are)
//   scans/<id>/nominal_calibration.json      with a simulated fault: the unfaulted sensor's truth
//   scans/<id>/cloud.ply, cloud.json, steps.json, report.json, report.html   per step scan
//   scans/<id>/cloud.ply, cloud.json, spheres.json                         per ball bar / sphere
//   scans/<id>/cloud.ply, cloud.json, flatness_error.json                  per optical flat
// The per-scan files are made with the scan's directory as working directory and named relative
// to it, as `tracemet scan` does, so that they stay valid after the rename.
//
// Order, so that a run that cannot finish leaves neither the history nor DIR changed: the plan,
// the simulator configs and faults and an existing history file are checked first; every scan
// is processed and the report is rendered in the staging directory; then the records are
// appended (one transaction) and the staging directory is renamed into DIR.
//
// Exit codes: 0 every check passes, 1 any fails, 6 none fails but some are inconclusive;
// 2/3/4/5 when it could not run.
//
// Uncertainty validation (issue 8), not a verification run, nothing appended to a history:
//   verify PLAN.json --validate-uncertainty N --out DIR [--history H (not used)] [--threads N]
// repeats every simulated scan N times (N >= 10) with seeds seed + i, the step artefact's true
// heights drawn from its certificate per repeat, and writes DIR/uncertainty_validation.json and
// .html: per check the coverage of |value| <= U (the value is an error against the truth) and
// the distribution of E_n = value / U (evaluate/uncertainty_validation.h). Exit code 0 when no
// check is flagged, 1 when one is (coverage < 0.90 or > 0.995), 2/3/4/5 when it could not run.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>

#include "acquire/sim/sensor_fault.h"
#include "acquire/sim/sim_config.h"
#include "acquire/sim/virtual_scanner.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "core/random.h"
#include "core/sha256.h"
#include "core/utc_time.h"
#include "evaluate/control_chart.h"
#include "evaluate/uncertainty_validation.h"
#include "evaluate/verification_checks.h"
#include "evaluate/verification_history.h"
#include "evaluate/verification_plan.h"
#include "reports/build_info.h"
#include "reports/uncertainty_validation_html.h"
#include "reports/verification_html.h"
#include "tools/cli_args.h"
#include "tools/commands.h"
#include "tools/report_output.h"

namespace tracemet::cli {

namespace fs = std::filesystem;

namespace {

const std::string kCmd = "verify";

std::string absolute(const std::string& p) { return fs::absolute(p).lexically_normal().string(); }

// What one scan of the plan is checked for, prepared before anything runs.
struct ScanJob {
  const PlanScan* scan = nullptr;
  const PlanArtefact* artefact = nullptr;   // the one artefact its checks use
  std::vector<const PlanCheck*> checks;     // in plan order
  std::string where;                        // "<plan>: scans.<id>" for messages
  sim::SimConfig nominal, simulated;        // kSimulated: the config, and with the fault
  sim::SensorFault fault;
  std::string scan_dir_abs, calibration_abs;  // recorded scans / a plan calibration
  bool per_scan_report = true;  // false for the repeats of --validate-uncertainty
};

std::vector<ScanJob> prepare_jobs(const VerificationPlan& plan) {
  std::vector<ScanJob> jobs;
  for (const PlanScan& s : plan.scans) {
    ScanJob job;
    job.scan = &s;
    job.where = plan.path + ": scans." + s.id;
    for (const PlanCheck& c : plan.checks) {
      if (c.scan_id != s.id) continue;
      const PlanArtefact& a = plan.artefact(c.artefact_id);
      if (job.artefact && job.artefact->id != a.id)
        throw InputError(job.where + ": checked against two artefacts ('" + job.artefact->id +
                         "' and '" + a.id + "'): one scan shows one artefact; give each its scan");
      job.artefact = &a;
      job.checks.push_back(&c);
    }
    if (job.checks.empty()) continue;  // a scan no check uses is not run
    if (s.source == ScanSource::kSimulated) {
      job.nominal = s.sensor_preset.empty() ? sim::sim_config_from_file(s.sensor_config_path)
                                            : sim::preset_sim_config(s.sensor_preset);
      job.fault = {s.fault.laser_plane_tilt_deg, s.fault.stage_direction_deg,
                   s.fault.magnification_relative};
      job.simulated = sim::apply_sensor_fault(job.nominal, job.fault, job.where + ".fault");
    } else {
      job.scan_dir_abs = absolute(s.scan_dir);
    }
    if (!s.calibration_path.empty()) job.calibration_abs = absolute(s.calibration_path);
    jobs.push_back(std::move(job));
  }
  return jobs;
}

// A history file that exists with content is opened (and so checked) before any work: a file
// that is not a tracemet history, or of a newer schema, stops the run here, untouched. A missing
// or empty file is left alone until the records are appended (it becomes a new history then).
void check_history(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return;
  if (fs::is_regular_file(path, ec) && fs::file_size(path, ec) == 0) return;
  HistoryOpenOptions options;
  options.create_if_missing = false;
  const VerificationHistory history(path, options);
}

// The check of a scan that gives the per-scan evaluation its MPE and rule (the per-scan
// verdicts): the first step_error, sphere_spacing, probing_size or flatness_error; a sphere's
// first probing_form check gives P_F its own. Every check's own verdict is decided from its own
// MPE.
const PlanCheck* report_check(const ScanJob& job) {
  for (const PlanCheck* c : job.checks)
    if (c->kind != CheckKind::kLinearity && c->kind != CheckKind::kProbingForm) return c;
  return nullptr;
}
const PlanCheck* form_check(const ScanJob& job) {
  for (const PlanCheck* c : job.checks)
    if (c->kind == CheckKind::kProbingForm) return c;
  return nullptr;
}

// How a scan's artefact is evaluated: the `tracemet evaluate` measurement, its result file and
// the checks derived from it.
struct Evaluation {
  std::string measurement, file;
  std::vector<CheckOutcome> (*outcomes)(const Json&, const PlanCheck&, const std::string&,
                                        const std::string&);
};
Evaluation evaluation_of(const ArtefactCertificate& certificate) {
  if (certificate.is_step_artefact()) return {"step", "steps.json", step_check_outcomes};
  if (certificate.type == ArtefactType::kOpticalFlat)
    return {"flatness-error", "flatness_error.json", flatness_check_outcomes};
  return {"spheres", "spheres.json", sphere_check_outcomes};
}

struct ScanOutcome {
  Json info;  // the scan entry of verification.json
  std::vector<CheckOutcome> outcomes;
};

std::string mm_arg(double mm) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", mm * 1e3);
  return buf;
}

// Runs one scan in `scan_dir` (the staging directory's scans/<id>): simulate (if simulated),
// reconstruct, evaluate the artefact, write the per-scan report (step artefacts), derive the
// checks.
ScanOutcome run_scan_job(const ScanJob& job, const VerificationPlan& plan, const fs::path& scan_dir,
                         const std::string& shown_dir, const std::vector<std::string>& args,
                         const std::optional<std::string>& threads) {
  const PlanScan& s = *job.scan;
  fs::create_directories(scan_dir);
  const WorkingDirectory in_scan_dir(scan_dir);
  reports::ReportContext context;
  context.part_id = job.artefact->certificate.id;
  context.station = "tracemet verify, plan " + plan.id;
  context.command_line = {"tracemet", kCmd};
  context.command_line.insert(context.command_line.end(), args.begin(), args.end());
  context.report_time_utc = utc_now_iso8601();
  auto step = [&](const std::string& command, const std::vector<std::string>& step_args,
                  int (*run)(const std::vector<std::string>&)) {
    Json arguments = Json::array({"tracemet"});
    std::string shown = "tracemet";
    for (const auto& a : step_args) {
      arguments.push_back(a);
      shown += " " + a;
    }
    std::printf("== [%s] %s\n", s.id.c_str(), shown.c_str());
    std::fflush(stdout);
    const int code = run(std::vector<std::string>(step_args.begin() + 1, step_args.end()));
    context.pipeline.push_back({{"step", command}, {"arguments", arguments}, {"exit_code", code}});
  };

  std::string scan_path = job.scan_dir_abs, calibration = job.calibration_abs, calibration_source;
  Json info = {{"id", s.id}, {"seed", nullptr}, {"preset", nullptr}, {"config", nullptr},
               {"fault", nullptr}};
  if (s.source == ScanSource::kSimulated) {
    info["type"] = "simulated";
    info["seed"] = s.seed;
    if (!s.sensor_preset.empty()) info["preset"] = s.sensor_preset;
    else info["config"] = s.sensor_config_path;
    if (s.fault.given) info["fault"] = sim::to_json(job.fault);
    std::printf("== [%s] simulate (seed %llu%s)\n", s.id.c_str(),
                static_cast<unsigned long long>(s.seed), job.fault.any() ? ", with a fault" : "");
    std::fflush(stdout);
    sim::SimulateOptions options;
    if (threads) options.threads = static_cast<int>(parse_unsigned(kCmd, "--threads", *threads));
    const sim::SimSummary summary = sim::simulate_scan(job.simulated, s.seed, "scan", options);
    // The equivalent command line; a fault has no option, so the step's name states it.
    Json arguments = Json::array({"tracemet", "simulate"});
    if (!s.sensor_preset.empty()) arguments.insert(arguments.end(), {"--preset", s.sensor_preset});
    else arguments.insert(arguments.end(), {"--config", s.sensor_config_path});
    arguments.insert(arguments.end(), {"--seed", std::to_string(s.seed), "--out", "scan"});
    context.pipeline.push_back(
        {{"step", job.fault.any() ? "simulate (faulted sensor " + sim::to_json(job.fault).dump() + ")"
                                  : std::string("simulate")},
         {"arguments", arguments},
         {"exit_code", 0}});
    scan_path = "scan";
    if (!calibration.empty()) {
      calibration_source = "plan";
    } else if (job.fault.any()) {
      // The scanner drifted, its calibration did not: reconstruct with the unfaulted truth.
      calibration = "nominal_calibration.json";
      write_file_atomic(calibration, dump_json(sim::truth_calibration_json(job.nominal)));
      calibration_source = "nominal truth (the unfaulted sensor)";
    } else {
      calibration = "scan/truth.json";
      calibration_source = "simulated truth";
    }
  } else {
    info["type"] = "recorded";
    calibration_source = "plan";
  }

  std::vector<std::string> rec = {"reconstruct", scan_path, "--calib", calibration, "--out",
                                  "cloud.ply"};
  if (threads) rec.insert(rec.end(), {"--threads", *threads});
  step("reconstruct", rec, run_reconstruct);
  // Step artefacts: evaluate step and the per-scan report; ball bars: evaluate spheres; optical
  // flats: evaluate flatness-error (the report module has no section for these two yet).
  const bool step_artefact = job.artefact->certificate.is_step_artefact();
  const Evaluation how = evaluation_of(job.artefact->certificate);
  const std::string& evaluation = how.file;
  std::vector<std::string> ev = {"evaluate", how.measurement, "cloud.ply",
                                 "--artefact", absolute(job.artefact->certificate_path),
                                 "--calib", calibration, "--out", evaluation};
  const PlanCheck* rule_check = report_check(job);
  if (rule_check) ev.insert(ev.end(), {"--mpe-um", mm_arg(rule_check->mpe)});
  if (const PlanCheck* c = form_check(job)) {
    ev.insert(ev.end(), {"--form-mpe-um", mm_arg(c->mpe)});
    if (!rule_check) rule_check = c;
  }
  if (rule_check) ev.insert(ev.end(), {"--decision-rule", to_string(rule_check->decision_rule)});
  // The Monte Carlo evaluations (F, P_F) run their trials on the given threads.
  if (threads && how.measurement != "step") ev.insert(ev.end(), {"--threads", *threads});
  // Its exit code 1 (not all pass) is the checks' business.
  step("evaluate " + how.measurement, ev, run_evaluate);
  if (step_artefact && job.per_scan_report) {
    std::printf("== [%s] report\n", s.id.c_str());
    write_report({"steps.json"}, context, ".", "", fs::path(shown_dir));
  }

  const Json result = read_json_file(evaluation);
  ScanOutcome out;
  const std::string scan_id = sha256_file_hex((fs::path(scan_path) / "scan.json").string());
  for (const PlanCheck* c : job.checks)
    for (CheckOutcome& o : how.outcomes(result.at("result"), *c, plan.id, shown_dir + "/" + evaluation)) {
      o.record.scan_id = scan_id;
      out.outcomes.push_back(std::move(o));
    }
  const std::string rel = "scans/" + s.id + "/";
  info["scan_dir"] = s.source == ScanSource::kSimulated ? rel + "scan" : scan_path;
  info["scan_id"] = scan_id;
  info["calibration"] = {
      {"file", s.source == ScanSource::kSimulated && calibration_source != "plan" ? rel + calibration
                                                                                 : calibration},
      {"sha256", sha256_file_hex(calibration)},
      {"source", calibration_source}};
  info["evaluation"] = rel + evaluation;
  info["report"] = step_artefact ? Json(rel + "report.json") : Json(nullptr);
  info["artefact"] = job.artefact->id;
  out.info = std::move(info);
  return out;
}

Json check_json(const CheckOutcome& o, const PlanCheck& c, const ControlChart& chart) {
  const HistoryRecord& r = o.record;
  return {{"check_id", r.check_id},
          {"plan_check", o.plan_check_id},
          {"kind", to_string(o.kind)},
          {"quantity", r.quantity},
          {"scan", c.scan_id},
          {"artefact", c.artefact_id},
          {"value_mm", r.value_mm},
          {"U_mm", r.expanded_uncertainty_mm},
          {"k", r.coverage_factor},
          {"mpe_zone_mm", {r.mpe_zone_mm.lower, r.mpe_zone_mm.upper}},
          {"mpe_source", c.mpe_source},
          {"rule", to_string(c.decision_rule)},
          {"verdict", to_string(r.verdict)},
          {"reason", o.reason},
          {"extras", Json::parse(r.extras_json)},  // made by step_check_outcomes: an object
          {"control_chart", to_json(chart)}};
}

// The provenance verification.json and uncertainty_validation.json share.
Json plan_json(const VerificationPlan& plan, const std::string& plan_path) {
  return {{"id", plan.id},
          {"description", plan.description},
          {"file", absolute(plan_path)},
          {"sha256", sha256_file_hex(plan_path)}};
}

Json software_json() {
  return {{"name", "tracemet"},
          {"version", TRACEMET_VERSION},
          {"git_commit", reports::build_git_commit()},
          {"git_dirty", reports::build_git_dirty()}};
}

Json command_line_json(const std::vector<std::string>& args) {
  Json command_line = Json::array({"tracemet", kCmd});
  for (const auto& arg : args) command_line.push_back(arg);
  return command_line;
}

// ---- --validate-uncertainty N (issue 8) ----

// Fewer repeats give a coverage that is noise (N = 10 resolves 0.1); also the statistics' floor.
constexpr unsigned long long kMinRepeats = 10;
// A certified height equals a simulated level's when they agree to rounding (1 pm).
constexpr double kTruthToleranceMm = 1e-9;
// Repeat i's artefact draw uses its own stream, Rng(seed_i XOR this), apart from the frames'.
const std::uint64_t kArtefactDrawStream =
    seed_from_name("tracemet verify --validate-uncertainty artefact");

// How a simulated scan's artefact varies between repeats. The value of every check is an error
// against the certificate, and U contains the certificate's u: with the simulated artefact
// exactly the certificate's values in every repeat, that share of U would cover nothing and the
// coverage would be biased high. So for a step artefact the simulator's level heights are drawn
// per repeat from the certificate, h = C + u·z (z ~ N(0, 1), independent per step: the
// certificate states no correlation) — what the GUM model claims about the artefact; for a ball
// bar its centre distance, L = C + u·z.
struct ArtefactDraw {
  bool drawn = false;
  std::string reason;
  std::vector<std::pair<int, const CertifiedValue*>> levels;  // simulator level ← certified step
  const CertifiedValue* centre_distance = nullptr;             // ball bar
};

ArtefactDraw plan_artefact_draw(const ScanJob& job) {
  const ArtefactCertificate& cert = job.artefact->certificate;
  const sim::ArtefactConfig& art = job.simulated.artefact;
  ArtefactDraw d;
  const std::string w = job.where + ": --validate-uncertainty: ";
  if (cert.type == ArtefactType::kBallBar) {
    if (art.type != sim::ArtefactType::kBallBar)
      throw InputError(w + "the certificate " + job.artefact->certificate_path +
                       " is a ball bar but the simulator's artefact is a " +
                       sim::to_string(art.type) + ": the checks' values would not be errors");
    const double truth_mm = art.ball_bar.centre_distance_mm();
    if (std::abs(truth_mm - cert.certified->calibrated_mm) > kTruthToleranceMm)
      throw InputError(w + "the centre distance of " + job.artefact->certificate_path +
                       " is certified at " + std::to_string(cert.certified->calibrated_mm) +
                       " mm, the simulated ball bar's is " + std::to_string(truth_mm) +
                       " mm: the validation needs a certificate that holds the simulator's truth");
    d.centre_distance = &*cert.certified;
    d.drawn = true;
    d.reason = "true centre distance drawn per repeat from the certificate: L = C + (U/k)·z, "
               "z ~ N(0, 1), ball B moved along the bar";
    return d;
  }
  if (!cert.is_step_artefact()) {
    d.reason = "not drawn (" + to_string(cert.type) +
               " certificate): the simulated artefact is the same in every repeat, its truth is "
               "not checked against the certificate, and the certificate's u in U covers nothing "
               "here, so the coverage is biased high by that share";
    return d;
  }
  if (art.type != sim::ArtefactType::kStepMaster)
    throw InputError(w + "the certificate " + job.artefact->certificate_path +
                     " is a step artefact but the simulator's artefact is a " +
                     sim::to_string(art.type) + ": the checks' values would not be errors");
  // Level j of the simulator is at the sum of the first j jumps above level 0, the reference.
  std::vector<double> level_mm = {0.0};
  for (double jump : art.step_master.jumps_mm) level_mm.push_back(level_mm.back() + jump);
  for (const CertifiedValue& c : cert.steps) {
    int found = -1;
    for (std::size_t j = 1; j < level_mm.size(); ++j)
      if (std::abs(level_mm[j] - c.calibrated_mm) <= kTruthToleranceMm) found = static_cast<int>(j);
    if (found < 0) {
      std::string levels;
      for (std::size_t j = 1; j < level_mm.size(); ++j)
        levels += (j > 1 ? ", " : "") + std::to_string(level_mm[j] * 1e3);
      throw InputError(w + "step '" + c.name + "' of " + job.artefact->certificate_path +
                       " is certified at " + std::to_string(c.calibrated_mm * 1e3) +
                       " um, and no level of the simulated artefact is there (levels " + levels +
                       " um above level 0): the validation needs a certificate that holds the "
                       "simulator's true heights");
    }
    d.levels.push_back({found, &c});
  }
  d.drawn = true;
  d.reason =
      "true heights drawn per repeat from the certificate: h = C + (U/k)·z, z ~ N(0, 1) "
      "independent per step (the certificate states no correlation)";
  return d;
}

// The simulator config of one repeat; `heights_mm` gets the true level heights (null when the
// artefact is not drawn).
sim::SimConfig repeat_config(const ScanJob& job, const ArtefactDraw& d, Rng& rng,
                             Json& heights_mm) {
  sim::SimConfig config = job.simulated;
  heights_mm = nullptr;
  if (!d.drawn) return config;
  if (d.centre_distance) {
    sim::BallBarParams& bar = config.artefact.ball_bar;
    const double l = d.centre_distance->calibrated_mm +
                     d.centre_distance->standard_uncertainty_mm() * rng.normal();
    bar.centre_b_mm = bar.centre_a_mm + (bar.centre_b_mm - bar.centre_a_mm).normalized() * l;
    heights_mm = Json::array({l});  // the true centre distance
    return config;
  }
  std::vector<double>& jumps = config.artefact.step_master.jumps_mm;
  std::vector<double> level_mm = {0.0};
  for (double jump : jumps) level_mm.push_back(level_mm.back() + jump);
  for (const auto& [level, c] : d.levels)
    level_mm[static_cast<std::size_t>(level)] =
        c->calibrated_mm + c->standard_uncertainty_mm() * rng.normal();
  for (std::size_t j = 0; j < jumps.size(); ++j) jumps[j] = level_mm[j + 1] - level_mm[j];
  heights_mm = level_mm;
  return config;
}

struct CheckSamples {
  std::string plan_check, kind, quantity, scan_id;
  std::vector<CoverageSample> samples;
  Json repeats = Json::array();
};

int run_validate_uncertainty(const VerificationPlan& plan, const std::string& plan_path,
                             const std::vector<ScanJob>& jobs, unsigned long long n,
                             const std::string& out, const std::optional<std::string>& history,
                             const std::vector<std::string>& args,
                             const std::optional<std::string>& threads) {
  // Recorded scans have one set of frames: they cannot be repeated, so their checks are skipped.
  std::vector<const ScanJob*> simulated;
  std::vector<ArtefactDraw> draws;
  Json skipped = Json::array();
  std::string recorded;
  std::string not_errors;  // scans whose checks are sensor characteristics, not errors
  for (const ScanJob& job : jobs) {
    // One artefact per scan: a flat's scan has flatness_error checks only, a sphere's
    // probing_form and probing_size ones.
    const ArtefactType type = job.artefact->certificate.type;
    const bool flat = type == ArtefactType::kOpticalFlat, sphere = type == ArtefactType::kSphere;
    if (job.scan->source == ScanSource::kSimulated && !flat && !sphere) {
      simulated.push_back(&job);
      draws.push_back(plan_artefact_draw(job));
      continue;
    }
    Json ids = Json::array();
    for (const PlanCheck* c : job.checks)
      for (const std::string& id : c->history_check_ids()) ids.push_back(id);
    std::string reason;
    if (job.scan->source != ScanSource::kSimulated)
      reason = "recorded scan: one set of frames, it cannot be repeated";
    else if (flat)
      reason = "flatness_error: F is the range of the measured points, the sensor's noise part of "
               "it, not an error against a truth the simulator knows, so |F| <= U is no coverage "
               "statement; U(F) is checked against repeats by "
               "tests/evaluate/flatness_error_test.cpp";
    else
      reason = "probing_form, probing_size: P_F is a range (as F), and P_S contains the sensor's "
               "own systematic size error on a curved surface (the value it is to show), so "
               "neither |P_F| <= U nor |P_S| <= U is a coverage statement; U(P_F) and the random "
               "part of U(P_S) are checked against repeats by "
               "tests/evaluate/sphere_evaluation_test.cpp";
    skipped.push_back({{"scan", job.scan->id}, {"checks", ids}, {"reason", reason}});
    std::string& list = job.scan->source != ScanSource::kSimulated ? recorded : not_errors;
    list += (list.empty() ? "" : ", ") + job.scan->id;
  }
  if (simulated.empty())
    throw InputError(plan.path +
                     ": --validate-uncertainty repeats simulated scans whose checks are errors "
                     "against a known truth, and every scan this plan's checks use is " +
                     (recorded.empty() ? std::string()
                                       : "recorded (" + recorded +
                                             "): recorded scans cannot be repeated") +
                     (recorded.empty() || not_errors.empty() ? "" : ", or ") +
                     (not_errors.empty()
                          ? std::string()
                          : "a flat's or a sphere's (" + not_errors +
                                "): flatness_error, probing_form and probing_size are sensor "
                                "characteristics, not errors against a truth") +
                     "; there is nothing to validate");

  UncertaintyValidationOptions options;
  options.min_repeats = static_cast<int>(kMinRepeats);
  StagedDirectory staged{fs::path(out)};
  const fs::path staging = fs::absolute(staged.path());
  const auto start = std::chrono::steady_clock::now();
  std::vector<std::string> order;
  std::map<std::string, CheckSamples> by_check;
  Json scan_list = Json::array();
  for (std::size_t j = 0; j < simulated.size(); ++j) {
    const ScanJob& job = *simulated[j];
    PlanScan scan = *job.scan;
    ScanJob repeat = job;
    repeat.scan = &scan;
    repeat.per_scan_report = false;  // the statistics need the values only
    Json repeats = Json::array(), calibration_source;
    for (unsigned long long i = 0; i < n; ++i) {
      scan.seed = job.scan->seed + i;  // mod 2^64; repeat 0 is the plan's own seed
      Rng rng(scan.seed ^ kArtefactDrawStream);
      Json heights;
      repeat.simulated = repeat_config(job, draws[j], rng, heights);
      const auto t0 = std::chrono::steady_clock::now();
      const fs::path dir = staging / "repeats" / job.scan->id / std::to_string(i);
      ScanOutcome o = run_scan_job(
          repeat, plan, dir,
          (fs::path(out) / "repeats" / job.scan->id / std::to_string(i)).string(), args, threads);
      for (const CheckOutcome& c : o.outcomes) {
        if (!c.result_valid)
          throw NumericalError(job.where + ": --validate-uncertainty: repeat " + std::to_string(i) +
                               " (seed " + std::to_string(scan.seed) + "): " + c.reason +
                               "; the validation stops rather than give a coverage of the valid "
                               "repeats only");
        CheckSamples& cs = by_check[c.record.check_id];
        if (cs.samples.empty()) {
          order.push_back(c.record.check_id);
          cs = {c.plan_check_id, to_string(c.kind), c.record.quantity, job.scan->id, {},
                Json::array()};
        }
        cs.samples.push_back(
            {c.record.value_mm, c.record.expanded_uncertainty_mm, c.record.coverage_factor});
        cs.repeats.push_back({{"repeat", i},
                              {"seed", scan.seed},
                              {"value_mm", c.record.value_mm},
                              {"U_mm", c.record.expanded_uncertainty_mm},
                              {"k", c.record.coverage_factor}});
      }
      calibration_source = o.info["calibration"]["source"];
      const double seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      repeats.push_back({{"repeat", i},
                         {"seed", scan.seed},
                         {"scan_id", o.info["scan_id"]},
                         {"artefact_heights_mm", heights},
                         {"elapsed_s", seconds}});
      fs::remove_all(dir);  // ~10 MB of frames and cloud per repeat
      std::printf("== [%s] repeat %llu of %llu (seed %llu) done in %.1f s\n", job.scan->id.c_str(),
                  i + 1, n, static_cast<unsigned long long>(scan.seed), seconds);
      std::fflush(stdout);
    }
    Json info = {
        {"id", job.scan->id},
        {"preset", job.scan->sensor_preset.empty() ? Json(nullptr) : Json(job.scan->sensor_preset)},
        {"config",
         job.scan->sensor_config_path.empty() ? Json(nullptr) : Json(job.scan->sensor_config_path)},
        {"fault", job.scan->fault.given ? sim::to_json(job.fault) : Json(nullptr)},
        {"plan_seed", job.scan->seed},
        {"calibration_source", calibration_source},
        {"artefact", job.artefact->id},
        {"artefact_draw", {{"drawn", draws[j].drawn}, {"reason", draws[j].reason}}},
        {"repeats", repeats}};
    scan_list.push_back(std::move(info));
  }
  fs::remove_all(staging / "repeats");

  Json checks = Json::array(), flagged = Json::array();
  for (const std::string& id : order) {
    const CheckSamples& cs = by_check.at(id);
    Json c = to_json(summarize_coverage(id, cs.samples, options));
    c["plan_check"] = cs.plan_check;
    c["kind"] = cs.kind;
    c["quantity"] = cs.quantity;
    c["scan"] = cs.scan_id;
    c["repeats"] = cs.repeats;
    if (c["flag"] != "ok") flagged.push_back(id);
    checks.push_back(std::move(c));
  }
  const int exit_code = flagged.empty() ? 0 : static_cast<int>(ExitCode::kFailure);
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const std::string reason = std::to_string(checks.size()) + " checks over " + std::to_string(n) +
                             " repeats: " + std::to_string(checks.size() - flagged.size()) +
                             " ok, " + std::to_string(flagged.size()) + " flagged";
  const Json validation = {
      {"schema", reports::kUncertaintyValidationSchema},
      {"plan", plan_json(plan, plan_path)},
      {"run",
       {{"time_utc", utc_now_iso8601()},
        {"elapsed_s", elapsed},
        {"software", software_json()},
        {"command_line", command_line_json(args)}}},
      {"repeats", n},
      {"seeds",
       "repeat i (0-based) of a simulated scan with plan seed s is simulated with seed "
       "s + i (mod 2^64; repeat 0 uses the plan's own seed); its artefact heights are "
       "drawn from Rng(s + i XOR seed_from_name(\"tracemet verify "
       "--validate-uncertainty artefact\"))"},
      {"error_definition",
       "each check's value is its error against the truth: step_error E = H - C "
       "against the certificate (which holds the drawn truth's mean), "
       "linearity's largest deviation from the line (true value ~0); "
       "coverage = fraction of |value| <= U, E_n = value / U"},
      {"options", to_json(options)},
      {"history",
       {{"file", history ? Json(absolute(*history)) : Json(nullptr)},
        {"appended", false},
        {"note", "an uncertainty validation is not a verification run: nothing is appended"}}},
      {"scans", scan_list},
      {"skipped_scans", skipped},
      {"checks", checks},
      {"overall", {{"flagged", flagged}, {"exit_code", exit_code}, {"reason", reason}}}};
  write_files_atomic({{(staging / "uncertainty_validation.json").string(), dump_json(validation)},
                      {(staging / "uncertainty_validation.html").string(),
                       reports::render_uncertainty_validation_html(validation)}});
  staged.commit();

  std::printf("uncertainty validation %s: %llu repeats in %.0f s\n", plan.id.c_str(), n, elapsed);
  for (const Json& c : checks)
    std::printf("  %-22s coverage %.3f [%.3f, %.3f] (%d of %d)  E_n mean %+.3f std %.3f  %s\n",
                c["check_id"].get<std::string>().c_str(), c["coverage"].get<double>(),
                c["coverage_interval_95"][0].get<double>(),
                c["coverage_interval_95"][1].get<double>(), c["covered"].get<int>(),
                c["n"].get<int>(), c["en"]["mean"].get<double>(), c["en"]["std"].get<double>(),
                c["flag"].get<std::string>().c_str());
  for (const Json& sk : skipped)
    std::printf("  skipped scan %s: %s\n", sk["scan"].get<std::string>().c_str(),
                sk["reason"].get<std::string>().c_str());
  std::printf("%s\nhistory: not appended (not a verification run)\nreport: %s\n        %s\n",
              reason.c_str(), (fs::path(out) / "uncertainty_validation.json").string().c_str(),
              (fs::path(out) / "uncertainty_validation.html").string().c_str());
  return exit_code;
}

}  // namespace

int run_verify(const std::vector<std::string>& args) {
  const ParsedArgs a =
      parse_args(kCmd, args, {"--history", "--out", "--threads", "--validate-uncertainty"});
  if (a.positional.size() != 1)
    throw UsageError(kCmd + ": expected one PLAN.json argument, got " +
                     std::to_string(a.positional.size()));
  const std::string plan_path = a.positional[0];
  const std::optional<std::string> repeats = a.get("--validate-uncertainty");
  // A validation appends nothing, so it needs no history.
  const std::optional<std::string> history_arg =
      repeats ? a.get("--history") : std::optional<std::string>(a.require(kCmd, "--history"));
  const std::string history_path = history_arg ? absolute(*history_arg) : std::string();
  const std::string out = a.require(kCmd, "--out");
  const std::optional<std::string> threads = a.get("--threads");
  if (threads) (void)parse_unsigned(kCmd, "--threads", *threads);
  unsigned long long n = 0;
  if (repeats) {
    n = parse_unsigned(kCmd, "--validate-uncertainty", *repeats);
    if (n < kMinRepeats)
      throw UsageError(kCmd + ": --validate-uncertainty " + *repeats + ": at least " +
                       std::to_string(kMinRepeats) +
                       " repeats (a coverage from fewer is noise; 200 resolve it to ~0.015)");
  }

  // Everything that can be checked is checked before anything is written.
  PlanReadOptions read_options;
  read_options.known_sensor_presets = sim::preset_names();
  const VerificationPlan plan = read_verification_plan(plan_path, read_options);
  const std::vector<ScanJob> jobs = prepare_jobs(plan);
  std::vector<std::string> input_dirs;
  for (const ScanJob& j : jobs)
    if (!j.scan_dir_abs.empty()) input_dirs.push_back(j.scan_dir_abs);
  if (repeats) {
    std::vector<std::string> inputs = {plan_path};
    if (history_arg) inputs.push_back(history_path);
    check_output_path(kCmd, out, inputs, input_dirs);
    return run_validate_uncertainty(plan, plan_path, jobs, n, out, history_arg, args, threads);
  }
  check_output_path(kCmd, out, {plan_path, history_path}, input_dirs);
  check_history(history_path);

  StagedDirectory staged{fs::path(out)};
  const fs::path staging = fs::absolute(staged.path());
  std::vector<ScanOutcome> scans;
  for (const ScanJob& job : jobs)
    scans.push_back(run_scan_job(job, plan, staging / "scans" / job.scan->id,
                                 (fs::path(out) / "scans" / job.scan->id).string(), args, threads));

  // The run's records.
  const std::string time_utc = utc_now_iso8601();
  const std::string run_id = plan.id + "@" + time_utc + "#" + std::to_string(::getpid());
  const std::string version = std::string("tracemet ") + TRACEMET_VERSION;
  const std::string commit = reports::build_git_commit();
  std::vector<HistoryRecord> records;
  std::vector<const CheckOutcome*> outcomes;
  for (ScanOutcome& s : scans)
    for (CheckOutcome& o : s.outcomes) {
      o.record.run_id = run_id;
      o.record.time_utc = time_utc;
      o.record.software_version = version;
      o.record.git_commit = commit == std::string("unknown") ? "" : commit;
      records.push_back(o.record);
      outcomes.push_back(&o);
    }

  // Control charts: each check's history for this plan with this run as its newest point.
  VerificationHistory history(history_path);
  const long long records_before = history.record_count();
  Json checks = Json::array(), failed = Json::array(), inconclusive = Json::array();
  Verdict overall = Verdict::kPass;
  for (const CheckOutcome* o : outcomes) {
    std::vector<HistoryRecord> past = history.history(o->record.check_id, plan.id);
    past.push_back(o->record);
    const PlanCheck* c = nullptr;
    for (const PlanCheck& pc : plan.checks)
      if (pc.id == o->plan_check_id) c = &pc;
    checks.push_back(check_json(*o, *c, build_control_chart(past)));
    overall = combine_verdicts(overall, o->record.verdict);
    if (o->record.verdict == Verdict::kFail) failed.push_back(o->record.check_id);
    if (o->record.verdict == Verdict::kInconclusive) inconclusive.push_back(o->record.check_id);
  }
  const int exit_code = overall == Verdict::kFail           ? static_cast<int>(ExitCode::kFailure)
                        : overall == Verdict::kInconclusive ? static_cast<int>(ExitCode::kInconclusive)
                                                            : 0;
  const std::string reason =
      std::to_string(outcomes.size()) + " checks: " +
      std::to_string(outcomes.size() - failed.size() - inconclusive.size()) + " pass, " +
      std::to_string(failed.size()) + " fail, " + std::to_string(inconclusive.size()) +
      " inconclusive";
  Json scan_list = Json::array();
  for (const ScanOutcome& s : scans) scan_list.push_back(s.info);
  Json plan_info = plan_json(plan, plan_path);
  plan_info["decision_rule"] = to_string(plan.decision_rule);
  const Json verification = {
      {"schema", reports::kVerificationSchema},
      {"plan", plan_info},
      {"run",
       {{"run_id", run_id},
        {"time_utc", time_utc},
        {"software", software_json()},
        {"command_line", command_line_json(args)}}},
      {"history",
       {{"file", history_path},
        {"records_before", records_before},
        {"records_appended", static_cast<long long>(records.size())}}},
      {"scans", scan_list},
      {"checks", checks},
      {"overall",
       {{"verdict", to_string(overall)},
        {"failed", failed},
        {"inconclusive", inconclusive},
        {"exit_code", exit_code},
        {"reason", reason}}}};
  write_files_atomic(
      {{(staging / "verification.json").string(), dump_json(verification)},
       {(staging / "verification.html").string(), reports::render_verification_html(verification)}});

  // One transaction, then the directory: nothing is appended for a run whose report could not
  // be written, and the rename after it is the last step that can fail.
  history.append(records);
  try {
    staged.commit();
  } catch (const IoError& e) {
    throw IoError(std::string(e.what()) + " (the run's " + std::to_string(records.size()) +
                  " records were appended to " + history_path + " as run '" + run_id + "')");
  }

  std::printf("verification %s, run %s\n", plan.id.c_str(), run_id.c_str());
  for (const Json& c : checks)
    std::printf("  %-22s %+10.4f um  U %8.4f um  zone [%+.4f, %+.4f] um  %s\n",
                c["check_id"].get<std::string>().c_str(), 1e3 * c["value_mm"].get<double>(),
                1e3 * c["U_mm"].get<double>(), 1e3 * c["mpe_zone_mm"][0].get<double>(),
                1e3 * c["mpe_zone_mm"][1].get<double>(), c["verdict"].get<std::string>().c_str());
  std::printf("overall verdict: %s (%s)\nhistory: %s (+%zu records)\nreport: %s\n        %s\n",
              to_string(overall).c_str(), reason.c_str(), history_path.c_str(), records.size(),
              (fs::path(out) / "verification.json").string().c_str(),
              (fs::path(out) / "verification.html").string().c_str());
  return exit_code;
}

}  // namespace tracemet::cli
