// A calibration image set on disk, as `tracemet calibrate --images DIR` reads it:
//  - a directory with calibset.json (schema "tracemet.calibration_set/1", written by the
//    virtual scanner, docs/formats.md): every image with its kind ("target": the target under
//    room light; "laser": the laser sheet on the target at the pose of the target view with the
//    same `view`; "motion": the target moved by the stage, series `series`, capture `index` at
//    `stage_reading_mm`), its SHA-256, the sensor size, ROI, bit depth and noise, and the
//    target certificate it was taken with;
//  - or a plain directory of images (*.png, *.jpg, *.jpeg, *.bmp, *.tif, *.tiff, in name
//    order), all target views, 8 bit, full-sensor images (ROI = the image).
// Images are in image (ROI) pixels: image pixel (0, 0) is sensor pixel (roi.x, roi.y), and
// camera models are in sensor pixels.
//
// Failure modes: IoError for a missing directory or unreadable file; InputError naming the
// file and field for a malformed manifest (unknown kind, duplicate view, a laser view without
// its target view, a motion series with fewer than two distinct readings, an image listed but
// absent, or whose bytes no longer match the manifest's SHA-256: raw data must not change
// between capture and calibration).
#pragma once

#include <string>
#include <vector>

#include "core/json_reader.h"
#include "io/scan_dir.h"

namespace tracemet {

struct CalibrationImage {
  std::string file;    // path relative to the set directory
  std::string kind;    // "target", "laser" or "motion"
  std::string sha256;  // hex digest of the file's bytes (checked when the set is read)
  int view = -1;       // target / laser: index of the target pose
  int series = -1;     // motion: series index
  int index = -1;      // motion: capture index within the series
  double stage_reading_mm = 0.0;  // motion: stage reading of the capture
};

struct CalibrationSet {
  std::string dir;
  bool has_manifest = false;   // false: a plain directory of target images
  std::string camera_model;    // from the manifest ("telecentric", ...); empty without one
  int image_width = 0;         // full sensor, px; 0 without a manifest (take the image's)
  int image_height = 0;
  Roi roi;                     // zero without a manifest
  int bit_depth = 8;
  SensorNoise noise;
  std::string target_id;       // certificate id the set was taken with; may be empty
  Json target = Json();        // the certificate JSON embedded in the manifest; null if none
  std::vector<CalibrationImage> images;

  [[nodiscard]] std::vector<const CalibrationImage*> of_kind(const std::string& kind) const;
  [[nodiscard]] std::string path_of(const CalibrationImage& image) const;  // dir / file
};

// Reads and checks a set (see the file comment).
[[nodiscard]] CalibrationSet read_calibration_set(const std::string& dir);

}  // namespace tracemet
