// A scan directory (docs/formats.md):
//   scan.json        manifest: schema "tracemet.scan/1", sensor description, ROI, frame count,
//                    provenance, and the SHA-256 of every other file
//   stage.csv        stage positions, one row per frame
//   frames/NNNNNN.png one image per frame (ROI only; pixel (0,0) is sensor pixel (roi.x, roi.y))
//   truth.json       (simulated scans only) the true sensor and artefact
// A scan is identified by the SHA-256 of its scan.json.
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "core/json_reader.h"
#include "io/stage_csv.h"

namespace tracemet {

struct Roi {
  int x = 0, y = 0;           // offset of the frame's pixel (0,0) on the sensor, px
  int width = 0, height = 0;  // px
};

// {"x", "y", "width", "height"}; the reader checks x, y >= 0 and width, height > 0.
[[nodiscard]] Json roi_to_json(const Roi& roi);
[[nodiscard]] Roi roi_from_json(const Json& json, const std::string& where);

// Noise of the sensor in digital numbers, needed by the stripe σ estimate.
struct SensorNoise {
  double read_noise_dn = 0.0;      // 1σ of the dark signal, DN
  double dn_per_electron = 0.0;    // conversion gain; 0 = shot noise unknown/ignored
};

struct ScanManifest {
  std::string schema = "tracemet.scan/1";
  std::string created_by;          // "tracemet 0.1.0 simulate"
  std::string sensor_name;
  int bit_depth = 8;               // 8, 12 (stored in 16-bit PNG) or 16
  Roi roi;
  SensorNoise noise;
  int frame_count = 0;
  std::string calibration_id;      // which calibration the scan was taken with (may be empty)
  std::string artefact_id;
  std::string operator_name;
  Json environment = Json::object();   // e.g. {"temperature_c": 20.0}
  std::map<std::string, std::string> file_sha256;  // relative path -> hex digest
};

[[nodiscard]] std::string frame_file_name(int frame);  // "frames/000012.png"

[[nodiscard]] Json to_json(const ScanManifest& manifest);
[[nodiscard]] ScanManifest manifest_from_json(const Json& json, const std::string& where);

// An opened scan directory: manifest and stage log are read and validated; every file's
// SHA-256 is checked against the manifest (a modified or truncated file is an InputError
// naming it); frames are decoded on demand.
class ScanDirectory {
 public:
  // Throws IoError / InputError naming the file for a missing or inconsistent scan.
  explicit ScanDirectory(const std::filesystem::path& dir);

  [[nodiscard]] const ScanManifest& manifest() const { return manifest_; }
  [[nodiscard]] const std::vector<StageSample>& stage() const { return stage_; }
  [[nodiscard]] int frame_count() const { return manifest_.frame_count; }
  [[nodiscard]] const std::filesystem::path& dir() const { return dir_; }
  // SHA-256 of scan.json: the scan's identity.
  [[nodiscard]] const std::string& scan_id() const { return scan_id_; }
  // Decodes frame i; InputError "<file> (frame i): ..." for a corrupt or wrong-sized image.
  [[nodiscard]] cv::Mat load_frame(int frame) const;

 private:
  std::filesystem::path dir_;
  ScanManifest manifest_;
  std::vector<StageSample> stage_;
  std::string scan_id_;
};

// Writes a complete scan directory at `dir` atomically (staged, then renamed): frames, stage
// log, optional extra JSON files (e.g. "truth.json"), and the manifest with their hashes.
// `frames[i]` must match roi size and bit depth. IoError if `dir` exists.
class ScanWriter {
 public:
  ScanWriter(const std::filesystem::path& dir, ScanManifest manifest);
  ~ScanWriter();
  ScanWriter(const ScanWriter&) = delete;
  ScanWriter& operator=(const ScanWriter&) = delete;
  void add_frame(const cv::Mat& image);            // frames in order 0, 1, ...
  void add_file(const std::string& relative_path, const std::string& bytes);
  // Writes stage.csv and scan.json and moves the directory into place.
  void commit(const std::vector<StageSample>& stage);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tracemet
