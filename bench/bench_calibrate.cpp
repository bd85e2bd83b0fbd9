// A 20-view sensor calibration end to end, on one core, against cv::calibrateCamera run in the
// same process on the same detections (the baseline: what a plain OpenCV calibration costs).
// The set is rendered once by the virtual scanner (preset calib_pinhole with 20 target views,
// their 20 laser images and 2 stage series of 3 captures) into a scratch directory before the
// timed loops:
//   BM_OpenCvCalibrateCamera  cv::calibrateCamera (5 distortion terms) on the detected corners
//   BM_DetectTargets          reading + detecting the 20 target images (calib/detect.h)
//   BM_CalibrateCamera        calibrate_camera_from_set: detection + OpenCV initial estimate +
//                             Ceres refinement + covariance
//   BM_CalibrateAll           calibrate_sensor_from_set: camera + laser plane (stripe extraction
//                             of the 20 laser images) + stage direction, with covariances
// Results and the machine: bench/README.md.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "acquire/sim/calibration_views.h"
#include "acquire/sim/sim_config.h"
#include "calib/calibrate_set.h"
#include "calib/target.h"
#include "io/calibration_set.h"

namespace {

namespace fs = std::filesystem;
using namespace tracemet;

constexpr int kViews = 20;

struct Fixture {
  CalibrationSet set;
  Target target;
  std::vector<TargetDetection> detections;
};

const Fixture& fixture() {
  static const Fixture f = [] {
    sim::CalibrationSetConfig config = sim::preset_calibration_set_config("calib_pinhole");
    config.view_count = kViews;
    const sim::SimConfig sensor = sim::preset_sim_config(config.sensor_preset);
    const fs::path dir = fs::temp_directory_path() / "tracemet_bench_calibrate_set";
    fs::remove_all(dir);
    (void)sim::simulate_calibration_set(sensor, config, 20261215, dir);
    Fixture out;
    out.set = read_calibration_set(dir.string());
    out.target = config.target;
    for (const CalibrationImage* img : out.set.of_kind("target"))
      out.detections.push_back(detect_in_set(out.set, *img, out.target));
    return out;
  }();
  return f;
}

void BM_OpenCvCalibrateCamera(benchmark::State& state) {
  const Fixture& f = fixture();
  const std::vector<Eigen::Vector3d> object = object_points(f.target);
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> img;
  for (const TargetDetection& d : f.detections) {
    obj.emplace_back();
    img.emplace_back();
    for (std::size_t k = 0; k < object.size(); ++k) {
      obj.back().emplace_back(object[k].x(), object[k].y(), object[k].z());
      img.back().emplace_back(d.image_points_px[k].x(), d.image_points_px[k].y());
    }
  }
  const cv::Size size(f.detections[0].image_width, f.detections[0].image_height);
  for (auto _ : state) {
    cv::Mat K, dist;
    std::vector<cv::Mat> rvecs, tvecs;
    const double rms = cv::calibrateCamera(obj, img, size, K, dist, rvecs, tvecs);
    benchmark::DoNotOptimize(rms);
    state.counters["rms_px"] = rms;
  }
}

void BM_DetectTargets(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) {
    int found = 0;
    for (const CalibrationImage* img : f.set.of_kind("target"))
      found += detect_in_set(f.set, *img, f.target).found;
    state.counters["found"] = found;
  }
}

void BM_CalibrateCamera(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) {
    const SetCameraCalibration c = calibrate_camera_from_set(f.set, f.target, {});
    state.counters["rms_px"] = c.result.rms_px;
    state.counters["views"] = c.result.num_views();
  }
}

void BM_CalibrateAll(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) {
    const SetSensorCalibration c = calibrate_sensor_from_set(f.set, f.target, {});
    state.counters["laser_points"] = c.laser.summary.num_points;
    state.counters["stage_captures"] = c.stage.num_captures;
  }
}

BENCHMARK(BM_OpenCvCalibrateCamera)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_DetectTargets)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_CalibrateCamera)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_CalibrateAll)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace

BENCHMARK_MAIN();
