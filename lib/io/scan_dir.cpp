#include "io/scan_dir.h"

#include <cstdio>

#include "core/error.h"
#include "core/file_util.h"
#include "core/sha256.h"
#include "io/image_io.h"

namespace tracemet {
namespace fs = std::filesystem;

std::string frame_file_name(int frame) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "frames/%06d.png", frame);
  return buf;
}

Json to_json(const ScanManifest& m) {
  Json files = Json::object();
  for (const auto& [path, hash] : m.file_sha256) files[path] = hash;
  return Json{{"schema", m.schema},
              {"created_by", m.created_by},
              {"sensor",
               {{"name", m.sensor_name},
                {"bit_depth", m.bit_depth},
                {"roi", roi_to_json(m.roi)},
                {"noise", {{"read_noise_dn", m.noise.read_noise_dn},
                           {"dn_per_electron", m.noise.dn_per_electron}}}}},
              {"frame_count", m.frame_count},
              {"calibration_id", m.calibration_id},
              {"artefact_id", m.artefact_id},
              {"operator", m.operator_name},
              {"environment", m.environment},
              {"files", files}};
}

Json roi_to_json(const Roi& roi) {
  return Json{{"x", roi.x}, {"y", roi.y}, {"width", roi.width}, {"height", roi.height}};
}

Roi roi_from_json(const Json& json, const std::string& where) {
  JsonObjectReader r(json, where);
  Roi roi;
  roi.x = static_cast<int>(r.integer("x"));
  roi.y = static_cast<int>(r.integer("y"));
  roi.width = static_cast<int>(r.integer("width"));
  roi.height = static_cast<int>(r.integer("height"));
  if (roi.x < 0 || roi.y < 0 || roi.width <= 0 || roi.height <= 0)
    throw InputError(where + ": offsets must be >= 0 and sizes > 0");
  r.finish();
  return roi;
}

ScanManifest manifest_from_json(const Json& json, const std::string& where) {
  JsonObjectReader r(json, where);
  ScanManifest m;
  m.schema = r.string("schema");
  if (m.schema != "tracemet.scan/1")
    throw InputError(r.where("schema") + ": unsupported schema '" + m.schema +
                     "' (this tracemet reads tracemet.scan/1)");
  m.created_by = r.string_or("created_by", "");
  {
    auto s = r.object("sensor");
    m.sensor_name = s.string_or("name", "");
    m.bit_depth = static_cast<int>(s.integer("bit_depth"));
    if (m.bit_depth != 8 && m.bit_depth != 12 && m.bit_depth != 16)
      throw InputError(s.where("bit_depth") + ": must be 8, 12 or 16, got " +
                       std::to_string(m.bit_depth));
    m.roi = roi_from_json(s.raw("roi"), s.where("roi"));
    auto noise = s.object("noise");
    m.noise.read_noise_dn = noise.number("read_noise_dn");
    m.noise.dn_per_electron = noise.number("dn_per_electron");
    if (m.noise.read_noise_dn < 0 || m.noise.dn_per_electron < 0)
      throw InputError(s.where("noise") + ": read_noise_dn and dn_per_electron must be >= 0");
    noise.finish();
    s.finish();
  }
  const long long frames = r.integer("frame_count");
  if (frames <= 0 || frames > 10000000)
    throw InputError(r.where("frame_count") + ": must be a positive frame count");
  m.frame_count = static_cast<int>(frames);
  m.calibration_id = r.string_or("calibration_id", "");
  m.artefact_id = r.string_or("artefact_id", "");
  m.operator_name = r.string_or("operator", "");
  if (r.has("environment")) {
    m.environment = r.raw("environment");
    if (!m.environment.is_object())
      throw InputError(r.where("environment") + ": expected an object");
  }
  const Json& files = r.raw("files");
  if (!files.is_object()) throw InputError(r.where("files") + ": expected an object");
  for (auto it = files.begin(); it != files.end(); ++it) {
    if (!it.value().is_string() || it.value().get<std::string>().size() != 64)
      throw InputError(r.where("files") + "." + it.key() + ": expected a SHA-256 hex digest");
    const fs::path rel(it.key());
    if (rel.is_absolute() || it.key().find("..") != std::string::npos)
      throw InputError(r.where("files") + "." + it.key() +
                       ": file paths must be relative and stay inside the scan directory");
    m.file_sha256[it.key()] = it.value().get<std::string>();
  }
  r.finish();
  return m;
}

ScanDirectory::ScanDirectory(const fs::path& dir) : dir_(dir) {
  std::error_code ec;
  if (!fs::is_directory(dir_, ec))
    throw IoError(dir_.string() + ": scan directory does not exist");
  const fs::path manifest_path = dir_ / "scan.json";
  const std::string manifest_bytes = read_file(manifest_path.string());
  scan_id_ = sha256_hex(manifest_bytes);
  manifest_ = manifest_from_json(parse_json(manifest_bytes, manifest_path.string()),
                                 manifest_path.string());
  // Every frame and the stage log must be listed; every listed file must be intact.
  const std::string manifest_name = manifest_path.string();
  if (!manifest_.file_sha256.count("stage.csv"))
    throw InputError(manifest_name + ": files: stage.csv is not listed");
  for (int i = 0; i < manifest_.frame_count; ++i) {
    if (!manifest_.file_sha256.count(frame_file_name(i)))
      throw InputError(manifest_name + ": files: " + frame_file_name(i) + " (frame " +
                       std::to_string(i) + ") is not listed, but frame_count is " +
                       std::to_string(manifest_.frame_count));
  }
  for (const auto& [rel, expected] : manifest_.file_sha256) {
    const fs::path p = dir_ / rel;
    if (!fs::exists(p, ec))
      throw IoError(p.string() + ": file listed in scan.json is missing");
    const std::string actual = sha256_file_hex(p.string());
    if (actual != expected)
      throw InputError(p.string() +
                       ": SHA-256 does not match scan.json (file modified or corrupt); raw "
                       "data must not be edited");
  }
  stage_ = read_stage_csv((dir_ / "stage.csv").string(), manifest_.frame_count);
}

cv::Mat ScanDirectory::load_frame(int frame) const {
  if (frame < 0 || frame >= manifest_.frame_count)
    throw Error("internal: frame index " + std::to_string(frame) + " out of range");
  const std::string path = (dir_ / frame_file_name(frame)).string();
  cv::Mat image = read_grey_png(path, "frame " + std::to_string(frame));
  const std::string label = path + " (frame " + std::to_string(frame) + ")";
  if (image.cols != manifest_.roi.width || image.rows != manifest_.roi.height)
    throw InputError(label + ": image is " + std::to_string(image.cols) + "x" +
                     std::to_string(image.rows) + " but scan.json roi is " +
                     std::to_string(manifest_.roi.width) + "x" +
                     std::to_string(manifest_.roi.height));
  const int expected_depth = manifest_.bit_depth == 8 ? CV_8U : CV_16U;
  if (image.depth() != expected_depth)
    throw InputError(label + ": pixel depth does not match bit_depth " +
                     std::to_string(manifest_.bit_depth) + " in scan.json");
  return image;
}

struct ScanWriter::Impl {
  Impl(const fs::path& dir, ScanManifest m) : staged(dir), manifest(std::move(m)) {
    std::error_code ec;
    fs::create_directory(staged.path() / "frames", ec);
    if (ec) throw IoError((staged.path() / "frames").string() + ": cannot create directory");
  }
  StagedDirectory staged;
  ScanManifest manifest;
  int frames_written = 0;

  void write(const std::string& rel, const std::string& bytes) {
    write_file_atomic((staged.path() / rel).string(), bytes);
    manifest.file_sha256[rel] = sha256_hex(bytes);
  }
};

ScanWriter::ScanWriter(const fs::path& dir, ScanManifest manifest)
    : impl_(new Impl(dir, std::move(manifest))) {}

ScanWriter::~ScanWriter() = default;

void ScanWriter::add_frame(const cv::Mat& image) {
  const auto& m = impl_->manifest;
  const int expected_depth = m.bit_depth == 8 ? CV_8U : CV_16U;
  if (image.cols != m.roi.width || image.rows != m.roi.height || image.depth() != expected_depth)
    throw Error("internal: frame " + std::to_string(impl_->frames_written) +
                " does not match the manifest's roi/bit depth");
  impl_->write(frame_file_name(impl_->frames_written), encode_png(image));
  ++impl_->frames_written;
}

void ScanWriter::add_file(const std::string& relative_path, const std::string& bytes) {
  impl_->write(relative_path, bytes);
}

void ScanWriter::commit(const std::vector<StageSample>& stage) {
  if (static_cast<int>(stage.size()) != impl_->frames_written)
    throw Error("internal: " + std::to_string(stage.size()) + " stage samples for " +
                std::to_string(impl_->frames_written) + " frames");
  impl_->write("stage.csv", format_stage_csv(stage));
  impl_->manifest.frame_count = impl_->frames_written;
  write_file_atomic((impl_->staged.path() / "scan.json").string(),
                    dump_json(to_json(impl_->manifest)));
  impl_->staged.commit();
}

}  // namespace tracemet
