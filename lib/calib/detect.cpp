#include "calib/detect.h"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "core/error.h"
#include "core/file_util.h"
#include "core/sha256.h"

namespace tracemet {
namespace {

std::string format_number(double x) {
  std::ostringstream os;
  os << x;
  return os.str();
}

std::vector<Eigen::Vector2d> to_eigen(const std::vector<cv::Point2f>& points) {
  std::vector<Eigen::Vector2d> out;
  out.reserve(points.size());
  for (const auto& p : points) out.emplace_back(p.x, p.y);
  return out;
}

bool find_chessboard_sb(const cv::Mat& grey, const cv::Size& pattern,
                        std::vector<cv::Point2f>* corners) {
  return cv::findChessboardCornersSB(
      grey, pattern, *corners,
      cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY);
}

bool find_chessboard_subpix(const cv::Mat& grey, const cv::Size& pattern,
                            const DetectOptions& options, std::vector<cv::Point2f>* corners) {
  if (!cv::findChessboardCorners(grey, pattern, *corners,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE))
    return false;
  // Smallest distance between neighbours along rows and columns.
  double spacing = 1e30;
  for (int i = 0; i < pattern.height; ++i) {
    for (int j = 0; j < pattern.width; ++j) {
      const cv::Point2f& p = (*corners)[i * pattern.width + j];
      if (j + 1 < pattern.width)
        spacing = std::min(spacing, cv::norm(p - (*corners)[i * pattern.width + j + 1]));
      if (i + 1 < pattern.height)
        spacing = std::min(spacing, cv::norm(p - (*corners)[(i + 1) * pattern.width + j]));
    }
  }
  const int w = std::max(
      2, std::min(options.subpix_half_window_px, static_cast<int>(std::floor(0.4 * spacing))));
  cv::cornerSubPix(grey, *corners, cv::Size(w, w), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
  return true;
}

bool find_chessboard(const cv::Mat& grey, const cv::Size& pattern, const DetectOptions& options,
                     std::vector<cv::Point2f>* corners) {
  using D = DetectOptions::ChessboardDetector;
  switch (options.chessboard_detector) {
    case D::kSectorBased:
      return find_chessboard_sb(grey, pattern, corners);
    case D::kSubPix:
      return find_chessboard_subpix(grey, pattern, options, corners);
    case D::kSubPixWithSbFallback:
      return find_chessboard_subpix(grey, pattern, options, corners) ||
             find_chessboard_sb(grey, pattern, corners);
  }
  return false;
}

bool find_circles(const cv::Mat& grey, const Target& target, const DetectOptions& options,
                  bool dark, std::vector<cv::Point2f>* centres) {
  cv::SimpleBlobDetector::Params params;
  params.blobColor = dark ? 0 : 255;
  params.filterByArea = true;
  params.minArea = static_cast<float>(options.min_circle_area_px2);
  params.maxArea =
      static_cast<float>(options.max_circle_area_px2 > 0
                             ? options.max_circle_area_px2
                             : static_cast<double>(grey.cols) * grey.rows / target.num_points());
  const cv::Ptr<cv::FeatureDetector> detector = cv::SimpleBlobDetector::create(params);
  int flags = target.type == TargetType::kSymmetricCircles ? cv::CALIB_CB_SYMMETRIC_GRID
                                                           : cv::CALIB_CB_ASYMMETRIC_GRID;
  if (options.circle_clustering) flags |= cv::CALIB_CB_CLUSTERING;
  return cv::findCirclesGrid(grey, cv::Size(target.cols, target.rows), *centres, flags, detector);
}

}  // namespace

void DetectOptions::validate(const std::string& where) const {
  require(std::isfinite(prior_sigma_px) && prior_sigma_px > 0, where,
          "prior_sigma_px must be finite and > 0, got " + format_number(prior_sigma_px));
  require(subpix_half_window_px >= 2, where,
          "subpix_half_window_px must be >= 2, got " + std::to_string(subpix_half_window_px));
  require(std::isfinite(min_circle_area_px2) && min_circle_area_px2 >= 1, where,
          "min_circle_area_px2 must be >= 1, got " + format_number(min_circle_area_px2));
  require(std::isfinite(max_circle_area_px2) &&
              (max_circle_area_px2 <= 0 || max_circle_area_px2 > min_circle_area_px2),
          where,
          "max_circle_area_px2 must be <= 0 (automatic) or > min_circle_area_px2, got " +
              format_number(max_circle_area_px2));
}

TargetDetection detect_target(const cv::Mat& grey, const Target& target,
                              const std::string& image_name, const DetectOptions& options) {
  options.validate("detect options");
  target.validate("target '" + target.id + "'");
  if (grey.empty()) throw InputError(image_name + ": empty image");
  if (grey.type() != CV_8UC1)
    throw InputError(image_name +
                     ": target detection needs an 8-bit grey image (CV_8UC1), got "
                     "OpenCV type " +
                     std::to_string(grey.type()));

  TargetDetection d;
  d.image_name = image_name;
  d.image_width = grey.cols;
  d.image_height = grey.rows;
  d.sigma_px = options.prior_sigma_px;

  std::vector<cv::Point2f> points;
  bool found = false;
  try {
    if (target.type == TargetType::kChessboard) {
      found = find_chessboard(grey, cv::Size(target.cols, target.rows), options, &points);
    } else {
      const CirclePolarity pol = options.circle_polarity;
      if (pol == CirclePolarity::kAuto || pol == CirclePolarity::kDark)
        found = find_circles(grey, target, options, true, &points);
      if (!found && (pol == CirclePolarity::kAuto || pol == CirclePolarity::kLight))
        found = find_circles(grey, target, options, false, &points);
    }
  } catch (const cv::Exception& e) {
    // OpenCV reports some degenerate images by exception; for the caller it is "not found".
    found = false;
    d.message =
        image_name + ": OpenCV failed while detecting target '" + target.id + "': " + e.what();
  }
  if (found && static_cast<int>(points.size()) != target.num_points()) found = false;
  if (!found) {
    if (d.message.empty())
      d.message = image_name + ": target '" + target.id + "' (" + to_string(target.type) + " " +
                  std::to_string(target.rows) + "x" + std::to_string(target.cols) + ") not found";
    return d;
  }
  d.found = true;
  d.image_points_px = to_eigen(points);
  return d;
}

TargetDetection detect_target_in_file(const std::string& path, const Target& target,
                                      const DetectOptions& options) {
  const std::string bytes = read_file(path);  // IoError if unreadable
  const std::vector<uchar> buffer(bytes.begin(), bytes.end());
  cv::Mat grey;
  try {
    grey = cv::imdecode(buffer, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    throw IoError(path + ": cannot decode image: " + e.what());
  }
  if (grey.empty()) throw IoError(path + ": cannot decode image (unknown or corrupt format)");
  TargetDetection d = detect_target(grey, target, path, options);
  d.image_sha256 = sha256_hex(bytes);
  return d;
}

}  // namespace tracemet
