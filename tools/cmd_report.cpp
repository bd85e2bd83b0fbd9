// tracemet report: the per-scan report of evaluation results (reports/report_model.h,
// reports/html_report.h, reports/pdf_render.h).
//   report RESULT.json... --out DIR [--part ID] [--operator NAME] [--station NAME]
//       [--notes TEXT] [--pdf auto|on|off]
// tracemet scan: reconstruct → evaluate → report in one run, into a new directory.
//   scan SCAN_DIR --calib CALIB.json [--artefact CERT.json] [--cad MESH[,MESH...]] --out DIR
//       [--mpe-um X] [--tolerance-mm T] [--temperature C --u-temperature K] [--extractor E]
//       [--mc-trials N] [--part ID] [--operator NAME] [--station NAME] [--notes TEXT]
//       [--pdf auto|on|off] [--threads N]
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <optional>

#include "core/error.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "core/utc_time.h"
#include "evaluate/artefact_certificate.h"
#include "reports/figures.h"
#include "reports/html_report.h"
#include "reports/pdf_render.h"
#include "reports/report_model.h"
#include "tools/cli_args.h"
#include "tools/commands.h"
#include "tools/report_output.h"

namespace tracemet::cli {

namespace fs = std::filesystem;

namespace {

enum class PdfMode { kAuto, kOn, kOff };

PdfMode parse_pdf_mode(const std::string& cmd, const std::optional<std::string>& v) {
  if (!v || *v == "auto") return PdfMode::kAuto;
  if (*v == "on") return PdfMode::kOn;
  if (*v == "off") return PdfMode::kOff;
  throw UsageError(cmd + ": --pdf expects auto, on or off, got '" + *v + "'");
}

reports::ReportContext context_from(const ParsedArgs& a, const std::string& cmd,
                                    const std::vector<std::string>& args) {
  reports::ReportContext c;
  c.part_id = a.get("--part").value_or("");
  c.operator_name = a.get("--operator").value_or("");
  c.station = a.get("--station").value_or("");
  c.notes = a.get("--notes").value_or("");
  c.command_line = {"tracemet", cmd};
  c.command_line.insert(c.command_line.end(), args.begin(), args.end());
  c.report_time_utc = utc_now_iso8601();
  return c;
}

// The Chromium to print the PDF with, "" for none; an error for --pdf on without one (checked
// before any work, so that nothing is written).
std::string pdf_browser(const std::string& cmd, PdfMode pdf) {
  if (pdf == PdfMode::kOff) return "";
  const std::string chromium = reports::find_chromium();
  if (chromium.empty() && pdf == PdfMode::kOn)
    throw IoError(cmd + ": --pdf on, but no Chromium was found (install the package 'chromium' "
                        "or set TRACEMET_CHROMIUM)");
  if (chromium.empty())
    std::fprintf(stderr, "note: no PDF: Chromium is not installed (package 'chromium', or set "
                         "TRACEMET_CHROMIUM)\n");
  return chromium;
}

std::string absolute(const std::string& p) { return fs::absolute(p).lexically_normal().string(); }

}  // namespace

int write_report(const std::vector<std::string>& results, const reports::ReportContext& context,
                 const fs::path& dir, const std::string& chromium, const fs::path& shown_dir) {
  const Json report = reports::build_report(results, context);
  std::string html;
  try {
    html = reports::render_html(report, reports::make_figures(report));
  } catch (const nlohmann::json::exception& e) {
    // build_report checks what the renderer reads; this is the net under that check.
    throw InputError("report: a result has a malformed member (" + std::string(e.what()) + ")");
  }
  const fs::path json_path = dir / "report.json", html_path = dir / "report.html",
                 pdf_path = dir / "report.pdf";
  std::vector<std::pair<std::string, std::string>> files = {
      {json_path.string(), dump_json(report)}, {html_path.string(), html}};
  if (!chromium.empty()) {
    const std::string tag = ".tmp-pdf-" + std::to_string(::getpid());
    const fs::path tmp_html = dir / ("report" + tag + ".html"), tmp_pdf = dir / ("report" + tag + ".pdf");
    write_file_atomic(tmp_html.string(), html);
    try {
      reports::render_pdf(tmp_html.string(), tmp_pdf.string(), {chromium});
    } catch (...) {
      std::error_code ec;
      fs::remove(tmp_html, ec);
      throw;
    }
    files.push_back({pdf_path.string(), read_file(tmp_pdf.string())});
    std::error_code ec;
    fs::remove(tmp_html, ec);
    fs::remove(tmp_pdf, ec);
  }
  write_files_atomic(files);
  if (chromium.empty()) {
    std::error_code ec;
    fs::remove(pdf_path, ec);
  }
  std::printf("report: %s\n        %s\n", (shown_dir / "report.json").string().c_str(),
              (shown_dir / "report.html").string().c_str());
  if (!chromium.empty()) std::printf("        %s\n", (shown_dir / "report.pdf").string().c_str());
  const std::string verdict = reports::overall_verdict(report);
  std::printf("overall verdict: %s\n", verdict.c_str());
  return verdict == "pass" || verdict == "not_evaluated" ? 0 : 1;
}

WorkingDirectory::WorkingDirectory(const fs::path& dir) : previous_(fs::current_path()) {
  fs::current_path(dir);
}

WorkingDirectory::~WorkingDirectory() {
  std::error_code ec;
  fs::current_path(previous_, ec);
}

int run_report(const std::vector<std::string>& args) {
  const std::string cmd = "report";
  const ParsedArgs a = parse_args(cmd, args,
                                  {"--out", "--part", "--operator", "--station", "--notes", "--pdf"});
  if (a.positional.empty()) throw UsageError(cmd + ": expected one or more RESULT.json files");
  const fs::path dir = a.require(cmd, "--out");
  const PdfMode pdf = parse_pdf_mode(cmd, a.get("--pdf"));
  for (const auto& r : a.positional)
    for (const char* name : {"report.json", "report.html", "report.pdf"})
      check_output_path(cmd, (dir / name).string(), {r});
  const std::string chromium = pdf_browser(cmd, pdf);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw IoError(cmd + ": cannot create " + dir.string() + ": " + ec.message());
  return write_report(a.positional, context_from(a, cmd, args), dir, chromium, dir);
}

int run_scan(const std::vector<std::string>& args) {
  const std::string cmd = "scan";
  const ParsedArgs a = parse_args(
      cmd, args,
      {"--calib", "--artefact", "--cad", "--out", "--mpe-um", "--tolerance-mm", "--temperature",
       "--u-temperature", "--extractor", "--mc-trials", "--part", "--operator", "--station",
       "--notes", "--pdf", "--threads"});
  if (a.positional.size() != 1)
    throw UsageError(cmd + ": expected one SCAN_DIR argument, got " +
                     std::to_string(a.positional.size()));
  const std::string scan_dir = absolute(a.positional[0]);
  const std::string calib = absolute(a.require(cmd, "--calib"));
  const std::string out = a.require(cmd, "--out");
  const std::optional<std::string> cert = a.get("--artefact");
  const std::optional<std::string> cad = a.get("--cad");
  const PdfMode pdf = parse_pdf_mode(cmd, a.get("--pdf"));
  if (!cert && !cad)
    throw UsageError(cmd + ": nothing to evaluate: give --artefact CERT.json and/or --cad MESH");
  if (a.get("--mpe-um") && !cert) throw UsageError(cmd + ": --mpe-um needs --artefact");
  if (a.get("--tolerance-mm") && !cad) throw UsageError(cmd + ": --tolerance-mm needs --cad");
  if (a.get("--temperature").has_value() != a.get("--u-temperature").has_value())
    throw UsageError(cmd + ": --temperature and --u-temperature go together");
  check_output_path(cmd, out, {calib}, {scan_dir});
  std::optional<ArtefactCertificate> certificate;
  if (cert) certificate = read_artefact_certificate(*cert);  // errors before anything runs
  const bool steps = certificate && certificate->is_step_artefact();
  const bool flat = certificate && certificate->type == ArtefactType::kOpticalFlat;
  if ((a.get("--mpe-um") || a.get("--temperature")) && !steps)
    throw UsageError(cmd + ": --mpe-um and --temperature apply to a step artefact's evaluation");
  if (a.get("--mc-trials") && !flat)
    throw UsageError(cmd + ": --mc-trials applies to an optical flat's evaluation");
  const std::string chromium = pdf_browser(cmd, pdf);
  std::string cad_abs;
  if (cad) {
    for (const std::string& part : split_commas(*cad))
      cad_abs += (cad_abs.empty() ? "" : ",") + absolute(part);
  }

  // Everything is made in a staging directory that becomes `out` only when the report is
  // written: a failure at any step leaves nothing behind.
  StagedDirectory staged{fs::path(out)};
  reports::ReportContext context = context_from(a, cmd, args);
  std::vector<std::string> results;
  int worst_step_code = 0;
  {
    const WorkingDirectory in_staging(staged.path());
    // Runs one subcommand in-process; `command` is its name on the tracemet command line.
    auto step = [&](const std::string& command, const std::vector<std::string>& step_args,
                    int (*run)(const std::vector<std::string>&)) {
      Json arguments = Json::array({"tracemet"});
      std::string shown = "tracemet";
      for (const auto& s : step_args) {
        arguments.push_back(s);
        shown += " " + s;
      }
      std::printf("== %s\n", shown.c_str());
      std::fflush(stdout);
      const std::vector<std::string> rest(step_args.begin() + 1, step_args.end());
      const int code = run(rest);
      context.pipeline.push_back({{"step", command}, {"arguments", arguments}, {"exit_code", code}});
      worst_step_code = std::max(worst_step_code, code);
    };
    std::vector<std::string> rec = {"reconstruct", scan_dir, "--calib", calib, "--out", "cloud.ply"};
    if (auto e = a.get("--extractor")) rec.insert(rec.end(), {"--extractor", *e});
    if (auto t = a.get("--threads")) rec.insert(rec.end(), {"--threads", *t});
    step("reconstruct", rec, run_reconstruct);
    if (certificate) {
      if (certificate->is_step_artefact()) {
        std::vector<std::string> ev = {"evaluate", "step", "cloud.ply", "--artefact",
                                       absolute(*cert), "--calib", calib, "--out", "steps.json"};
        if (auto m = a.get("--mpe-um")) ev.insert(ev.end(), {"--mpe-um", *m});
        if (auto t = a.get("--temperature"))
          ev.insert(ev.end(), {"--temperature", *t, "--u-temperature", *a.get("--u-temperature")});
        step("evaluate step", ev, run_evaluate);
        results.push_back("steps.json");
      } else if (certificate->type == ArtefactType::kOpticalFlat) {
        std::vector<std::string> ev = {"evaluate", "flatness", "cloud.ply", "--out", "flatness.json"};
        if (auto n = a.get("--mc-trials")) ev.insert(ev.end(), {"--mc-trials", *n});
        step("evaluate flatness", ev, run_evaluate);
        results.push_back("flatness.json");
      } else {
        throw InputError(*cert + ": type '" + to_string(certificate->type) +
                         "': tracemet scan evaluates step artefacts and optical flats (spheres "
                         "and ball bars: not yet)");
      }
    }
    if (cad) {
      std::vector<std::string> al = {"align", "cloud.ply", "--cad", cad_abs, "--out",
                                     "alignment.json", "--deviation-map", "deviation_map.png"};
      if (auto t = a.get("--tolerance-mm")) al.insert(al.end(), {"--tolerance-mm", *t});
      if (auto t = a.get("--threads")) al.insert(al.end(), {"--threads", *t});
      step("align", al, run_align);
      results.push_back("alignment.json");
    }
    std::printf("== report\n");
    const int code = write_report(results, context, fs::path("."), chromium, fs::path(out));
    worst_step_code = std::max(worst_step_code, code);
  }
  staged.commit();
  std::printf("outputs in %s\n", out.c_str());
  return worst_step_code;
}

}  // namespace tracemet::cli
