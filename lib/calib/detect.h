// Detection of a calibration target in an image with OpenCV.
//
//   chessboard:          cv::findChessboardCorners followed by cv::cornerSubPix (window
//                        clamped to 0.4 x the corner spacing), falling back to
//                        cv::findChessboardCornersSB (sector-based; NORMALIZE_IMAGE |
//                        EXHAUSTIVE | ACCURACY) when the classic detector finds nothing.
//                        On rendered, blurred boards (tests/calib/detect_test.cpp) the
//                        classic corners are ~2x more accurate (RMS 0.04-0.06 px against
//                        0.07-0.13 px) and ~6x faster than SB; SB is more robust on clutter
//                        and strong distortion, so it stays as the fallback or the choice
//                        (chessboard_detector).
//   symmetric/asymmetric circles: cv::findCirclesGrid with a cv::SimpleBlobDetector whose
//                        polarity (dark or light circles) and area limits are set from the
//                        options and the image size (the default detector only finds dark
//                        circles of 25..5000 px², too small for high-resolution targets).
//
// Pixel convention: OpenCV's detectors report positions with the origin at the centre of the
// top-left pixel, which is tracemet's convention (docs/conventions.md), so the points are
// returned unchanged. Point k is object point k of calib/target.h.
//
// Detection σ: `sigma_px` of a detection is a *prior* (DetectOptions::prior_sigma_px, per
// image coordinate, 1σ); it weights the views in the calibration. The calibration then
// estimates the actual detection noise a posteriori from its residuals (pooled over all views,
// CentralCalibrationResult::sigma_px, and RMS per view) and scales the covariance with it, so
// the prior only matters when views have different priors.
//
// Failure modes: a target that is not found is not an exception: the detection says so
// (found = false, `message` naming the image), so that a calibration can skip the view with a
// warning. An image that cannot be read is an IoError; an empty or non-8-bit image an
// InputError; invalid options an InputError.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "calib/target.h"

namespace cv {
class Mat;
}

namespace tracemet {

enum class CirclePolarity {
  kAuto,   // try dark circles on a light background first, then light on dark
  kDark,   // dark circles on a light background (printed targets)
  kLight,  // light circles on a dark background (back-lit or retro-reflective targets)
};

struct DetectOptions {
  // Prior standard deviation of each detected coordinate, px (> 0). 0.1 px is a conservative
  // figure for OpenCV's sub-pixel corners and blob centroids on sharp 8-bit images; the
  // calibration replaces it by its a-posteriori estimate.
  double prior_sigma_px = 0.1;
  enum class ChessboardDetector {
    kSubPixWithSbFallback,  // findChessboardCorners + cornerSubPix, else findChessboardCornersSB
    kSubPix,                // findChessboardCorners + cornerSubPix only
    kSectorBased,           // findChessboardCornersSB only
  };
  ChessboardDetector chessboard_detector = ChessboardDetector::kSubPixWithSbFallback;
  // cornerSubPix half window, px (>= 2); clamped to 0.4 x the smallest corner spacing so
  // that the window never reaches the neighbouring corners.
  int subpix_half_window_px = 5;
  CirclePolarity circle_polarity = CirclePolarity::kAuto;
  // Blob area limits of the circle detector, px². max <= 0: derived from the image, one grid
  // cell (image area / (rows * cols)) per circle at most.
  double min_circle_area_px2 = 16;
  double max_circle_area_px2 = 0;
  // Add CALIB_CB_CLUSTERING to findCirclesGrid (more robust against perspective and
  // background clutter, slower).
  bool circle_clustering = false;

  // InputError "<where>: ..." for out-of-range values.
  void validate(const std::string& where) const;
};

struct TargetDetection {
  std::string image_name;    // file name or label, used in messages and the calibration JSON
  std::string image_sha256;  // of the image file's bytes; empty for images not read from a file
  int image_width = 0;       // px
  int image_height = 0;      // px
  bool found = false;
  std::string message;  // why not found (names the image); empty when found
  // Target points in the order of object_points(target), px; empty when not found.
  std::vector<Eigen::Vector2d> image_points_px;
  double sigma_px = 0;  // prior 1σ per coordinate, px (see above)
};

// Detects `target` in an 8-bit grey image (CV_8UC1). `image_name` names the image in messages.
[[nodiscard]] TargetDetection detect_target(const cv::Mat& grey, const Target& target,
                                            const std::string& image_name,
                                            const DetectOptions& options = {});

// Reads the image file as grey (cv::IMREAD_GRAYSCALE; any format OpenCV reads, 8 bit), hashes
// its bytes (SHA-256) and detects the target. IoError if the file cannot be read or decoded.
[[nodiscard]] TargetDetection detect_target_in_file(const std::string& path, const Target& target,
                                                    const DetectOptions& options = {});

}  // namespace tracemet
