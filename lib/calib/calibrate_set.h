// Calibration of a sheet-of-light sensor from a calibration image set on disk
// (io/calibration_set.h), as `tracemet calibrate` runs it: target detection in the set's
// images, the camera calibration of the set's model, and the sensor calibration file with the
// covariance and the provenance of every part.
//
// Pixels: the images are in image (ROI) pixels; detections are moved to sensor pixels (+ roi
// offset) and given the sensor size, because camera models are in sensor pixels. Images deeper
// than 8 bit are scaled to 8 bit for the detector ((2^bit_depth - 1) -> 255).
//
// Failure modes: those of read_calibration_set, detect_target and the calibrations (InputError
// naming the image or option, NumericalError for a degenerate set); a certificate whose id
// differs from the one the set was taken with is an InputError (the set's manifest names it).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "calib/detect.h"
#include "calib/intrinsics.h"
#include "calib/laser_plane.h"
#include "calib/stage_direction.h"
#include "calib/target.h"
#include "calib/telecentric.h"
#include "core/json_reader.h"
#include "io/calibration_set.h"
#include "triangulate/sensor.h"

namespace tracemet {

struct SetCalibrationOptions {
  // The camera model; empty: the set's manifest says (a plain directory needs it).
  std::optional<CameraModel> model;
  CentralCalibrationOptions central;       // pinhole / Scheimpflug (model is overwritten)
  TelecentricCalibrationOptions telecentric;
  DetectOptions detect;
  // The laser plane from the "laser" images. The stripe extractor's bit depth and noise are
  // taken from the set's manifest when it has one.
  LaserPlaneOptions laser;
  // The stage direction from the "motion" series (telecentric cameras need depth_sign).
  StageDirectionOptions stage;
};

// One image of the set, detected: points in sensor pixels, image size = sensor size, the file's
// SHA-256 and the set-relative file name as image_name.
[[nodiscard]] TargetDetection detect_in_set(const CalibrationSet& set,
                                            const CalibrationImage& image, const Target& target,
                                            const DetectOptions& options = {});

struct SetCameraCalibration {
  CameraModel model = CameraModel::kPinhole;
  CameraCalibrationResult result;  // camera, covariance, views (in the set's target-view order)
  std::vector<int> view_of;        // result.views[i] is the set's target view view_of[i]
  Json json;                       // the camera calibration file (tracemet.camera_calibration/1)
};

// Detects the target in every "target" image and calibrates the camera (calibrate_central or
// calibrate_telecentric). Views without the target are skipped with a warning (in
// result.summary.warnings) when enough remain.
[[nodiscard]] SetCameraCalibration calibrate_camera_from_set(const CalibrationSet& set,
                                                             const Target& target,
                                                             const SetCalibrationOptions& options);

struct SetSensorCalibration {
  SetCameraCalibration camera;
  LaserPlaneResult laser;
  StageDirectionResult stage;
  // The calibration file (tracemet.calibration/1): camera, laser plane, stage direction, the
  // joint covariance (camera block from the camera calibration, laser-plane and stage blocks
  // from theirs; the cross-blocks are zero: the laser plane's and the stage's dependence on
  // the camera is in their own blocks, not correlated with the camera block) and provenance
  // (set, image hashes, target certificate, residuals, warnings, date, software). id: the first
  // 16 hex digits of the SHA-256 of the file without id and date.
  SheetOfLightSensor sensor;
};

// The whole sensor: the camera from the target images, the laser plane from the laser images
// (paired with the target view of the same pose), the stage direction from the motion series.
[[nodiscard]] SetSensorCalibration calibrate_sensor_from_set(const CalibrationSet& set,
                                                             const Target& target,
                                                             const SetCalibrationOptions& options);

// The certificate the set was taken with must be the one given: InputError naming both ids
// otherwise (no-op for a set without a manifest target id).
void check_set_target(const CalibrationSet& set, const Target& target);

// The camera model named by the options or the set: InputError if neither names one, or if
// they disagree.
[[nodiscard]] CameraModel set_camera_model(const CalibrationSet& set,
                                           const SetCalibrationOptions& options);

}  // namespace tracemet
