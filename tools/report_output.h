// Shared by `tracemet report`, `tracemet scan` and `tracemet verify` (tools/cmd_report.cpp):
// writing the per-scan report files and running pipeline steps inside an output directory.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "reports/report_model.h"

namespace tracemet::cli {

// Writes report.json, report.html and (with `chromium`) report.pdf into `dir`: all of them or
// none (the PDF is printed from a temporary copy of the HTML first). A report.pdf left from an
// earlier report is removed when none is written, so the three never disagree. `shown_dir` is
// where the files will be for the user (tracemet scan writes into its staging directory).
// Returns the exit code of the verdict: 0 for pass / not evaluated, 1 otherwise.
int write_report(const std::vector<std::string>& results, const reports::ReportContext& context,
                 const std::filesystem::path& dir, const std::string& chromium,
                 const std::filesystem::path& shown_dir);

// Runs with the working directory set to `dir` and restores it (the one-shot commands write
// their intermediate files under names relative to their output directory, so that the
// results and the report do not depend on where that directory is).
class WorkingDirectory {
 public:
  explicit WorkingDirectory(const std::filesystem::path& dir);
  ~WorkingDirectory();
  WorkingDirectory(const WorkingDirectory&) = delete;
  WorkingDirectory& operator=(const WorkingDirectory&) = delete;

 private:
  std::filesystem::path previous_;
};

}  // namespace tracemet::cli
