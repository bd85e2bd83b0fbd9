#include "io/calibration_set.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "core/error.h"
#include "core/file_util.h"
#include "core/sha256.h"

namespace tracemet {

namespace fs = std::filesystem;

namespace {

constexpr const char* kSetSchema = "tracemet.calibration_set/1";

bool is_image_file(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".tif" ||
         ext == ".tiff";
}

CalibrationSet read_plain_directory(const fs::path& dir) {
  CalibrationSet set;
  set.dir = dir.string();
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_regular_file() && is_image_file(entry.path()))
      names.push_back(entry.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  if (names.empty())
    throw InputError(set.dir + ": no calibset.json and no image files (*.png, *.jpg, *.bmp, "
                     "*.tif) to use as target views");
  for (std::size_t i = 0; i < names.size(); ++i) {
    CalibrationImage img;
    img.file = names[i];
    img.kind = "target";
    img.view = static_cast<int>(i);
    img.sha256 = sha256_file_hex((dir / names[i]).string());
    set.images.push_back(img);
  }
  return set;
}

CalibrationSet read_manifest(const fs::path& dir) {
  const std::string path = (dir / "calibset.json").string();
  const Json json = read_json_file(path);
  JsonObjectReader r(json, path);
  const std::string schema = r.string("schema");
  if (schema != kSetSchema)
    throw InputError(r.where("schema") + ": unsupported schema '" + schema + "' (expected " +
                     kSetSchema + ")");
  CalibrationSet set;
  set.dir = dir.string();
  set.has_manifest = true;
  (void)r.string_or("created_by", "");
  (void)r.string_or("sensor_name", "");
  set.camera_model = r.string("camera_model");
  set.image_width = static_cast<int>(r.integer("image_width"));
  set.image_height = static_cast<int>(r.integer("image_height"));
  if (set.image_width <= 0 || set.image_height <= 0)
    throw InputError(r.where("image_width") + ": the sensor size must be positive");
  set.roi = roi_from_json(r.raw("roi"), r.where("roi"));
  if (set.roi.x + set.roi.width > set.image_width || set.roi.y + set.roi.height > set.image_height)
    throw InputError(r.where("roi") + ": leaves the " + std::to_string(set.image_width) + " x " +
                     std::to_string(set.image_height) + " sensor");
  set.bit_depth = static_cast<int>(r.integer("bit_depth"));
  if (set.bit_depth != 8 && set.bit_depth != 10 && set.bit_depth != 12 && set.bit_depth != 14 &&
      set.bit_depth != 16)
    throw InputError(r.where("bit_depth") + ": must be 8, 10, 12, 14 or 16");
  {
    auto noise = r.object("noise");
    set.noise.read_noise_dn = noise.number("read_noise_dn");
    set.noise.dn_per_electron = noise.number("dn_per_electron");
    if (set.noise.read_noise_dn < 0 || set.noise.dn_per_electron < 0)
      throw InputError(r.where("noise") + ": read_noise_dn and dn_per_electron must be >= 0");
    noise.finish();
  }
  set.target_id = r.string_or("target_id", "");
  if (r.has("target")) set.target = r.raw("target");
  if (r.has("environment")) (void)r.raw("environment");

  const Json& images = r.raw("images");
  if (!images.is_array() || images.empty())
    throw InputError(r.where("images") + ": expected a non-empty array");
  std::set<std::string> files;
  std::set<int> target_views, laser_views;
  std::map<int, std::set<double>> readings;  // series -> distinct readings
  for (std::size_t i = 0; i < images.size(); ++i) {
    JsonObjectReader e(images[i], r.where("images") + "[" + std::to_string(i) + "]");
    CalibrationImage img;
    img.file = e.string("file");
    img.kind = e.string("kind");
    img.sha256 = e.string("sha256");
    const std::string at = e.where() + " (" + img.file + ")";
    if (img.file.empty() || fs::path(img.file).is_absolute() ||
        img.file.find("..") != std::string::npos)
      throw InputError(at + ": file must be a relative path inside the set");
    if (!files.insert(img.file).second) throw InputError(at + ": listed twice");
    if (img.kind == "target" || img.kind == "laser") {
      img.view = static_cast<int>(e.integer("view"));
      if (img.view < 0) throw InputError(at + ": view must be >= 0");
      auto& seen = img.kind == "target" ? target_views : laser_views;
      if (!seen.insert(img.view).second)
        throw InputError(at + ": a second " + img.kind + " image of view " +
                         std::to_string(img.view));
    } else if (img.kind == "motion") {
      img.series = static_cast<int>(e.integer("series"));
      img.index = static_cast<int>(e.integer("index"));
      img.stage_reading_mm = e.number("stage_reading_mm");
      if (img.series < 0 || img.index < 0)
        throw InputError(at + ": series and index must be >= 0");
      readings[img.series].insert(img.stage_reading_mm);
    } else {
      throw InputError(at + ": kind '" + img.kind + "' is not target, laser or motion");
    }
    e.finish();
    set.images.push_back(img);
  }
  for (int v : laser_views)
    if (!target_views.count(v))
      throw InputError(r.where("images") + ": laser image of view " + std::to_string(v) +
                       " has no target image of the same view (its pose comes from it)");
  for (const auto& [series, values] : readings)
    if (values.size() < 2)
      throw InputError(r.where("images") + ": motion series " + std::to_string(series) +
                       " has fewer than two distinct stage readings");
  if (r.has("motion_series")) (void)r.raw("motion_series");  // the images carry the same
  r.finish();

  // The raw data must be what was captured: every file present and unchanged.
  for (const CalibrationImage& img : set.images) {
    const std::string file = set.path_of(img);
    if (!fs::is_regular_file(file))
      throw InputError(path + ": lists " + img.file + ", which is missing");
    const std::string digest = sha256_file_hex(file);
    if (digest != img.sha256)
      throw InputError(file + ": SHA-256 " + digest + " differs from calibset.json (" +
                       img.sha256 + "): the image was modified after capture");
  }
  return set;
}

}  // namespace

std::vector<const CalibrationImage*> CalibrationSet::of_kind(const std::string& kind) const {
  std::vector<const CalibrationImage*> out;
  for (const CalibrationImage& img : images)
    if (img.kind == kind) out.push_back(&img);
  return out;
}

std::string CalibrationSet::path_of(const CalibrationImage& image) const {
  return (fs::path(dir) / image.file).string();
}

CalibrationSet read_calibration_set(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw IoError(dir + ": calibration image directory not found");
  if (fs::exists(fs::path(dir) / "calibset.json")) return read_manifest(dir);
  return read_plain_directory(dir);
}

}  // namespace tracemet
