// tracemet: one program, a table of subcommands, each a thin handler over the libraries.
#include <cstdio>
#include <cstring>
#include <exception>
#include <functional>
#include <iostream>
#include <string>
#include <vector>

#include "core/error.h"
#include "tools/commands.h"

namespace {

struct Command {
  const char* name;
  const char* usage;
  std::function<int(const std::vector<std::string>&)> run;
};

const std::vector<Command>& commands() {
  static const std::vector<Command> table = {
      {"simulate", "simulate [--config FILE | --preset NAME] --out SCAN_DIR [--seed N] [--threads N]\n"
                   "      virtual scanner: writes a scan directory (frames, stage.csv, scan.json,\n"
                   "      truth.json); without --config/--preset the default step-master scan;\n"
                   "      --print-config prints the config instead\n"
                   "  tracemet simulate --calib-preset NAME | --calib-config FILE [--preset NAME |\n"
                   "      --config FILE] --out SET_DIR [--seed N]\n"
                   "      a calibration image set (target, laser and stage-motion images,\n"
                   "      calibset.json, truth.json) for the sensor the set names or the one given",
       tracemet::cli::run_simulate},
      {"calibrate", "calibrate camera --images DIR --target TARGET.json --out CAMERA.json\n"
                    "      [--model pinhole|scheimpflug|telecentric]\n"
                    "      camera calibration with covariance from a calibration image set (a\n"
                    "      directory with calibset.json, or plain target images with --model)",
       tracemet::cli::run_calibrate},
      {"reconstruct", "reconstruct SCAN_DIR --calib CALIB.json --out CLOUD.ply\n"
                      "      [--extractor centroid|gauss|steger] [--summary SUMMARY.json] [--threads N]\n"
                      "      [--stage-u-mm U] [--no-covariance | --total-covariance]\n"
                      "      stripe extraction + triangulation + mosaic, per-point covariance;\n"
                      "      CALIB may be a simulator truth.json; the summary defaults to CLOUD.json",
       tracemet::cli::run_reconstruct},
      {"steps", "steps CLOUD.ply [--truth TRUTH.json] [--out RESULT.json] [--edge-margin-mm X]\n"
                "      step heights of a step master from its cloud; with --truth, the\n"
                "      deviations from the simulated truth",
       tracemet::cli::run_steps},
      {"budget", "budget MODEL.json [--coverage P] [--second-order] [--mc N|adaptive [--seed S]]\n"
                 "      [--out BUDGET.json]\n"
                 "      GUM uncertainty budget of a measurement model file (inputs, correlations,\n"
                 "      expressions; docs/formats.md); --mc adds the JCGM 101 Monte Carlo result\n"
                 "      and the validation of the GUM result",
       tracemet::cli::run_budget},
      {"evaluate", "evaluate step CLOUD.ply --artefact CERT.json --out RESULT.json [--calib CALIB.json]\n"
                   "      [--temperature C --u-temperature K] [--mpe-um X]\n"
                   "      [--decision-rule iso14253_guard_banded|simple_acceptance]\n"
                   "      [--edge-band F] [--loss tukey|huber|none]\n"
                   "      step heights against the artefact's certificate: GUM uncertainty per step\n"
                   "      (fit, calibration covariance, thermal, certificate), E_n, linearity and\n"
                   "      with --mpe-um the ISO 14253-1 verdicts (exit code 1 unless all pass)\n"
                   "  evaluate flatness CLOUD.ply --out RESULT.json\n"
                   "      [--outliers none|k_sigma|largest_fraction]\n"
                   "      [--outlier-k K] [--mc-trials N] [--seed S]\n"
                   "      least-squares and minimum-zone flatness, Monte Carlo uncertainty from the\n"
                   "      cloud's per-point covariances (the noise bias of the PV is reported)\n"
                   "  evaluate spheres CLOUD.ply --artefact CERT.json --out RESULT.json\n"
                   "      [--calib CALIB.json] [--temperature C --u-temperature K] [--mpe-um X]\n"
                   "      [--form-mpe-um X] [--decision-rule R] [--mc-trials N] [--seed S]\n"
                   "      [--threads N]\n"
                   "      a ball bar's sphere-spacing error, or a sphere's probing size error P_S\n"
                   "      (--mpe-um) and probing form error P_F (--form-mpe-um, Monte Carlo\n"
                   "      uncertainty; needs the certificate's form) (VDI/VDE 2634-2), with GUM\n"
                   "      uncertainties, E_n and verdicts\n"
                   "  evaluate flatness-error CLOUD.ply --artefact CERT.json --out RESULT.json\n"
                   "      [--calib CALIB.json] [--mpe-um X] [--decision-rule R] [--mc-trials N]\n"
                   "      [--seed S] [--threads N]\n"
                   "      the flatness measurement error F (VDI/VDE 2634-2) on a certified optical\n"
                   "      flat, with its uncertainty and a verdict against [0, MPE]",
       tracemet::cli::run_evaluate},
      {"align", "align CLOUD --cad MESH[,MESH...] --out RESULT.json [--init POSE.json]\n"
                "      [--datums DATUMS.json [--alignment best-fit|datums]]\n"
                "      [--deviation-map MAP.png] [--cloud-units mm|m|um|inch] [--cad-units U]\n"
                "      [--tolerance-mm T] [--decision-rule R] [--loss tukey|huber|none]\n"
                "      [--trim F] [--max-distance-mm D] [--threads N]\n"
                "      ICP of the scan against the exact CAD surface (start: POSE.json or an\n"
                "      earlier RESULT.json, the 3-2-1 datums, or the principal axes); with\n"
                "      --alignment datums the datum reference frame instead of the ICP; pose\n"
                "      covariance, signed deviations (+ outside) with\n"
                "      statistics per region (one per CAD file), histogram and colour map; with\n"
                "      --tolerance-mm the ISO 14253-1 verdict (exit code 1 unless pass)",
       tracemet::cli::run_align},
      {"report", "report RESULT.json... --out DIR [--part ID] [--operator NAME] [--station NAME]\n"
                 "      [--notes TEXT] [--pdf auto|on|off]\n"
                 "      the per-scan report of evaluation results: report.json (schema\n"
                 "      tracemet.report/1), a self-contained report.html and, with Chromium,\n"
                 "      report.pdf; every input traced by its SHA-256 (exit code 1 unless the\n"
                 "      overall verdict is pass or not evaluated)",
       tracemet::cli::run_report},
      {"scan", "scan SCAN_DIR --calib CALIB.json [--artefact CERT.json] [--cad MESH[,MESH...]]\n"
               "      --out DIR [--mpe-um X] [--tolerance-mm T] [--temperature C --u-temperature K]\n"
               "      [--extractor E] [--mc-trials N] [--part ID] [--operator NAME]\n"
               "      [--station NAME] [--notes TEXT] [--pdf auto|on|off] [--threads N]\n"
               "      one shot: reconstruct, evaluate against the certificate (step artefact or\n"
               "      optical flat) and/or align to the CAD, and report, into the new DIR",
       tracemet::cli::run_scan},
      {"verify", "verify PLAN.json --history HISTORY.sqlite --out DIR [--threads N]\n"
                 "      runs every check of a verification plan (simulated or recorded scans,\n"
                 "      step error and linearity against the plan's MPEs), appends one record\n"
                 "      per check to the history and writes verification.json / .html with a\n"
                 "      control chart per check and each scan's report, into the new DIR\n"
                 "      (exit code 0 all pass, 1 any fails, 6 some inconclusive)",
       tracemet::cli::run_verify},
  };
  return table;
}

void print_help(std::FILE* to) {
  std::fprintf(to, "tracemet %s - laser-triangulation metrology\n\nusage: tracemet <command> ...\n\n",
               TRACEMET_VERSION);
  for (const auto& c : commands()) std::fprintf(to, "  tracemet %s\n\n", c.usage);
  std::fprintf(to,
               "exit codes: 0 ok, 1 verdict fail, 2 usage, 3 invalid input, 4 numerical "
               "failure, 5 i/o error, 6 inconclusive (verify), 70 internal error\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    print_help(stderr);
    return static_cast<int>(tracemet::ExitCode::kUsage);
  }
  const std::string name = argv[1];
  if (name == "help" || name == "--help" || name == "-h") {
    print_help(stdout);
    return 0;
  }
  if (name == "version" || name == "--version") {
    std::printf("tracemet %s\n", TRACEMET_VERSION);
    return 0;
  }
  const std::vector<std::string> args(argv + 2, argv + argc);
  for (const auto& c : commands()) {
    if (name != c.name) continue;
    try {
      return c.run(args);
    } catch (const tracemet::Error& e) {
      std::fprintf(stderr, "error: %s\n", e.what());
      return static_cast<int>(e.exit_code());
    } catch (const std::bad_alloc&) {
      std::fprintf(stderr, "error: out of memory\n");
      return static_cast<int>(tracemet::ExitCode::kIo);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "error: internal: %s (please report this)\n", e.what());
      return static_cast<int>(tracemet::ExitCode::kInternal);
    }
  }
  std::fprintf(stderr, "error: unknown command '%s'\n\n", name.c_str());
  print_help(stderr);
  return static_cast<int>(tracemet::ExitCode::kUsage);
}
