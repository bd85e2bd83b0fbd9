// tracemet simulate: the virtual scanner writes a scan directory with its ground truth.
#include <cstdio>

#include "acquire/sim/sim_config.h"
#include "acquire/sim/virtual_scanner.h"
#include "core/error.h"
#include "tools/cli_args.h"
#include "tools/commands.h"

namespace tracemet::cli {

int run_simulate(const std::vector<std::string>& args) {
  const ParsedArgs a = parse_args("simulate", args, {"--config", "--out", "--seed", "--preset", "--threads"},
                                  {"--print-config"});
  if (!a.positional.empty())
    throw UsageError("simulate: unexpected argument '" + a.positional[0] + "'");
  if (a.get("--config") && a.get("--preset"))
    throw UsageError("simulate: give --config or --preset, not both");
  sim::SimConfig config = sim::default_sim_config();
  if (auto c = a.get("--config")) config = sim::sim_config_from_file(*c);
  if (auto p = a.get("--preset")) config = sim::preset_sim_config(*p);
  if (a.flags.count("--print-config")) {
    std::fputs(dump_json(sim::to_json(config)).c_str(), stdout);
    return 0;
  }
  const std::string out = a.require("simulate", "--out");
  std::uint64_t seed = 1;
  if (auto s = a.get("--seed")) seed = parse_unsigned("simulate", "--seed", *s);
  sim::SimulateOptions options;
  if (auto t = a.get("--threads"))
    options.threads = static_cast<int>(parse_unsigned("simulate", "--threads", *t));
  const sim::SimSummary summary = sim::simulate_scan(config, seed, out, options);
  std::printf("simulated %d frames of '%s' (seed %llu) in %.1f s -> %s\n", summary.plan.frames,
              config.artefact.id.c_str(), static_cast<unsigned long long>(seed), summary.elapsed_s,
              out.c_str());
  for (const auto& w : summary.warnings) std::printf("warning: %s\n", w.c_str());
  return 0;
}

}  // namespace tracemet::cli
