// tracemet calibrate: a calibration image set -> a camera calibration file (camera), a laser-
// plane or stage-direction calibration file (laser, motion: the camera is calibrated from the
// set's target views first, their poses are needed), or the sensor calibration file usable as
// `reconstruct --calib` (all).
#include <cstdio>
#include <string>

#include "calib/calibrate_set.h"
#include "calib/target.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "io/calibration_set.h"
#include "tools/cli_args.h"
#include "tools/commands.h"

namespace tracemet::cli {

namespace {

void print_camera_summary(const SetCameraCalibration& c) {
  const CameraCalibrationResult& r = c.result;
  std::printf("camera (%s): %d views, %d points, rms %.4f px, sigma %.4f px\n",
              to_string(c.model).c_str(), r.num_views(), r.num_points, r.rms_px, r.sigma_px);
  const auto& names = param_names(c.model);
  const Eigen::VectorXd sigma = r.camera_sigma();
  for (std::size_t i = 0; i < names.size(); ++i)
    std::printf("  %-13s %.9g +- %.3g\n", names[i].c_str(), r.camera.params[i],
                sigma[static_cast<Eigen::Index>(i)]);
  for (const std::string& w : r.summary.warnings) std::printf("warning: %s\n", w.c_str());
}

void print_laser_summary(const LaserPlaneResult& r) {
  const Eigen::Vector3d& n = r.plane_in_cam.normal;
  std::printf("laser plane: n = (%.6f, %.6f, %.6f), d = %.4f mm, u(n) = %.3g mrad, u(d) = %.3g "
              "mm; %d views, %d points, rms %.4f mm\n",
              n.x(), n.y(), n.z(), r.plane_in_cam.d, 1e3 * r.u_normal_rad(), r.u_d_mm(),
              r.summary.num_views, r.summary.num_points, r.summary.rms_mm);
  for (const std::string& w : r.summary.warnings) std::printf("warning: %s\n", w.c_str());
}

void print_stage_summary(const StageDirectionResult& r) {
  const Eigen::Vector3d& n = r.direction_in_cam;
  const Eigen::Vector3d s = r.direction_sigma();
  std::printf("stage direction: (%.6f, %.6f, %.6f) +- (%.2g, %.2g, %.2g), n_z from %s; %d series, "
              "%d captures, rms %.4f px\n",
              n.x(), n.y(), n.z(), s.x(), s.y(), s.z(), r.depth_source.c_str(), r.num_series(),
              r.num_captures, r.rms_px);
  for (const std::string& w : r.summary.warnings) std::printf("warning: %s\n", w.c_str());
}

}  // namespace

int run_calibrate(const std::vector<std::string>& args) {
  const ParsedArgs a =
      parse_args("calibrate", args, {"--images", "--target", "--out", "--model", "--stage-depth-sign"});
  if (a.positional.size() != 1)
    throw UsageError("calibrate: expected one of camera, laser, motion, all");
  const std::string what = a.positional[0];
  if (what != "camera" && what != "laser" && what != "motion" && what != "all")
    throw UsageError("calibrate: '" + what + "' is not camera, laser, motion or all");
  const std::string images = a.require("calibrate", "--images");
  const std::string target_path = a.require("calibrate", "--target");
  const std::string out = a.require("calibrate", "--out");
  check_output_path("calibrate", out, {target_path}, {images});

  SetCalibrationOptions options;
  if (auto m = a.get("--model")) options.model = camera_model_from_string(*m, "--model");
  if (auto s = a.get("--stage-depth-sign")) {
    if (*s != "+1" && *s != "1" && *s != "-1")
      throw UsageError("calibrate: --stage-depth-sign must be +1 (the part moves away from the "
                       "camera as the reading increases) or -1, got '" + *s + "'");
    options.stage.depth_sign = *s == "-1" ? -1 : 1;
  }
  const Target target = read_target_certificate(target_path);
  const CalibrationSet set = read_calibration_set(images);
  if (what == "camera") {
    const SetCameraCalibration camera = calibrate_camera_from_set(set, target, options);
    write_file_atomic(out, dump_json(camera.json));
    print_camera_summary(camera);
    std::printf("camera calibration %s -> %s\n", camera.json.at("id").get<std::string>().c_str(),
                out.c_str());
    return 0;
  }
  const SetSensorCalibration c = calibrate_sensor_from_set(set, target, options);
  print_camera_summary(c.camera);
  print_laser_summary(c.laser);
  print_stage_summary(c.stage);
  if (what == "laser") {
    write_file_atomic(out, dump_json(to_json(c.laser)));
  } else if (what == "motion") {
    write_file_atomic(out, dump_json(to_json(c.stage)));
  } else {
    write_file_atomic(out, dump_json(to_json(c.sensor)));
    std::printf("sensor calibration %s -> %s\n", c.sensor.id.c_str(), out.c_str());
    return 0;
  }
  std::printf("%s calibration -> %s\n", what.c_str(), out.c_str());
  return 0;
}

}  // namespace tracemet::cli
