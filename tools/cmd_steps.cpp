// tracemet steps: step heights of a step master from its reconstructed cloud.
#include <cmath>
#include <cstdio>
#include <algorithm>

#include "core/error.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "evaluate/step_height.h"
#include "io/ply.h"
#include "tools/cli_args.h"
#include "tools/commands.h"

namespace tracemet::cli {

namespace {

// True jump heights from a simulator truth.json: the step master's level heights sorted
// (the measurement sorts its levels by height too), consecutive differences.
std::vector<double> truth_jumps(const std::string& path) {
  const Json truth = read_json_file(path);
  if (schema_of(truth) != "tracemet.sim_truth/1")
    throw InputError(path + ": not a simulator truth file (schema tracemet.sim_truth/1)");
  const Json* art = truth.contains("artefact") ? &truth.at("artefact") : nullptr;
  if (!art || !art->is_object() || !art->contains("levels") || !art->at("levels").is_array())
    throw InputError(path + ": artefact.levels is missing (is the artefact a step master?)");
  std::vector<double> heights;
  for (const auto& level : art->at("levels")) {
    if (!level.is_object() || !level.contains("height_mm") || !level.at("height_mm").is_number())
      throw InputError(path + ": artefact.levels: every level needs a numeric height_mm");
    heights.push_back(level.at("height_mm").get<double>());
  }
  std::sort(heights.begin(), heights.end());
  std::vector<double> jumps;
  for (std::size_t k = 0; k + 1 < heights.size(); ++k) jumps.push_back(heights[k + 1] - heights[k]);
  return jumps;
}

}  // namespace

int run_steps(const std::vector<std::string>& args) {
  const ParsedArgs a = parse_args("steps", args, {"--truth", "--out", "--edge-margin-mm"});
  if (a.positional.size() != 1) throw UsageError("steps: expected one CLOUD.ply argument");
  const PointCloud cloud = read_ply(a.positional[0]);
  StepHeightOptions options;
  if (auto m = a.get("--edge-margin-mm"))
    options.edge_margin_mm = parse_number("steps", "--edge-margin-mm", *m, 0.0, 1e3);
  if (auto out = a.get("--out")) {
    std::vector<std::string> inputs = {a.positional[0]};
    if (auto t = a.get("--truth")) inputs.push_back(*t);
    check_output_path("steps", *out, inputs);
  }
  const StepHeightSummary summary = measure_step_heights(cloud.xyz, options);
  Json result = {{"schema", "tracemet.step_heights/1"},
                 {"cloud", a.positional[0]},
                 {"software", std::string("tracemet ") + TRACEMET_VERSION},
                 {"result", to_json(summary)}};
  std::vector<double> truth;
  if (auto t = a.get("--truth")) {
    truth = truth_jumps(*t);
    if (truth.size() != summary.jumps.size())
      throw NumericalError("steps: found " + std::to_string(summary.jumps.size()) +
                           " steps but the truth has " + std::to_string(truth.size()));
  }
  std::printf("%-6s %14s %12s", "step", "height_um", "u_stat_um");
  if (!truth.empty()) std::printf(" %12s %12s", "truth_um", "error_um");
  std::printf("\n");
  Json deviations = Json::array();
  double worst = 0;
  for (std::size_t k = 0; k < summary.jumps.size(); ++k) {
    const auto& j = summary.jumps[k];
    std::printf("%-6zu %14.3f %12.3f", k + 1, j.height_mm * 1e3, j.u_statistical_mm * 1e3);
    if (!truth.empty()) {
      const double err = j.height_mm - truth[k];
      worst = std::max(worst, std::abs(err));
      std::printf(" %12.3f %12.3f", truth[k] * 1e3, err * 1e3);
      deviations.push_back({{"truth_mm", truth[k]}, {"error_mm", err}});
    }
    std::printf("\n");
  }
  if (!truth.empty()) {
    std::printf("largest |error|: %.3f um\n", worst * 1e3);
    result["truth"] = {{"file", *a.get("--truth")}, {"deviations", deviations},
                       {"max_abs_error_mm", worst}};
  }
  if (auto out = a.get("--out")) write_file_atomic(*out, dump_json(result));
  return 0;
}

}  // namespace tracemet::cli
