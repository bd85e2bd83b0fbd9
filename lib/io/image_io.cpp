#include "io/image_io.h"

#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "core/error.h"
#include "core/file_util.h"

namespace tracemet {

cv::Mat read_grey_png(const std::string& path, const std::string& what) {
  const std::string label = what.empty() ? path : path + " (" + what + ")";
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw IoError(label + ": file is missing");
  // Decode from memory so that a read error and a decode error are told apart.
  const std::string bytes = read_file(path);
  static const unsigned char kPngSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kPngSignature, 8) != 0)
    throw InputError(label + ": not a PNG file");
  const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8UC1,
                       const_cast<char*>(bytes.data()));
  cv::Mat image;
  try {
    image = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw InputError(label + ": corrupt PNG (" + e.what() + ")");
  }
  if (image.empty()) throw InputError(label + ": corrupt or truncated PNG");
  if (image.channels() != 1)
    throw InputError(label + ": expected a single-channel grey image, got " +
                     std::to_string(image.channels()) + " channels");
  if (image.depth() != CV_8U && image.depth() != CV_16U)
    throw InputError(label + ": expected 8- or 16-bit pixels");
  return image;
}

std::string encode_png(const cv::Mat& image) {
  if (image.empty() || image.channels() != 1 ||
      (image.depth() != CV_8U && image.depth() != CV_16U))
    throw Error("internal: encode_png needs a non-empty CV_8UC1 or CV_16UC1 image");
  std::vector<uchar> out;
  // Fixed compression parameters keep the bytes (and so the manifest hashes) reproducible.
  const std::vector<int> params = {cv::IMWRITE_PNG_COMPRESSION, 3, cv::IMWRITE_PNG_STRATEGY,
                                   cv::IMWRITE_PNG_STRATEGY_DEFAULT};
  if (!cv::imencode(".png", image, out, params)) throw Error("internal: PNG encoding failed");
  return std::string(out.begin(), out.end());
}

}  // namespace tracemet
