// tracemet simulate: the virtual scanner writes a scan directory with its ground truth, or a
// calibration image set (--calib-preset / --calib-config) with its ground truth.
#include <cstdio>

#include "acquire/sim/calibration_views.h"
#include "acquire/sim/sim_config.h"
#include "acquire/sim/virtual_scanner.h"
#include "core/error.h"
#include "tools/cli_args.h"
#include "tools/commands.h"

namespace tracemet::cli {

namespace {

// A calibration image set: the set's config, and the sensor it names unless one is given.
int simulate_calibration_set(const ParsedArgs& a, std::uint64_t seed) {
  if (a.get("--calib-config") && a.get("--calib-preset"))
    throw UsageError("simulate: give --calib-config or --calib-preset, not both");
  if (a.get("--threads")) throw UsageError("simulate: --threads applies to scans only");
  sim::CalibrationSetConfig set;
  if (auto c = a.get("--calib-config")) set = sim::calibration_set_config_from_file(*c);
  if (auto p = a.get("--calib-preset")) set = sim::preset_calibration_set_config(*p);
  sim::SimConfig sensor;
  if (auto c = a.get("--config")) {
    sensor = sim::sim_config_from_file(*c);
  } else if (auto p = a.get("--preset")) {
    sensor = sim::preset_sim_config(*p);
  } else if (!set.sensor_preset.empty()) {
    sensor = sim::preset_sim_config(set.sensor_preset);
  } else {
    throw UsageError("simulate: the calibration set names no sensor_preset: give --preset or "
                     "--config");
  }
  if (a.flags.count("--print-config")) {
    std::fputs(dump_json(sim::to_json(set)).c_str(), stdout);
    return 0;
  }
  const std::string out = a.require("simulate", "--out");
  const sim::CalibrationSetSummary summary = sim::simulate_calibration_set(sensor, set, seed, out);
  std::printf("simulated a calibration set of '%s' (seed %llu): %d target, %d laser, %d motion "
              "images in %.1f s -> %s\n",
              sensor.sensor_name.c_str(), static_cast<unsigned long long>(seed),
              summary.target_images, summary.laser_images, summary.motion_images,
              summary.elapsed_s, out.c_str());
  for (const auto& w : summary.warnings) std::printf("warning: %s\n", w.c_str());
  return 0;
}

}  // namespace

int run_simulate(const std::vector<std::string>& args) {
  const ParsedArgs a = parse_args(
      "simulate", args,
      {"--config", "--out", "--seed", "--preset", "--threads", "--calib-preset", "--calib-config"},
      {"--print-config"});
  if (!a.positional.empty())
    throw UsageError("simulate: unexpected argument '" + a.positional[0] + "'");
  if (a.get("--config") && a.get("--preset"))
    throw UsageError("simulate: give --config or --preset, not both");
  std::uint64_t seed = 1;
  if (auto s = a.get("--seed")) seed = parse_unsigned("simulate", "--seed", *s);
  if (a.get("--calib-preset") || a.get("--calib-config")) return simulate_calibration_set(a, seed);
  sim::SimConfig config = sim::default_sim_config();
  if (auto c = a.get("--config")) config = sim::sim_config_from_file(*c);
  if (auto p = a.get("--preset")) config = sim::preset_sim_config(*p);
  if (a.flags.count("--print-config")) {
    std::fputs(dump_json(sim::to_json(config)).c_str(), stdout);
    return 0;
  }
  const std::string out = a.require("simulate", "--out");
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
