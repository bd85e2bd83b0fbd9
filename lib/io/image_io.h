// Frame images: 8- or 16-bit single-channel PNG, decoded by OpenCV.
#pragma once

#include <opencv2/core.hpp>
#include <string>

namespace tracemet {

// Reads a grey PNG without conversion (CV_8UC1 or CV_16UC1). Throws IoError when the file is
// missing or unreadable and InputError when it is not a decodable single-channel 8/16-bit
// image; the message names `path` (and `what`, e.g. "frame 12", when given).
[[nodiscard]] cv::Mat read_grey_png(const std::string& path, const std::string& what = "");

// Encodes a CV_8UC1 or CV_16UC1 image as PNG bytes (deterministic for identical pixels).
[[nodiscard]] std::string encode_png(const cv::Mat& image);

}  // namespace tracemet
