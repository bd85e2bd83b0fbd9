// tracemet reconstruct: scan directory + calibration -> PLY cloud + JSON summary.
#include <cstdio>
#include <filesystem>

#include "core/error.h"
#include "core/file_util.h"
#include "core/sha256.h"
#include "core/json_reader.h"
#include "io/ply.h"
#include "io/scan_dir.h"
#include "tools/cli_args.h"
#include "tools/commands.h"
#include "triangulate/reconstruct.h"

namespace tracemet::cli {

namespace fs = std::filesystem;

int run_reconstruct(const std::vector<std::string>& args) {
  const ParsedArgs a =
      parse_args("reconstruct", args,
                 {"--calib", "--out", "--extractor", "--summary", "--threads", "--stage-u-mm"},
                 {"--no-covariance", "--total-covariance"});
  if (a.positional.size() != 1)
    throw UsageError("reconstruct: expected one SCAN_DIR argument, got " +
                     std::to_string(a.positional.size()));
  const fs::path scan_dir = a.positional[0];
  const std::string calib_path = a.require("reconstruct", "--calib");
  const fs::path out = a.require("reconstruct", "--out");
  fs::path summary_path = out;
  summary_path.replace_extension(".json");
  if (auto s = a.get("--summary")) summary_path = *s;
  if (out.extension() != ".ply") throw UsageError("reconstruct: --out must name a .ply file");
  if (summary_path == out) throw UsageError("reconstruct: --summary must differ from --out");
  // Raw data is never modified and inputs are never overwritten.
  for (const fs::path& o : {out, summary_path})
    check_output_path("reconstruct", o.string(), {calib_path}, {scan_dir.string()});

  ReconstructOptions options;
  if (auto e = a.get("--extractor")) options.stripe.method = stripe_method_from_string(*e);
  if (auto t = a.get("--threads"))
    options.max_threads = static_cast<int>(parse_unsigned("reconstruct", "--threads", *t));
  // Per-point covariance (PLY cxx..czz): on unless --no-covariance; u_d from --stage-u-mm.
  options.point_covariance = a.flags.count("--no-covariance") == 0;
  options.total_covariance = a.flags.count("--total-covariance") > 0;
  if (options.total_covariance && !options.point_covariance)
    throw UsageError("reconstruct: --total-covariance and --no-covariance exclude each other");
  if (auto u = a.get("--stage-u-mm"))
    options.stage_position_u_mm = parse_number("reconstruct", "--stage-u-mm", *u, 0.0, 1.0);

  const SheetOfLightSensor sensor = read_sensor_calibration(calib_path);
  const ScanDirectory scan(scan_dir);
  ReconstructSummary summary;
  const PointCloud cloud = reconstruct_scan(scan, sensor, options, &summary);
  if (cloud.size() == 0)
    throw NumericalError("reconstruct: no stripe point was found in any of the " +
                         std::to_string(summary.frames) + " frames of " + scan_dir.string());

  Json summary_json = to_json(summary);
  summary_json["software"] = std::string("tracemet ") + TRACEMET_VERSION;
  summary_json["scan_dir"] = scan_dir.string();
  summary_json["calibration_file"] = calib_path;
  summary_json["cloud"] = out.string();
  summary_json["options"] = {{"stripe", to_json(options.stripe)},
                             {"noise_from_manifest", options.noise_from_manifest},
                             {"min_ray_plane_cos", options.triangulation.min_ray_plane_cos},
                             {"point_covariance", options.point_covariance},
                             {"total_covariance", options.total_covariance},
                             {"stage_position_u_mm", options.stage_position_u_mm}};
  const std::string ply =
      encode_ply(cloud, {"tracemet " + std::string(TRACEMET_VERSION) + " reconstruct",
                         "scan_id " + summary.scan_id, "calibration_id " + sensor.id,
                         "frame scan (camera frame at stage reading 0), units mm"});
  // The summary names its cloud by hash, so that a report can tell it belongs to that cloud.
  summary_json["cloud_sha256"] = sha256_hex(ply);
  // Both outputs are written completely before either is renamed into place.
  write_files_atomic({{summary_path.string(), dump_json(summary_json)}, {out.string(), ply}});
  std::printf("reconstructed %lld points from %d frames (%d without stripe) -> %s\n",
              summary.points, summary.frames, summary.frames_without_stripe, out.c_str());
  return 0;
}

}  // namespace tracemet::cli
