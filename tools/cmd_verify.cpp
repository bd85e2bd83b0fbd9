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
#include <unistd.h>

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
#include "core/sha256.h"
#include "core/utc_time.h"
#include "evaluate/control_chart.h"
#include "evaluate/verification_checks.h"
#include "evaluate/verification_history.h"
#include "evaluate/verification_plan.h"
#include "reports/build_info.h"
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
};

// The checks this program can evaluate today; the others are named in an error before any work.
bool supported(CheckKind kind) {
  return kind == CheckKind::kStepError || kind == CheckKind::kLinearity ||
         kind == CheckKind::kSphereSpacing;
}

std::vector<ScanJob> prepare_jobs(const VerificationPlan& plan) {
  for (std::size_t i = 0; i < plan.checks.size(); ++i) {
    const PlanCheck& c = plan.checks[i];
    if (!supported(c.kind))
      throw InputError(plan.path + ": checks[" + std::to_string(i) + "] ('" + c.id + "'): kind '" +
                       to_string(c.kind) +
                       "' cannot be evaluated by tracemet verify yet (it evaluates step_error and "
                       "linearity on step artefacts and sphere_spacing on ball bars); remove the "
                       "check or run it by hand");
  }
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

// The first step_error (sphere_spacing) check of a scan gives the per-scan evaluation its MPE
// and rule (the per-scan verdicts); every check's own verdict is decided from its own MPE.
const PlanCheck* report_check(const ScanJob& job) {
  for (const PlanCheck* c : job.checks)
    if (c->kind == CheckKind::kStepError || c->kind == CheckKind::kSphereSpacing) return c;
  return nullptr;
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
// reconstruct, evaluate the step artefact, write the per-scan report, derive the checks.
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
  // Step artefacts: evaluate step and the per-scan report; ball bars: evaluate spheres (the
  // report module has no section for sphere results yet).
  const bool step_artefact = job.artefact->certificate.is_step_artefact();
  const std::string evaluation = step_artefact ? "steps.json" : "spheres.json";
  std::vector<std::string> ev = {"evaluate", step_artefact ? "step" : "spheres", "cloud.ply",
                                 "--artefact", absolute(job.artefact->certificate_path),
                                 "--calib", calibration, "--out", evaluation};
  if (const PlanCheck* c = report_check(job))
    ev.insert(ev.end(), {"--mpe-um", mm_arg(c->mpe), "--decision-rule", to_string(c->decision_rule)});
  // Its exit code 1 (not all pass) is the checks' business.
  step(step_artefact ? "evaluate step" : "evaluate spheres", ev, run_evaluate);
  if (step_artefact) {
    std::printf("== [%s] report\n", s.id.c_str());
    write_report({"steps.json"}, context, ".", "", fs::path(shown_dir));
  }

  const Json result = read_json_file(evaluation);
  ScanOutcome out;
  const std::string scan_id = sha256_file_hex((fs::path(scan_path) / "scan.json").string());
  for (const PlanCheck* c : job.checks)
    for (CheckOutcome& o :
         step_artefact
             ? step_check_outcomes(result.at("result"), *c, plan.id, shown_dir + "/steps.json")
             : sphere_check_outcomes(result.at("result"), *c, plan.id, shown_dir + "/spheres.json")) {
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

}  // namespace

int run_verify(const std::vector<std::string>& args) {
  const ParsedArgs a = parse_args(kCmd, args, {"--history", "--out", "--threads"});
  if (a.positional.size() != 1)
    throw UsageError(kCmd + ": expected one PLAN.json argument, got " +
                     std::to_string(a.positional.size()));
  const std::string plan_path = a.positional[0];
  const std::string history_path = absolute(a.require(kCmd, "--history"));
  const std::string out = a.require(kCmd, "--out");
  const std::optional<std::string> threads = a.get("--threads");
  if (threads) (void)parse_unsigned(kCmd, "--threads", *threads);

  // Everything that can be checked is checked before anything is written.
  PlanReadOptions read_options;
  read_options.known_sensor_presets = sim::preset_names();
  const VerificationPlan plan = read_verification_plan(plan_path, read_options);
  const std::vector<ScanJob> jobs = prepare_jobs(plan);
  std::vector<std::string> input_dirs;
  for (const ScanJob& j : jobs)
    if (!j.scan_dir_abs.empty()) input_dirs.push_back(j.scan_dir_abs);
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
  Json command_line = Json::array({"tracemet", kCmd});
  for (const auto& arg : args) command_line.push_back(arg);
  const Json verification = {
      {"schema", reports::kVerificationSchema},
      {"plan",
       {{"id", plan.id},
        {"description", plan.description},
        {"file", absolute(plan_path)},
        {"sha256", sha256_file_hex(plan_path)},
        {"decision_rule", to_string(plan.decision_rule)}}},
      {"run",
       {{"run_id", run_id},
        {"time_utc", time_utc},
        {"software",
         {{"name", "tracemet"},
          {"version", TRACEMET_VERSION},
          {"git_commit", commit},
          {"git_dirty", reports::build_git_dirty()}}},
        {"command_line", command_line}}},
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
