// tracemet evaluate: measurements against artefact certificates.
//   evaluate step CLOUD.ply --artefact CERT.json [--calib CALIB.json] [--temperature C
//       --u-temperature K] [--mpe-um X] [--decision-rule R] [--edge-band F] [--loss L]
//       --out RESULT.json
// (evaluate/step_evaluation.h);
//   evaluate flatness CLOUD.ply [--outliers none|k_sigma] [--outlier-k K] [--mc-trials N]
//       [--seed S] --out RESULT.json
// (evaluate/flatness.h: least-squares and minimum-zone flatness, Monte Carlo uncertainty from
// the cloud's per-point covariances).
#include <cmath>
#include <cstdio>
#include <optional>

#include "core/error.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "core/sha256.h"
#include "evaluate/artefact_certificate.h"
#include "evaluate/flatness.h"
#include "evaluate/step_evaluation.h"
#include "io/ply.h"
#include "tools/cli_args.h"
#include "tools/commands.h"
#include "triangulate/sensor.h"

namespace tracemet::cli {

namespace {

int run_evaluate_step(const std::vector<std::string>& args) {
  const std::string cmd = "evaluate step";
  const ParsedArgs a = parse_args(cmd, args,
                                  {"--artefact", "--calib", "--temperature", "--u-temperature",
                                   "--mpe-um", "--decision-rule", "--edge-band", "--loss", "--out"});
  if (a.positional.size() != 1)
    throw UsageError(cmd + ": expected one CLOUD.ply argument, got " +
                     std::to_string(a.positional.size()));
  const std::string cloud_path = a.positional[0];
  const std::string cert_path = a.require(cmd, "--artefact");
  const std::string out = a.require(cmd, "--out");
  const std::optional<std::string> calib_path = a.get("--calib");
  std::vector<std::string> inputs = {cloud_path, cert_path};
  if (calib_path) inputs.push_back(*calib_path);
  check_output_path(cmd, out, inputs);

  StepEvaluationOptions options;
  if (a.get("--temperature").has_value() != a.get("--u-temperature").has_value())
    throw UsageError(cmd + ": --temperature and --u-temperature go together");
  if (auto t = a.get("--temperature")) {
    options.temperature_c = parse_number(cmd, "--temperature", *t, -49.0, 99.0);
    options.u_temperature_k = parse_number(cmd, "--u-temperature", *a.get("--u-temperature"),
                                           0.0, 100.0);
  }
  if (auto m = a.get("--mpe-um")) options.mpe_mm = parse_number(cmd, "--mpe-um", *m, 1e-6, 1e6) * 1e-3;
  if (auto r = a.get("--decision-rule"))
    options.decision_rule = parse_decision_rule(*r, cmd + ": --decision-rule");
  if (auto e = a.get("--edge-band"))
    options.edge_band_fraction = parse_number(cmd, "--edge-band", *e, 0.0, 0.49);
  if (auto l = a.get("--loss")) {
    options.fit.loss = parse_robust_loss(*l, cmd + ": --loss");
    if (options.fit.loss == RobustLoss::kHuber) options.fit.tuning_constant = 1.345;
  }

  const ArtefactCertificate certificate = read_artefact_certificate(cert_path);
  std::optional<SheetOfLightSensor> sensor;
  if (calib_path) sensor = read_sensor_calibration(*calib_path);
  const PointCloud cloud = read_ply(cloud_path);
  const StepEvaluation ev =
      evaluate_steps(cloud, certificate, sensor ? &*sensor : nullptr, options);

  const Json result = {{"schema", "tracemet.step_evaluation/1"},
                       {"software", std::string("tracemet ") + TRACEMET_VERSION},
                       {"cloud", file_json(cloud_path)},
                       {"artefact", file_json(cert_path)},
                       {"calibration", calib_path ? file_json(*calib_path) : Json(nullptr)},
                       {"result", to_json(ev)}};
  write_file_atomic(out, dump_json(result));

  std::printf("artefact %s (certificate %s), reference level %s\n", ev.certificate_id.c_str(),
              ev.certificate_number.c_str(), ev.reference_level.c_str());
  std::printf("%-8s %12s %12s %10s %9s %9s %6s %7s %s\n", "step", "height_um", "cert_um",
              "error_um", "U_um", "U_err_um", "k", "E_n", "verdict");
  for (const auto& s : ev.steps)
    std::printf("%-8s %12.3f %12.3f %+10.3f %9.3f %9.3f %6.2f %7.2f %s\n", s.name.c_str(),
                s.height_mm * 1e3, s.certified_mm * 1e3, s.error_mm * 1e3, s.U_height_mm * 1e3,
                s.U_error_mm * 1e3, s.k_height, s.en,
                s.decision ? to_string(s.decision->verdict).c_str() : "-");
  for (const auto& l : ev.levels)
    std::printf("level %-8s points %7zu of %7zu  RMS %.3f um  PV %.3f um  down-weighted %zu\n",
                l.name.c_str(), l.points_used, l.points_in_level, l.fit.rms_mm * 1e3,
                l.fit.pv_mm * 1e3, l.fit.down_weighted);
  if (ev.linearity.computed)
    std::printf("linearity %.4f %% of FS %.3f um (seed 003 eq 21)\n",
                ev.linearity.linearity_percent, ev.linearity.full_scale_mm * 1e3);
  for (const auto& w : ev.summary.warnings) std::printf("warning: %s\n", w.c_str());
  if (ev.summary.verdict) {
    std::printf("verdict: %s (%s, MPE %.3f um)\n", to_string(*ev.summary.verdict).c_str(),
                to_string(options.decision_rule).c_str(), *options.mpe_mm * 1e3);
    // Not proven to conform (fail or inconclusive): exit code 1; the file says which.
    if (*ev.summary.verdict != Verdict::kPass) return static_cast<int>(ExitCode::kFailure);
  }
  return 0;
}

int run_evaluate_flatness(const std::vector<std::string>& args) {
  const std::string cmd = "evaluate flatness";
  const ParsedArgs a =
      parse_args(cmd, args, {"--outliers", "--outlier-k", "--mc-trials", "--seed", "--out"});
  if (a.positional.size() != 1)
    throw UsageError(cmd + ": expected one CLOUD.ply argument, got " +
                     std::to_string(a.positional.size()));
  const std::string cloud_path = a.positional[0];
  const std::string out = a.require(cmd, "--out");
  check_output_path(cmd, out, {cloud_path});

  // Bad option values are usage errors (exit code 2) naming the option, like parse_number's.
  FlatnessOptions options;
  if (auto r = a.get("--outliers")) {
    try {
      options.outlier_rule = parse_flatness_outlier_rule(*r, cmd + ": --outliers");
    } catch (const InputError& e) {
      throw UsageError(e.what());
    }
  }
  if (auto k = a.get("--outlier-k")) options.outlier_k = parse_number(cmd, "--outlier-k", *k, 2.0, 100.0);
  if (auto n = a.get("--mc-trials")) {
    // 0 (no uncertainty) or at least 1/(1 − p) = 20 for the 95 % interval (JCGM 101 7.2.2).
    constexpr unsigned long long kMinTrials = 20, kMaxTrials = 10000000;
    const unsigned long long trials = parse_unsigned(cmd, "--mc-trials", *n);
    if (trials != 0 && (trials < kMinTrials || trials > kMaxTrials))
      throw UsageError(cmd + ": --mc-trials expects 0 or an integer in [" +
                       std::to_string(kMinTrials) + ", " + std::to_string(kMaxTrials) +
                       "] (at least 1/(1 - 0.95) = 20 trials for a 95 % interval), got '" + *n +
                       "'");
    options.monte_carlo_trials = static_cast<int>(trials);
  }
  if (auto sd = a.get("--seed")) options.seed = parse_unsigned(cmd, "--seed", *sd);
  // Without --mc-trials a cloud without per-point covariances is evaluated without uncertainty
  // (the result's uncertainty.status and a warning say so); an explicit --mc-trials N > 0 on
  // such a cloud is an error (exit code 3).
  options.skip_uncertainty_without_covariance = !a.get("--mc-trials").has_value();
  const PointCloud cloud = read_ply(cloud_path);
  const FlatnessResult r = evaluate_flatness(cloud, options);

  const Json result = {{"schema", "tracemet.flatness_evaluation/1"},
                       {"software", std::string("tracemet ") + TRACEMET_VERSION},
                       {"cloud", file_json(cloud_path)},
                       {"result", to_json(r)}};
  write_file_atomic(out, dump_json(result));

  std::printf("points %zu (used %zu, removed %zu)\n", r.points_given, r.points_used,
              r.points_removed);
  std::printf("least squares: PV %.4f um  RMS %.4f um\n", r.ls_peak_to_valley_mm * 1e3,
              r.ls_rms_mm * 1e3);
  std::printf("minimum zone:  %.4f um (%s)\n", r.minimum_zone.width_mm * 1e3,
              r.minimum_zone.kind.c_str());
  if (r.uncertainty.evaluated) {
    const FlatnessUncertainty& u = r.uncertainty.minimum_zone;
    std::printf("Monte Carlo (%d trials): u %.4f um, %.0f %% interval [%.4f, %.4f] um, noise bias "
                "of the peak-to-valley %+.4f um (not subtracted)\n",
                r.uncertainty.trials, u.u_mm * 1e3, 100 * r.uncertainty.coverage_probability,
                u.interval_low_mm * 1e3, u.interval_high_mm * 1e3, u.noise_bias_mm * 1e3);
  } else {
    std::printf("uncertainty: %s\n", r.uncertainty.status.c_str());
  }
  for (const auto& w : r.warnings) std::printf("warning: %s\n", w.c_str());
  return 0;
}

}  // namespace

int run_evaluate(const std::vector<std::string>& args) {
  if (args.empty()) throw UsageError("evaluate: expected a measurement: step or flatness");
  const std::vector<std::string> rest(args.begin() + 1, args.end());
  if (args[0] == "step") return run_evaluate_step(rest);
  if (args[0] == "flatness") return run_evaluate_flatness(rest);
  throw UsageError("evaluate: unknown measurement '" + args[0] + "' (known: step, flatness)");
}

}  // namespace tracemet::cli
