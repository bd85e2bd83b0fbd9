// tracemet evaluate: measurements against artefact certificates.
//   evaluate step CLOUD.ply --artefact CERT.json [--calib CALIB.json] [--temperature C
//       --u-temperature K] [--mpe-um X] [--decision-rule R] [--edge-band F] [--loss L]
//       --out RESULT.json
// (evaluate/step_evaluation.h);
//   evaluate flatness CLOUD.ply [--outliers none|k_sigma|largest_fraction] [--outlier-k K] [--mc-trials N]
//       [--seed S] --out RESULT.json
// (evaluate/flatness.h: least-squares and minimum-zone flatness, Monte Carlo uncertainty from
// the cloud's per-point covariances);
//   evaluate spheres CLOUD.ply --artefact CERT.json [--calib CALIB.json] [--temperature C
//       --u-temperature K] [--mpe-um X] [--form-mpe-um X] [--decision-rule R] [--mc-trials N]
//       [--seed S] [--threads N] --out RESULT.json
// (evaluate/sphere_evaluation.h: ball bar sphere-spacing error; sphere probing size error P_S
// against --mpe-um and probing form error P_F, evaluate/probing_form.h, against --form-mpe-um);
//   evaluate flatness-error CLOUD.ply --artefact CERT.json [--calib CALIB.json] [--mpe-um X]
//       [--decision-rule R] [--mc-trials N] [--seed S] [--threads N] --out RESULT.json
// (evaluate/flatness_error.h: VDI/VDE 2634-2 flatness measurement error F on a certified flat).
#include <cmath>
#include <cstdio>
#include <optional>
#include <set>

#include "core/error.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "core/sha256.h"
#include "evaluate/artefact_certificate.h"
#include "evaluate/flatness.h"
#include "evaluate/flatness_error.h"
#include "evaluate/sphere_evaluation.h"
#include "evaluate/step_evaluation.h"
#include "io/ply.h"
#include "tools/cli_args.h"
#include "tools/commands.h"
#include "triangulate/sensor.h"

namespace tracemet::cli {

namespace {

// What every evaluation against a certificate shares: CLOUD.ply, --artefact, --calib, --out,
// the artefact temperature, the MPE and the decision rule; and the inputs read from them.
struct CertificateEvaluation {
  ParsedArgs args;
  std::string cloud_path, cert_path, out;
  std::optional<std::string> calib_path;
  std::optional<double> temperature_c;
  double u_temperature_k = 0.0;
  std::optional<double> mpe_mm;
  DecisionRule decision_rule = DecisionRule::kGuardBanded;

  // Parses the shared options plus `extra_options`; checks the output path.
  // `thermal` false: no --temperature / --u-temperature (a quantity they do not change).
  CertificateEvaluation(const std::string& cmd, const std::vector<std::string>& argv,
                        std::set<std::string> extra_options, bool thermal = true)
      : args(parse_args(cmd, argv, [&] {
          extra_options.insert({"--artefact", "--calib", "--mpe-um", "--decision-rule", "--out"});
          if (thermal) extra_options.insert({"--temperature", "--u-temperature"});
          return extra_options;
        }())) {
    if (args.positional.size() != 1)
      throw UsageError(cmd + ": expected one CLOUD.ply argument, got " +
                       std::to_string(args.positional.size()));
    cloud_path = args.positional[0];
    cert_path = args.require(cmd, "--artefact");
    out = args.require(cmd, "--out");
    calib_path = args.get("--calib");
    std::vector<std::string> inputs = {cloud_path, cert_path};
    if (calib_path) inputs.push_back(*calib_path);
    check_output_path(cmd, out, inputs);
    if (args.get("--temperature").has_value() != args.get("--u-temperature").has_value())
      throw UsageError(cmd + ": --temperature and --u-temperature go together");
    if (auto t = args.get("--temperature")) {
      temperature_c = parse_number(cmd, "--temperature", *t, -49.0, 99.0);
      u_temperature_k =
          parse_number(cmd, "--u-temperature", *args.get("--u-temperature"), 0.0, 100.0);
    }
    if (auto m = args.get("--mpe-um")) mpe_mm = parse_number(cmd, "--mpe-um", *m, 1e-6, 1e6) * 1e-3;
    if (auto r = args.get("--decision-rule"))
      decision_rule = parse_decision_rule(*r, cmd + ": --decision-rule");
  }
  template <typename Options>
  void set(Options& o) const {
    o.temperature_c = temperature_c;
    o.u_temperature_k = u_temperature_k;
    set_decision(o);
  }
  template <typename Options>
  void set_decision(Options& o) const {
    o.mpe_mm = mpe_mm;
    o.decision_rule = decision_rule;
  }
  [[nodiscard]] ArtefactCertificate certificate() const { return read_artefact_certificate(cert_path); }
  [[nodiscard]] std::optional<SheetOfLightSensor> sensor() const {
    if (!calib_path) return std::nullopt;
    return read_sensor_calibration(*calib_path);
  }
  [[nodiscard]] PointCloud cloud() const { return read_ply(cloud_path); }
  // Prints the warnings and the verdict; the exit code: 1 unless the verdict is pass (not proven
  // to conform: fail or inconclusive; the file says which), 0 without one.
  [[nodiscard]] int finish(const std::vector<std::string>& warnings,
                           const std::optional<Verdict>& verdict) const {
    for (const auto& w : warnings) std::printf("warning: %s\n", w.c_str());
    if (!verdict) return 0;
    std::printf("verdict: %s (%s, MPE %.3f um)\n", to_string(*verdict).c_str(),
                to_string(decision_rule).c_str(), *mpe_mm * 1e3);
    return *verdict == Verdict::kPass ? 0 : static_cast<int>(ExitCode::kFailure);
  }
  // The result file: schema, software, the inputs with their hashes, the result.
  void write(const std::string& schema, Json result) const {
    const Json doc = {{"schema", schema},
                      {"software", std::string("tracemet ") + TRACEMET_VERSION},
                      {"cloud", file_json(cloud_path)},
                      {"artefact", file_json(cert_path)},
                      {"calibration", calib_path ? file_json(*calib_path) : Json(nullptr)},
                      {"result", std::move(result)}};
    write_file_atomic(out, dump_json(doc));
  }
};

int run_evaluate_step(const std::vector<std::string>& args) {
  const std::string cmd = "evaluate step";
  const CertificateEvaluation e(cmd, args, {"--edge-band", "--loss"});
  StepEvaluationOptions options;
  e.set(options);
  if (auto b = e.args.get("--edge-band"))
    options.edge_band_fraction = parse_number(cmd, "--edge-band", *b, 0.0, 0.49);
  if (auto l = e.args.get("--loss")) {
    options.fit.loss = parse_robust_loss(*l, cmd + ": --loss");
    if (options.fit.loss == RobustLoss::kHuber) options.fit.tuning_constant = 1.345;
  }
  const std::optional<SheetOfLightSensor> sensor = e.sensor();
  const StepEvaluation ev =
      evaluate_steps(e.cloud(), e.certificate(), sensor ? &*sensor : nullptr, options);
  e.write("tracemet.step_evaluation/1", to_json(ev));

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
  return e.finish(ev.summary.warnings, ev.summary.verdict);
}

// --mc-trials N: 0 (no uncertainty, where allowed) or an integer in [20, 1e7] (at least
// 1/(1 − 0.95) = 20 trials for the 95 % interval, JCGM 101 7.2.2); a usage error otherwise.
int parse_mc_trials(const std::string& cmd, const std::string& text, bool zero_allowed) {
  constexpr unsigned long long kMinTrials = 20, kMaxTrials = 10000000;
  const unsigned long long trials = parse_unsigned(cmd, "--mc-trials", text);
  if ((trials == 0 && !zero_allowed) ||
      (trials != 0 && (trials < kMinTrials || trials > kMaxTrials)))
    throw UsageError(cmd + ": --mc-trials expects " + (zero_allowed ? "0 or " : "") +
                     "an integer in [" + std::to_string(kMinTrials) + ", " +
                     std::to_string(kMaxTrials) +
                     "] (at least 1/(1 - 0.95) = 20 trials for a 95 % interval), got '" + text +
                     "'");
  return static_cast<int>(trials);
}

// The Monte Carlo options of an evaluation: --mc-trials (>= 20), --seed, --threads.
template <typename Options>
void set_monte_carlo(const std::string& cmd, const ParsedArgs& args, Options& o) {
  if (auto n = args.get("--mc-trials")) o.monte_carlo_trials = parse_mc_trials(cmd, *n, false);
  if (auto sd = args.get("--seed")) o.seed = parse_unsigned(cmd, "--seed", *sd);
  if (auto t = args.get("--threads")) o.threads = static_cast<int>(parse_unsigned(cmd, "--threads", *t));
}

int run_evaluate_flatness_error(const std::vector<std::string>& args) {
  const std::string cmd = "evaluate flatness-error";
  const CertificateEvaluation e(cmd, args, {"--mc-trials", "--seed", "--threads"}, false);
  FlatnessErrorOptions options;
  e.set_decision(options);
  set_monte_carlo(cmd, e.args, options);
  const std::optional<SheetOfLightSensor> sensor = e.sensor();
  const FlatnessErrorEvaluation ev =
      evaluate_flatness_error(e.cloud(), e.certificate(), sensor ? &*sensor : nullptr, options);
  e.write("tracemet.flatness_error_evaluation/1", to_json(ev));

  std::printf("artefact %s (certificate %s), certified flatness %.4f um (U %.4f um, k %.1f) over "
              "%.3f mm\n",
              ev.certificate_id.c_str(), ev.certificate_number.c_str(),
              ev.certified_flatness_mm * 1e3, ev.certified_expanded_uncertainty_mm * 1e3,
              ev.certified_coverage_factor, ev.aperture_mm);
  std::printf("area: %zu of %zu points, coverage %.3f of %d cells; %zu points removed (%.2f %%)\n",
              ev.points_in_area, ev.cloud_points, ev.area_coverage, ev.coverage_cells,
              ev.flatness.points_removed, 100.0 * ev.options.outlier_fraction);
  std::printf("flatness measurement error F %.4f um  U %.4f um (k %.0f; u random %.4f, artefact "
              "%.4f um)  minimum zone %.4f um  noise bias %+.4f um  %s\n",
              ev.value_mm * 1e3, ev.U_value_mm * 1e3, ev.k_value, ev.u_random_mm * 1e3,
              ev.u_artefact_mm * 1e3, ev.minimum_zone_mm * 1e3,
              ev.flatness.uncertainty.ls_peak_to_valley.noise_bias_mm * 1e3,
              ev.decision ? to_string(ev.decision->verdict).c_str() : "-");
  return e.finish(ev.summary.warnings, ev.summary.verdict);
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
  if (auto n = a.get("--mc-trials")) options.monte_carlo_trials = parse_mc_trials(cmd, *n, true);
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

int run_evaluate_spheres(const std::vector<std::string>& args) {
  const std::string cmd = "evaluate spheres";
  const CertificateEvaluation e(cmd, args, {"--form-mpe-um", "--mc-trials", "--seed", "--threads"});
  SphereEvaluationOptions options;
  e.set(options);
  if (auto m = e.args.get("--form-mpe-um"))
    options.form_mpe_mm = parse_number(cmd, "--form-mpe-um", *m, 1e-6, 1e6) * 1e-3;
  set_monte_carlo(cmd, e.args, options.probing_form);
  const std::optional<SheetOfLightSensor> sensor = e.sensor();
  const SphereEvaluation ev =
      evaluate_spheres(e.cloud(), e.certificate(), sensor ? &*sensor : nullptr, options);
  e.write("tracemet.sphere_evaluation/1", to_json(ev));

  std::printf("artefact %s (certificate %s, %s)\n", ev.certificate_id.c_str(),
              ev.certificate_number.c_str(), to_string(ev.artefact_type).c_str());
  for (const EvaluatedSphere& s : ev.spheres)
    std::printf("sphere %-6s centre (%.4f, %.4f, %.4f) mm  D %.4f mm  U %.3f um  points %zu  "
                "RMS %.3f um\n",
                s.name.c_str(), s.centre_mm.x(), s.centre_mm.y(), s.centre_mm.z(), s.diameter_mm,
                s.U_diameter_mm * 1e3, s.points, s.residual_rms_mm * 1e3);
  const EvaluatedSphereQuantity& q = ev.result;
  std::printf("%s %.4f mm (certified %.4f mm)  %s %+.3f um  U %.3f um (k %.2f)  E_n %.2f  %s\n",
              q.quantity.c_str(), q.value_mm, q.certified_mm, q.error_name.c_str(),
              q.error_mm * 1e3, q.U_error_mm * 1e3, q.k_error, q.en,
              q.decision ? to_string(q.decision->verdict).c_str() : "-");
  if (const auto& pf = ev.probing_form)
    std::printf("probing_form_error %.3f um  U %.3f um (k %.0f; u random %.3f, artefact %.3f, "
                "calibration %.3f um)  %zu of %zu points, %zu removed  noise bias %+.3f um  %s\n",
                pf->value_mm * 1e3, pf->U_value_mm * 1e3, pf->k_value, pf->u_random_mm * 1e3,
                pf->u_artefact_mm * 1e3, pf->u_calibration_mm * 1e3, pf->points_used,
                pf->points_given, pf->points_removed,
                pf->monte_carlo.noise_bias_mm * 1e3,
                pf->decision ? to_string(pf->decision->verdict).c_str() : "-");
  return e.finish(ev.summary.warnings, ev.summary.verdict);
}

}  // namespace

int run_evaluate(const std::vector<std::string>& args) {
  if (args.empty())
    throw UsageError("evaluate: expected a measurement: step, flatness, flatness-error or spheres");
  const std::vector<std::string> rest(args.begin() + 1, args.end());
  if (args[0] == "step") return run_evaluate_step(rest);
  if (args[0] == "flatness") return run_evaluate_flatness(rest);
  if (args[0] == "spheres") return run_evaluate_spheres(rest);
  if (args[0] == "flatness-error") return run_evaluate_flatness_error(rest);
  throw UsageError("evaluate: unknown measurement '" + args[0] +
                   "' (known: step, flatness, flatness-error, spheres)");
}

}  // namespace tracemet::cli
