#include "acquire/sim/virtual_scanner.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "acquire/sim/artefact_step_master.h"
#include "acquire/sim/renderer.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/sha256.h"
#include "io/scan_dir.h"
#include "triangulate/sensor.h"

namespace tracemet::sim {
namespace {

// Blind corners of a step master (seed 000 eq 1, D = H·tan α, computed from the actual view
// and laser directions): the strip of the lower level next to each wall that the camera
// cannot see or the laser cannot reach, so a scan has no data there.
Json step_master_edges(const SimConfig& config, const StepMaster& master) {
  const Eigen::Matrix3d r_t = config.cam_from_artefact.linear().transpose();
  const Roi& roi = config.roi;
  const Eigen::Vector2d centre(roi.x + 0.5 * (roi.width - 1), roi.y + 0.5 * (roi.height - 1));
  const auto ray = back_project(config.camera, centre);
  const Eigen::Vector3d view = r_t * (ray ? ray->direction : Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d light = r_t * config.laser.direction;
  const auto& levels = master.levels();
  Json edges = Json::array();
  // Width of the hidden strip for a wall of height h whose lower level lies on side `sign`
  // (-1: lower level at x < X) seen along direction `dir` (travelling down, dir.z < 0).
  auto hidden = [](double h, double sign, const Eigen::Vector3d& dir) {
    if (!(dir.z() < 0.0)) return 0.0;
    const double dx_up = h * dir.x() / dir.z();  // x change when tracing the ray up by h
    return (sign < 0 && dx_up > 0) || (sign > 0 && dx_up < 0) ? std::abs(dx_up) : 0.0;
  };
  for (std::size_t i = 0; i + 1 < levels.size(); ++i) {
    const double x = levels[i].x_max_mm;
    const double jump = levels[i + 1].height_mm - levels[i].height_mm;
    const double h = std::abs(jump);
    const double sign = jump > 0 ? -1.0 : 1.0;  // side of the lower level
    const double cam_w = hidden(h, sign, view);
    const double laser_w = hidden(h, sign, light);
    const double w = std::max(cam_w, laser_w);
    const double a = sign < 0 ? x - w : x;
    const double b = sign < 0 ? x : x + w;
    edges.push_back({{"x_mm", x},
                     {"jump_mm", jump},
                     {"camera_hidden_width_mm", cam_w},
                     {"laser_shadow_width_mm", laser_w},
                     {"no_data_x_range_mm", Json::array({a, b})},
                     {"lower_level", static_cast<int>(sign < 0 ? i : i + 1)}});
  }
  return edges;
}

}  // namespace

Json truth_calibration_json(const SimConfig& config) {
  SheetOfLightSensor sensor;
  sensor.camera = config.camera;
  sensor.laser_plane_in_cam = config.laser.plane;
  sensor.stage_direction_in_cam = config.stage.direction;
  // The id is a hash of the content, so equal sensors share an id.
  Json without_id = to_json(sensor);
  without_id.erase("id");
  sensor.id = "sim-" + sha256_hex(dump_json(without_id)).substr(0, 16);
  return to_json(sensor);
}

Json sim_truth_json(const SimConfig& config, const Artefact& artefact, std::uint64_t seed) {
  Json art = artefact.truth_json();
  art["type"] = to_string(config.artefact.type);
  art["id"] = config.artefact.id;
  art["parameters"] = to_json(config.artefact);
  art["cam_from_artefact"] = to_json(config.cam_from_artefact);
  art["frame"] =
      "artefact frame: origin on the base surface, z = outward normal, x = scan direction; "
      "cam_from_artefact is the pose at stage reading 0, i.e. scan_from_artefact";
  if (const auto* master = dynamic_cast<const StepMaster*>(&artefact))
    art["edges"] = step_master_edges(config, *master);
  return {{"schema", "tracemet.sim_truth/1"},
          {"calibration", truth_calibration_json(config)},
          {"artefact", art},
          {"seed", seed},
          {"config", to_json(config)}};
}

Json to_json(const SimSummary& s) {
  return {
      {"completed", s.completed},
      {"out_dir", s.out_dir},
      {"seed", s.seed},
      {"plan",
       {{"start_mm", s.plan.start_mm}, {"pitch_mm", s.plan.pitch_mm}, {"frames", s.plan.frames}}},
      {"scan_id", s.scan_id},
      {"calibration_id", s.calibration_id},
      {"saturated_pixels", s.saturated_pixels},
      {"frames_with_saturation", s.frames_with_saturation},
      {"frames_without_stripe", s.frames_without_stripe},
      {"lit_pixels", s.lit_pixels},
      {"supersampled_pixels", s.supersampled_pixels},
      {"frames_with_stripe_at_roi_border", s.frames_with_stripe_at_roi_border},
      {"bytes_written", s.bytes_written},
      {"elapsed_s", s.elapsed_s},
      {"warnings", s.warnings}};
}

SimSummary simulate_scan(const SimConfig& config, std::uint64_t seed,
                         const std::filesystem::path& out_dir, const SimulateOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  config.validate();
  std::error_code ec;
  if (std::filesystem::exists(out_dir, ec))
    throw IoError(out_dir.string() +
                  ": already exists; the virtual scanner never overwrites a scan, choose another "
                  "path or remove it");
  require(options.threads >= 0, "simulate options: threads", "must be >= 0");
  require(options.frames_per_batch >= 1, "simulate options: frames_per_batch", "must be >= 1");

  const std::unique_ptr<Artefact> artefact = make_artefact(config.artefact);
  SimSummary summary;
  summary.out_dir = out_dir.string();
  summary.seed = seed;
  summary.plan = plan_scan(config, *artefact);
  Json truth = sim_truth_json(config, *artefact, seed);
  // The part's true stage positions: the planned (logged) readings plus the reading error.
  const int n = summary.plan.frames;
  std::vector<double> true_position_mm(n);
  for (int i = 0; i < n; ++i) true_position_mm[i] = summary.plan.position_mm(i);
  if (config.stage.position_noise_mm > 0) {
    Rng stage_rng(stage_noise_seed(seed));
    for (int i = 0; i < n; ++i)
      true_position_mm[i] += config.stage.position_noise_mm * stage_rng.normal();
    truth["stage"] = {{"true_positions_mm", true_position_mm},
                      {"note", "stage.csv logs the planned readings; frame i was rendered at "
                               "true_positions_mm[i]"}};
  }
  summary.calibration_id = truth["calibration"]["id"].get<std::string>();

  const PhotometryConfig& p = config.photometry;
  ScanManifest manifest;
  manifest.created_by = std::string("tracemet ") + TRACEMET_VERSION + " simulate";
  manifest.sensor_name = config.sensor_name;
  manifest.bit_depth = config.bit_depth;
  manifest.roi = config.roi;
  manifest.noise.read_noise_dn = signal_independent_noise_dn(p);
  manifest.noise.dn_per_electron = (p.noise && p.shot_noise) ? p.dn_per_electron : 0.0;
  manifest.frame_count = summary.plan.frames;
  manifest.calibration_id = summary.calibration_id;
  manifest.artefact_id = config.artefact.id;
  manifest.operator_name = "virtual scanner";
  manifest.environment = config.environment;

  const FrameRenderer renderer(config, *artefact);
  ScanWriter writer(out_dir, manifest);
  std::vector<StageSample> stage;
  stage.reserve(summary.plan.frames);

  tbb::task_arena arena(options.threads > 0 ? options.threads : tbb::task_arena::automatic);
  for (int begin = 0; begin < n; begin += options.frames_per_batch) {
    const int end = std::min(n, begin + options.frames_per_batch);
    std::vector<RenderedFrame> batch(end - begin);
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<int>(begin, end), [&](const tbb::blocked_range<int>& r) {
        for (int i = r.begin(); i != r.end(); ++i) {
          Rng rng(frame_seed(seed, i));
          batch[i - begin] = renderer.render(true_position_mm[i], rng);
        }
      });
    });
    for (int i = begin; i < end; ++i) {
      const RenderedFrame& f = batch[i - begin];
      writer.add_frame(f.image);
      stage.push_back({i, summary.plan.position_mm(i), i * config.stage.frame_interval_s});
      summary.saturated_pixels += f.saturated_pixels;
      summary.frames_with_saturation += f.saturated_pixels > 0 ? 1 : 0;
      summary.frames_without_stripe += f.lit_pixels == 0 ? 1 : 0;
      summary.lit_pixels += f.lit_pixels;
      summary.supersampled_pixels += f.supersampled_pixels;
      summary.frames_with_stripe_at_roi_border += f.lit_border_pixels > 0 ? 1 : 0;
    }
  }
  writer.add_file("truth.json", dump_json(truth));
  writer.commit(stage);

  summary.scan_id = sha256_file_hex((out_dir / "scan.json").string());
  for (const auto& entry : std::filesystem::recursive_directory_iterator(out_dir)) {
    if (entry.is_regular_file()) summary.bytes_written += entry.file_size();
  }
  if (summary.saturated_pixels > 0)
    summary.warnings.push_back(std::to_string(summary.saturated_pixels) + " saturated pixels in " +
                               std::to_string(summary.frames_with_saturation) +
                               " frames: lower photometry.peak_electrons");
  if (summary.frames_with_stripe_at_roi_border > 0)
    summary.warnings.push_back("the stripe reaches the first or last ROI row in " +
                               std::to_string(summary.frames_with_stripe_at_roi_border) +
                               " frames: move or enlarge the ROI");
  if (summary.frames_without_stripe == n)
    summary.warnings.push_back(
        "no frame shows the laser stripe: check the artefact pose, the "
        "laser plane and the ROI");
  summary.completed = true;
  summary.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

}  // namespace tracemet::sim
