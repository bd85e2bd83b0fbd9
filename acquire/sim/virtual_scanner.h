// The virtual scanner: simulates a complete scan directory (lib/io/scan_dir.h) of an artefact
// seen by a sheet-of-light sensor, with its ground truth. The product's embedded default and
// the reference of every accuracy test.
//
// Output directory (written atomically through ScanWriter; nothing appears on failure):
//   frames/NNNNNN.png  ROI images (8-bit, or 16-bit PNG holding 12/16-bit values unshifted)
//   stage.csv          frame, position_mm (= ScanPlan reading), time_s
//   truth.json         {"schema": "tracemet.sim_truth/1",
//                       "calibration": {the calibration object of triangulate/sensor.h:
//                                       schema, id, camera, laser_plane, stage},
//                       "artefact": {"type", "id", "parameters", "cam_from_artefact" (at reading
//                                    0 = scan_from_artefact), type-specific truth (step master:
//                                    "levels", "jumps_mm", "edges" with the blind corners)},
//                       "seed": N, "config": to_json(config)}
//   scan.json          manifest with the SHA-256 of every file above
// Determinism: the same (config, seed) gives byte-identical files on every run and thread count
// (frame i uses Rng(frame_seed(seed, i))).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "acquire/sim/artefact.h"
#include "acquire/sim/sim_config.h"
#include "core/json_reader.h"

namespace tracemet::sim {

struct SimulateOptions {
  int threads = 0;            // frames rendered in parallel; 0 = all cores (TBB default)
  int frames_per_batch = 32;  // frames held in memory at once
};

struct SimSummary {
  bool completed = false;  // false until the directory has been committed
  std::string out_dir;
  std::uint64_t seed = 0;
  ScanPlan plan;
  std::string scan_id;  // SHA-256 of scan.json
  std::string calibration_id;
  std::int64_t saturated_pixels = 0;
  int frames_with_saturation = 0;
  int frames_without_stripe = 0;  // no lit pixel at all (e.g. the blind corner hides it)
  std::int64_t lit_pixels = 0;
  std::int64_t supersampled_pixels = 0;
  int frames_with_stripe_at_roi_border = 0;
  std::uint64_t bytes_written = 0;
  double elapsed_s = 0.0;  // wall time; reported, never written into the scan
  std::vector<std::string> warnings;
};
[[nodiscard]] Json to_json(const SimSummary& summary);

// Validates the config, builds the artefact, renders every frame and writes the scan directory
// `out_dir`. IoError if `out_dir` exists (checked before any work) or cannot be written;
// InputError for an invalid config; NumericalError for an ROI that cannot be back-projected.
[[nodiscard]] SimSummary simulate_scan(const SimConfig& config, std::uint64_t seed,
                                       const std::filesystem::path& out_dir,
                                       const SimulateOptions& options = {});

// The calibration object of the true sensor (triangulate/sensor.h format) with
// id = "sim-" + the first 16 hex digits of the SHA-256 of the object without "id".
[[nodiscard]] Json truth_calibration_json(const SimConfig& config);
// The whole truth.json document.
[[nodiscard]] Json sim_truth_json(const SimConfig& config, const Artefact& artefact,
                                  std::uint64_t seed);

}  // namespace tracemet::sim
