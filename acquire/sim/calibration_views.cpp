#include "acquire/sim/calibration_views.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <set>
#include <sstream>

#include "acquire/sim/calib_field.h"
#include "acquire/sim/virtual_scanner.h"
#include "calib/pose.h"
#include "camera/camera.h"
#include "core/error.h"
#include "core/random.h"
#include "core/file_util.h"
#include "core/sha256.h"
#include "io/image_io.h"

namespace tracemet::sim {
namespace {

constexpr const char* kConfigSchema = "tracemet.calibration_set_config/1";
constexpr const char* kSetSchema = "tracemet.calibration_set/1";
constexpr const char* kTruthSchema = "tracemet.calibration_set_truth/1";
constexpr double kRotationTol = 1e-9;  // as sim_config.h

// Random streams of a set (image_seed's `stream`).
enum Stream : std::uint64_t {
  kViewPoses = 1,
  kMotionPoses = 2,
  kTargetNoise = 3,
  kLaserNoise = 4,
  kMotionNoise = 5
};

std::uint64_t image_seed(std::uint64_t seed, std::uint64_t stream, std::uint64_t index) {
  return splitmix64(splitmix64(splitmix64(seed) ^ (0xD1B54A32D192ED03ull * stream)) ^
                    (0x8CB92BA72F3D8DD7ull * (index + 1)));
}

std::string two_digits(int i) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%02d", i);
  return buf;
}

bool is_rigid(const Eigen::Isometry3d& t) {
  const Eigen::Matrix3d r = t.linear();
  return r.allFinite() && (r.transpose() * r - Eigen::Matrix3d::Identity()).norm() < kRotationTol &&
         r.determinant() > 0.0 && t.translation().allFinite();
}

Eigen::Isometry3d pose_from_json(const Json& json, const std::string& where) {
  JsonObjectReader r(json, where);
  const Json& rows = r.raw("rotation");
  const std::string rw = r.where("rotation");
  if (!rows.is_array() || rows.size() != 3)
    throw InputError(rw + ": expected 3 rows of 3 numbers (row-major rotation)");
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 3; ++i) {
    if (!rows[i].is_array() || rows[i].size() != 3)
      throw InputError(rw + "[" + std::to_string(i) + "]: expected a row of 3 numbers");
    for (int k = 0; k < 3; ++k) {
      if (!rows[i][k].is_number())
        throw InputError(rw + "[" + std::to_string(i) + "][" + std::to_string(k) +
                         "]: expected a number");
      t.linear()(i, k) = rows[i][k].get<double>();
    }
  }
  t.translation() = r.vector3("translation_mm");
  r.finish();
  return t;
}

std::vector<Eigen::Isometry3d> poses_from_json(const Json& json, const std::string& where) {
  if (!json.is_array() || json.empty())
    throw InputError(where + ": expected a non-empty array of poses");
  std::vector<Eigen::Isometry3d> out;
  for (std::size_t i = 0; i < json.size(); ++i)
    out.push_back(pose_from_json(json[i], where + "[" + std::to_string(i) + "]"));
  return out;
}

Json poses_to_json(const std::vector<Eigen::Isometry3d>& poses) {
  Json a = Json::array();
  for (const auto& p : poses) a.push_back(to_json(p));
  return a;
}

// Pose with its angle-axis form (calib/pose.h) next to the matrix.
Json truth_pose_json(const Eigen::Isometry3d& pose) {
  Json j = to_json(pose);
  j["angle_axis"] = to_json(Eigen::Vector3d(rotation_to_angle_axis(pose.linear())));
  return j;
}

Json points_json(const std::vector<Eigen::Vector2d>& points) {
  Json a = Json::array();
  for (const auto& p : points) a.push_back({p.x(), p.y()});
  return a;
}

// The line where the laser sheet meets the plate: direction n_l × n_t, point nearest `near`.
std::pair<Eigen::Vector3d, Eigen::Vector3d> laser_line(const SimConfig& sensor,
                                                       const Eigen::Isometry3d& cam_from_target,
                                                       const Eigen::Vector3d& near) {
  const Eigen::Vector3d n_l = sensor.laser.plane.normal;
  const Eigen::Vector3d n_t = cam_from_target.linear().col(2);
  Eigen::Matrix<double, 3, 2> n;
  n << n_l, n_t;
  const Eigen::Vector2d d(sensor.laser.plane.d, -n_t.dot(cam_from_target.translation()));
  const Eigen::Vector3d p = near - n * (n.transpose() * n).inverse() * (n.transpose() * near + d);
  return {p, n_l.cross(n_t).normalized()};
}

double tilt_of(const Eigen::Isometry3d& pose) {
  return std::acos(std::clamp(pose.linear()(2, 2), -1.0, 1.0));
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Config

void CalibrationSetConfig::validate(const std::string& where) const {
  target.validate(calib_field(where, "target"));
  render.validate(target, where);
  const bool full = roi.x == 0 && roi.y == 0 && roi.width == 0 && roi.height == 0;
  require(full || (roi.width > 0 && roi.height > 0 && roi.x >= 0 && roi.y >= 0),
          calib_field(where, "roi"),
          "width and height must be > 0 and x, y >= 0 (omit for the "
          "full sensor)");
  if (view_poses.empty()) {
    require(view_count >= 1 && view_count <= 1000, calib_field(where, "views.count"),
            "must be in 1..1000");
  }
  for (std::size_t i = 0; i < view_poses.size(); ++i)
    require(is_rigid(view_poses[i]), calib_field(where, "views.poses[" + std::to_string(i) + "]"),
            "must be a rigid transform (rotation orthonormal within 1e-9, determinant +1)");
  pose_generator.validate(calib_field(where, "pose_generator"));
  if (motion_poses.empty()) {
    require(motion_series >= 0 && motion_series <= 100, calib_field(where, "motion.series"),
            "must be in 0..100");
  }
  for (std::size_t i = 0; i < motion_poses.size(); ++i)
    require(is_rigid(motion_poses[i]),
            calib_field(where, "motion.poses[" + std::to_string(i) + "]"),
            "must be a rigid transform (rotation orthonormal within 1e-9, determinant +1)");
  const std::string readings = calib_field(where, "motion.readings_mm");
  require(motion_readings_mm.size() >= 2 && motion_readings_mm.size() <= 100, readings,
          "needs 2..100 stage readings");
  std::set<double> distinct;
  for (double r : motion_readings_mm) {
    require(std::isfinite(r) && std::abs(r) <= 1000.0, readings, "must be finite, |r| <= 1000 mm");
    require(distinct.insert(r).second, readings, "readings must be distinct");
  }
  require(environment.is_object(), calib_field(where, "environment"), "must be a JSON object");
}

Json to_json(const CalibrationSetConfig& c) {
  const CalibRenderOptions& o = c.render;
  Json pattern = {{"margin_mm", o.pattern.margin_mm},
                  {"white_reflectance", o.pattern.white_reflectance},
                  {"black_reflectance", o.pattern.black_reflectance}};
  if (c.target.type != TargetType::kChessboard)
    pattern["circle_diameter_mm"] = o.pattern.circle_diameter_mm;
  const CalibIllumination& il = o.illumination;
  const CalibPoseOptions& g = c.pose_generator;
  Json j = {{"schema", kConfigSchema},
            {"target", to_json(c.target)},
            {"pattern", pattern},
            {"illumination",
             {{"diffuse_electrons", il.diffuse_electrons},
              {"directional_electrons", il.directional_electrons},
              {"direction", to_json(il.direction)},
              {"background_electrons", il.background_electrons}}},
            {"optics", {{"blur_sigma_px", o.blur_sigma_px}}},
            {"sampling", {{"subsamples", o.subsamples}, {"band_widths", o.band_widths}}},
            {"views", c.view_poses.empty() ? Json{{"count", c.view_count}}
                                           : Json{{"poses", poses_to_json(c.view_poses)}}},
            {"laser_images",
             {{"enabled", c.laser_images},
              {"pattern_visibility", o.laser_pattern_visibility},
              {"modulated_by_pattern", o.laser_modulated_by_pattern}}},
            {"pose_generator",
             {{"min_tilt_rad", g.min_tilt_rad},
              {"max_tilt_rad", g.max_tilt_rad},
              {"max_roll_rad", g.max_roll_rad},
              {"anchor_region", g.anchor_region},
              {"max_offset_fraction", g.max_offset_fraction},
              {"depth_range_mm", {g.depth_min_mm, g.depth_max_mm}},
              {"margin_px", g.margin_px},
              {"min_fill", g.min_fill},
              {"max_attempts", g.max_attempts}}},
            {"environment", c.environment}};
  Json motion = {{"readings_mm", c.motion_readings_mm}};
  if (c.motion_poses.empty()) {
    motion["series"] = c.motion_series;
  } else {
    motion["poses"] = poses_to_json(c.motion_poses);
  }
  j["motion"] = motion;
  if (!c.sensor_preset.empty()) j["sensor_preset"] = c.sensor_preset;
  if (!(c.roi.x == 0 && c.roi.y == 0 && c.roi.width == 0 && c.roi.height == 0))
    j["roi"] = to_json(c.roi);
  return j;
}

CalibrationSetConfig calibration_set_config_from_json(const Json& json, const std::string& where) {
  JsonObjectReader r(json, where);
  const std::string schema = r.string("schema");
  if (schema != kConfigSchema)
    throw InputError(r.where("schema") + ": expected \"" + kConfigSchema + "\", got \"" + schema +
                     "\"");
  CalibrationSetConfig c;
  c.sensor_preset = r.string_or("sensor_preset", "");
  c.target = target_from_json(r.raw("target"), r.where("target"));
  CalibRenderOptions& o = c.render;
  {
    JsonObjectReader p = r.object("pattern");
    o.pattern.circle_diameter_mm = p.number_or("circle_diameter_mm", 0.0);
    o.pattern.margin_mm = p.number("margin_mm");
    o.pattern.white_reflectance = p.number("white_reflectance");
    o.pattern.black_reflectance = p.number("black_reflectance");
    p.finish();
  }
  {
    JsonObjectReader p = r.object("illumination");
    o.illumination.diffuse_electrons = p.number("diffuse_electrons");
    o.illumination.directional_electrons = p.number("directional_electrons");
    o.illumination.direction = p.unit_vector3("direction");
    o.illumination.background_electrons = p.number("background_electrons");
    p.finish();
  }
  {
    JsonObjectReader p = r.object("optics");
    o.blur_sigma_px = p.number("blur_sigma_px");
    p.finish();
  }
  {
    JsonObjectReader p = r.object("sampling");
    const long long n = p.integer("subsamples");
    require(n >= 1 && n <= 32, p.where("subsamples"), "must be in 1..32");
    o.subsamples = static_cast<int>(n);
    o.band_widths = p.number("band_widths");
    p.finish();
  }
  if (r.has("roi")) {
    JsonObjectReader p = r.object("roi");
    auto dim = [&](const char* key) {
      const long long v = p.integer(key);
      require(v >= 0 && v <= 1000000, p.where(key), "must be in 0..1000000");
      return static_cast<int>(v);
    };
    c.roi.x = dim("x");
    c.roi.y = dim("y");
    c.roi.width = dim("width");
    c.roi.height = dim("height");
    p.finish();
    require(c.roi.width > 0 && c.roi.height > 0, r.where("roi"),
            "width and height must be > 0 (omit roi for the full sensor)");
  }
  {
    JsonObjectReader p = r.object("views");
    if (p.has("poses") && p.has("count"))
      throw InputError(p.where("count") + ": give either count (random poses) or poses, not both");
    if (p.has("poses")) {
      c.view_poses = poses_from_json(p.raw("poses"), p.where("poses"));
    } else {
      const long long n = p.integer("count");
      require(n >= 1 && n <= 1000, p.where("count"), "must be in 1..1000");
      c.view_count = static_cast<int>(n);
    }
    p.finish();
  }
  {
    JsonObjectReader p = r.object("laser_images");
    c.laser_images = p.boolean("enabled");
    o.laser_pattern_visibility = p.number("pattern_visibility");
    o.laser_modulated_by_pattern = p.boolean("modulated_by_pattern");
    p.finish();
  }
  {
    JsonObjectReader p = r.object("pose_generator");
    CalibPoseOptions& g = c.pose_generator;
    g.min_tilt_rad = p.number("min_tilt_rad");
    g.max_tilt_rad = p.number("max_tilt_rad");
    g.max_roll_rad = p.number("max_roll_rad");
    g.anchor_region = p.number("anchor_region");
    g.max_offset_fraction = p.number("max_offset_fraction");
    const std::vector<double> depth = p.numbers("depth_range_mm", 2);
    g.depth_min_mm = depth[0];
    g.depth_max_mm = depth[1];
    g.margin_px = p.number("margin_px");
    g.min_fill = p.number("min_fill");
    const long long n = p.integer("max_attempts");
    require(n >= 1 && n <= 10000000, p.where("max_attempts"), "must be in 1..1e7");
    g.max_attempts = static_cast<int>(n);
    p.finish();
  }
  {
    JsonObjectReader p = r.object("motion");
    if (p.has("poses") && p.has("series"))
      throw InputError(p.where("series") +
                       ": give either series (random poses) or poses, not both");
    if (p.has("poses")) {
      c.motion_poses = poses_from_json(p.raw("poses"), p.where("poses"));
    } else {
      const long long n = p.integer("series");
      require(n >= 0 && n <= 100, p.where("series"), "must be in 0..100");
      c.motion_series = static_cast<int>(n);
    }
    c.motion_readings_mm = p.numbers("readings_mm");
    p.finish();
  }
  if (r.has("environment")) c.environment = r.raw("environment");
  r.finish();
  c.validate(where);
  return c;
}

CalibrationSetConfig calibration_set_config_from_file(const std::string& path) {
  return calibration_set_config_from_json(read_json_file(path), path);
}

// ---------------------------------------------------------------------------------------------
// Presets

namespace {

Target preset_target(TargetType type, int rows, int cols, double pitch, const std::string& id) {
  Target t;
  t.id = id;
  t.type = type;
  t.rows = rows;
  t.cols = cols;
  t.pitch_mm = pitch;
  t.u_pitch_mm = 0.0005;
  t.issuer = "tracemet virtual scanner (simulated target)";
  t.date = "2025-01-01";
  t.certificate_number = "SIM-" + id;
  t.note =
      "Simulated target: the images are rendered with exactly pitch_mm; u_pitch_mm = 0.5 um is "
      "a typical certificate value for a photolithographic glass target.";
  return t;
}

}  // namespace

const std::vector<std::string>& calibration_preset_names() {
  static const std::vector<std::string> names = {"calib_telecentric", "calib_pinhole",
                                                 "calib_scheimpflug"};
  return names;
}

CalibrationSetConfig preset_calibration_set_config(const std::string& name) {
  CalibrationSetConfig c;
  c.view_count = 15;
  c.motion_series = 2;
  c.motion_readings_mm = {0.0, 1.0, 2.0};
  c.environment = {{"temperature_c", 20.0},
                   {"note", "virtual scanner calibration set: exact target, modelled noise"}};
  if (name == "calib_telecentric") {
    c.sensor_preset = "default_step_master";
    // 7x9 discs at 1 mm in a 10 x 8 mm plate: ~35 % of the 19.8 x 16.6 mm field, 124 px
    // pitch, 62 px discs.
    c.target = preset_target(TargetType::kSymmetricCircles, 7, 9, 1.0, "sim_circles_7x9_1mm");
    c.render.pattern.circle_diameter_mm = 0.5;
    c.render.pattern.margin_mm = 1.0;
    // Working range about the focal plane z = 0 of the camera frame. ±6 mm lets tilts up to 40°
    // through (a 10 mm plate at 40° spans ±3.2 mm in depth, and the anchor on the laser sheet
    // moves with the image row); defocus is not modelled (one blur for the whole image).
    c.pose_generator.depth_min_mm = -6.0;
    c.pose_generator.depth_max_mm = 6.0;
    return c;
  }
  if (name == "calib_pinhole" || name == "calib_scheimpflug") {
    c.sensor_preset = name == "calib_pinhole" ? "pinhole_step_master" : "scheimpflug_step_master";
    // 6x7 inner corners (8x7 squares of 1.5 mm, 180 px at 60 mm) with a 0.75 mm quiet zone:
    // a 13.5 x 12 mm plate in the 20.3 x 17 mm field at 60 mm. The odd x even corner count
    // makes the board's colours asymmetric under a 180° turn.
    c.target = preset_target(TargetType::kChessboard, 6, 7, 1.5, "sim_chessboard_6x7_1p5mm");
    c.render.pattern.margin_mm = 0.75;
    c.pose_generator.depth_min_mm = 50.0;
    c.pose_generator.depth_max_mm = 72.0;
    return c;
  }
  throw InputError("unknown calibration set preset '" + name +
                   "' (known: calib_telecentric, calib_pinhole, calib_scheimpflug)");
}

// ---------------------------------------------------------------------------------------------
// Simulation

Roi calibration_roi(const SimConfig& sensor, const CalibrationSetConfig& config) {
  const Roi& roi = config.roi;
  if (roi.x == 0 && roi.y == 0 && roi.width == 0 && roi.height == 0)
    return Roi{0, 0, sensor.camera.width, sensor.camera.height};
  require(roi.width > 0 && roi.height > 0 && roi.x >= 0 && roi.y >= 0 &&
              roi.x + roi.width <= sensor.camera.width &&
              roi.y + roi.height <= sensor.camera.height,
          "calibration set config: roi",
          "must lie inside the " + std::to_string(sensor.camera.width) + "x" +
              std::to_string(sensor.camera.height) + " sensor");
  return roi;
}

std::vector<Eigen::Vector2d> true_image_points(const SimConfig& sensor, const Roi& roi,
                                               const Target& target,
                                               const Eigen::Isometry3d& cam_from_target) {
  std::vector<Eigen::Vector2d> out;
  for (const auto& p : object_points(target)) {
    const auto uv = project(sensor.camera, cam_from_target * p);
    if (!uv) throw NumericalError("true_image_points: an object point does not project");
    out.push_back(*uv - Eigen::Vector2d(roi.x, roi.y));
  }
  return out;
}

CalibrationPoses calibration_set_poses(const SimConfig& sensor, const CalibrationSetConfig& config,
                                       std::uint64_t seed) {
  sensor.validate("sensor");
  config.validate();
  const Roi roi = calibration_roi(sensor, config);
  const TargetPattern pattern(config.target, config.render.pattern);
  const CalibPoseOptions& g = config.pose_generator;
  require(sensor.camera.is_telecentric() || g.depth_min_mm > 0.0,
          "calibration set config: pose_generator.depth_range_mm",
          "must start in front of the projection centre (min > 0) for a " +
              to_string(sensor.camera.model) + " camera");
  CalibrationPoses out;
  auto explicit_pose = [&](const Eigen::Isometry3d& pose, bool laser,
                           const std::vector<double>& readings, const std::string& where) {
    PoseDraw d;
    d.cam_from_target = pose;
    d.tilt_rad = tilt_of(pose);
    d.fill = 1.0;
    const std::vector<double> at = readings.empty() ? std::vector<double>{0.0} : readings;
    for (double reading : at) {
      const PoseCheck c = check_calibration_pose(sensor, roi, pattern, g,
                                                 moved_by_stage(sensor, pose, reading), laser);
      if (!c.ok)
        throw InputError("calibration set config: " + where + ": " + c.reason +
                         (readings.empty()
                              ? std::string()
                              : " at stage reading " + std::to_string(reading) + " mm"));
      d.fill = std::min(d.fill, c.fill);
    }
    return d;
  };
  if (!config.view_poses.empty()) {
    for (std::size_t i = 0; i < config.view_poses.size(); ++i)
      out.views.push_back(explicit_pose(config.view_poses[i], config.laser_images, {},
                                        "views.poses[" + std::to_string(i) + "]"));
  } else {
    Rng rng(image_seed(seed, kViewPoses, 0));
    for (int i = 0; i < config.view_count; ++i)
      out.views.push_back(
          draw_calibration_pose(sensor, roi, pattern, g, config.laser_images, {}, rng));
  }
  if (!config.motion_poses.empty()) {
    for (std::size_t i = 0; i < config.motion_poses.size(); ++i)
      out.motion.push_back(explicit_pose(config.motion_poses[i], false, config.motion_readings_mm,
                                         "motion.poses[" + std::to_string(i) + "]"));
  } else {
    Rng rng(image_seed(seed, kMotionPoses, 0));
    for (int i = 0; i < config.motion_series; ++i)
      out.motion.push_back(
          draw_calibration_pose(sensor, roi, pattern, g, false, config.motion_readings_mm, rng));
  }
  return out;
}

Json to_json(const CalibrationSetSummary& s) {
  return {{"completed", s.completed},
          {"out_dir", s.out_dir},
          {"seed", s.seed},
          {"set_id", s.set_id},
          {"calibration_id", s.calibration_id},
          {"target_images", s.target_images},
          {"laser_images", s.laser_images},
          {"motion_images", s.motion_images},
          {"pose_draws", s.pose_draws},
          {"view_tilt_rad", s.view_tilt_rad},
          {"view_fill", s.view_fill},
          {"saturated_pixels", s.saturated_pixels},
          {"supersampled_pixels", s.supersampled_pixels},
          {"bytes_written", s.bytes_written},
          {"elapsed_s", s.elapsed_s},
          {"warnings", s.warnings}};
}

CalibrationSetSummary simulate_calibration_set(const SimConfig& sensor,
                                               const CalibrationSetConfig& config,
                                               std::uint64_t seed,
                                               const std::filesystem::path& out_dir) {
  const auto t0 = std::chrono::steady_clock::now();
  std::error_code ec;
  if (std::filesystem::exists(out_dir, ec))
    throw IoError(out_dir.string() +
                  ": already exists; the virtual scanner never overwrites a calibration set, "
                  "choose another path or remove it");
  sensor.validate("sensor");
  config.validate();
  const Roi roi = calibration_roi(sensor, config);
  const CalibrationPoses poses = calibration_set_poses(sensor, config, seed);
  const CalibrationRenderer renderer(sensor, config.target, config.render, roi);

  CalibrationSetSummary summary;
  summary.out_dir = out_dir.string();
  summary.seed = seed;
  const Json calibration = truth_calibration_json(sensor);
  summary.calibration_id = calibration["id"].get<std::string>();

  StagedDirectory staged(out_dir);
  std::filesystem::create_directories(staged.path() / "images", ec);
  if (ec) throw IoError((staged.path() / "images").string() + ": cannot create: " + ec.message());

  Json images = Json::array();
  auto emit = [&](const Eigen::Isometry3d& pose, CalibImageKind kind, std::uint64_t noise_seed,
                  const std::string& file, Json entry) {
    Rng rng(noise_seed);
    const RenderedCalibImage img = renderer.render(pose, kind, rng);
    const std::string bytes = encode_png(img.image);
    write_file_atomic((staged.path() / file).string(), bytes);
    summary.saturated_pixels += img.saturated_pixels;
    summary.supersampled_pixels += img.supersampled_pixels;
    entry["file"] = file;
    entry["sha256"] = sha256_hex(bytes);
    images.push_back(entry);
    return file;
  };

  const TargetPattern& pattern = renderer.pattern();
  const auto plate = pattern.plate_corners();
  const Eigen::Vector3d plate_centre = 0.5 * (plate[0] + plate[2]);
  Json truth_views = Json::array();
  for (std::size_t i = 0; i < poses.views.size(); ++i) {
    const PoseDraw& v = poses.views[i];
    const int idx = static_cast<int>(i);
    emit(v.cam_from_target, CalibImageKind::kTarget, image_seed(seed, kTargetNoise, i),
         "images/view_" + two_digits(idx) + ".png", {{"kind", "target"}, {"view", idx}});
    ++summary.target_images;
    Json tv = {{"view", idx},
               {"cam_from_target", truth_pose_json(v.cam_from_target)},
               {"tilt_rad", v.tilt_rad},
               {"fill", v.fill},
               {"image_points_px",
                points_json(true_image_points(sensor, roi, config.target, v.cam_from_target))}};
    if (config.laser_images) {
      emit(v.cam_from_target, CalibImageKind::kLaser, image_seed(seed, kLaserNoise, i),
           "images/view_" + two_digits(idx) + "_laser.png", {{"kind", "laser"}, {"view", idx}});
      ++summary.laser_images;
      const auto [point, direction] =
          laser_line(sensor, v.cam_from_target, v.cam_from_target * plate_centre);
      tv["laser_line_in_cam"] = {{"point_mm", to_json(point)}, {"direction", to_json(direction)}};
    }
    truth_views.push_back(tv);
    summary.view_tilt_rad.push_back(v.tilt_rad);
    summary.view_fill.push_back(v.fill);
    summary.pose_draws += v.attempts;
  }

  Json manifest_series = Json::array();
  Json truth_series = Json::array();
  for (std::size_t s = 0; s < poses.motion.size(); ++s) {
    const PoseDraw& m = poses.motion[s];
    summary.pose_draws += m.attempts;
    Json files = Json::array();
    Json truth_poses = Json::array();
    for (std::size_t k = 0; k < config.motion_readings_mm.size(); ++k) {
      const double reading = config.motion_readings_mm[k];
      const Eigen::Isometry3d pose = moved_by_stage(sensor, m.cam_from_target, reading);
      const std::string file =
          "images/motion_" + two_digits(static_cast<int>(s)) + "_" + std::to_string(k) + ".png";
      emit(pose, CalibImageKind::kTarget, image_seed(seed, kMotionNoise, s * 1000 + k), file,
           {{"kind", "motion"},
            {"series", static_cast<int>(s)},
            {"index", static_cast<int>(k)},
            {"stage_reading_mm", reading}});
      ++summary.motion_images;
      files.push_back(file);
      truth_poses.push_back(
          {{"stage_reading_mm", reading},
           {"cam_from_target", truth_pose_json(pose)},
           {"image_points_px", points_json(true_image_points(sensor, roi, config.target, pose))}});
    }
    manifest_series.push_back({{"series", static_cast<int>(s)},
                               {"readings_mm", config.motion_readings_mm},
                               {"files", files}});
    truth_series.push_back({{"series", static_cast<int>(s)},
                            {"cam_from_target", truth_pose_json(m.cam_from_target)},
                            {"readings_mm", config.motion_readings_mm},
                            {"poses", truth_poses}});
  }

  const PhotometryConfig& p = sensor.photometry;
  const Json manifest = {
      {"schema", kSetSchema},
      {"created_by", std::string("tracemet ") + TRACEMET_VERSION + " simulate calibration set"},
      {"sensor_name", sensor.sensor_name},
      {"camera_model", to_string(sensor.camera.model)},
      {"image_width", sensor.camera.width},
      {"image_height", sensor.camera.height},
      {"roi", to_json(roi)},
      {"bit_depth", sensor.bit_depth},
      {"noise",
       {{"read_noise_dn", signal_independent_noise_dn(p)},
        {"dn_per_electron", (p.noise && p.shot_noise) ? p.dn_per_electron : 0.0}}},
      {"target_id", config.target.id},
      {"target", to_json(config.target)},
      {"images", images},
      {"motion_series", manifest_series},
      {"environment", config.environment}};
  Json pattern_json = {{"margin_mm", pattern.margin_mm()},
                       {"white_reflectance", config.render.pattern.white_reflectance},
                       {"black_reflectance", config.render.pattern.black_reflectance},
                       {"plate_corners_mm", Json::array()}};
  if (config.target.type != TargetType::kChessboard)
    pattern_json["circle_diameter_mm"] = 2.0 * pattern.circle_radius_mm();
  for (const auto& c : plate) pattern_json["plate_corners_mm"].push_back(to_json(c));
  const Json truth = {
      {"schema", kTruthSchema},
      {"calibration", calibration},
      {"target_frame",
       "calib/target.h: origin at object point 0, x along the rows, y along the columns, z = 0 "
       "on the plate pointing away from the camera; cam_from_target maps target to camera "
       "frame; image_points_px are in image (ROI) pixels"},
      {"pattern", pattern_json},
      {"views", truth_views},
      {"motion_series", truth_series},
      {"seed", seed},
      {"sim_config", to_json(sensor)},
      {"calibration_set_config", to_json(config)}};
  const std::string manifest_bytes = dump_json(manifest);
  write_file_atomic((staged.path() / "truth.json").string(), dump_json(truth));
  write_file_atomic((staged.path() / "calibset.json").string(), manifest_bytes);
  staged.commit();

  summary.set_id = sha256_hex(manifest_bytes);
  for (const auto& entry : std::filesystem::recursive_directory_iterator(out_dir)) {
    if (entry.is_regular_file()) summary.bytes_written += entry.file_size();
  }
  if (summary.saturated_pixels > 0)
    summary.warnings.push_back(
        std::to_string(summary.saturated_pixels) +
        " saturated pixels: lower illumination or photometry.peak_electrons");
  summary.completed = true;
  summary.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

}  // namespace tracemet::sim
