#include "evaluate/deviation_map.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/file_util.h"

namespace tracemet {

using Eigen::Vector3d;

void DeviationMapOptions::validate() const {
  const std::string c = "deviation map options";
  require(width_px >= 100 && width_px <= 10000, c, "width_px must be in [100, 10000]");
  require(max_height_px >= 100 && max_height_px <= 10000, c,
          "max_height_px must be in [100, 10000]");
  require(std::isfinite(range_mm), c, "range_mm must be finite");
  if (view_direction)
    require(view_direction->allFinite() && view_direction->norm() > 0.0, c,
            "view_direction must be finite and non-zero");
  require(point_radius_px <= 50, c, "point_radius_px must be <= 50");
}

Eigen::Vector3i deviation_colour_bgr(double t) {
  // ColorBrewer RdBu (5 classes), negative = blue, positive = red; RGB.
  static const double stops[5][3] = {
      {33, 102, 172}, {103, 169, 207}, {247, 247, 247}, {239, 138, 98}, {178, 24, 43}};
  const double x = (std::clamp(std::isfinite(t) ? t : 0.0, -1.0, 1.0) + 1.0) * 2.0;  // [0, 4]
  const int k = std::min(3, static_cast<int>(x));
  const double f = x - k;
  Eigen::Vector3i bgr;
  for (int c = 0; c < 3; ++c)
    bgr[2 - c] = static_cast<int>(std::lround((1 - f) * stops[k][c] + f * stops[k + 1][c]));
  return bgr;
}

namespace {

std::string format_mm(double v) {
  char buf[32];
  const double a = std::abs(v);
  std::snprintf(buf, sizeof buf, a >= 1.0 ? "%+.2f" : (a >= 0.01 || a == 0.0 ? "%+.3f" : "%+.1e"), v);
  return a == 0.0 ? std::string("0") : std::string(buf);
}

}  // namespace

std::string render_deviation_map_png(const std::vector<Vector3d>& points,
                                     const std::vector<double>& deviation_mm,
                                     const DeviationMapOptions& options) {
  options.validate();
  if (points.size() != deviation_mm.size())
    throw InputError("deviation map: " + std::to_string(points.size()) + " points but " +
                     std::to_string(deviation_mm.size()) + " deviations");
  std::vector<std::size_t> finite;
  for (std::size_t i = 0; i < points.size(); ++i)
    if (points[i].allFinite()) finite.push_back(i);
  if (finite.empty()) throw InputError("deviation map: no finite point");

  // View frame: e3 along the view direction, (e1, e2) the image axes.
  Vector3d mean = Vector3d::Zero();
  for (std::size_t i : finite) mean += points[i];
  mean /= static_cast<double>(finite.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (std::size_t i : finite) scatter += (points[i] - mean) * (points[i] - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  Vector3d e3 = options.view_direction ? options.view_direction->normalized()
                                       : Vector3d(-eig.eigenvectors().col(0));
  Vector3d e1 = eig.eigenvectors().col(2);  // the longest extent runs across the image
  e1 = (e1 - e1.dot(e3) * e3);
  if (e1.norm() < 1e-6) e1 = e3.unitOrthogonal();
  e1.normalize();
  const Vector3d e2 = e3.cross(e1);  // image down = e2, so (e1, e2, e3) is right-handed

  double umin = 1e300, umax = -1e300, vmin = 1e300, vmax = -1e300;
  for (std::size_t i : finite) {
    const double u = e1.dot(points[i]), v = e2.dot(points[i]);
    umin = std::min(umin, u);
    umax = std::max(umax, u);
    vmin = std::min(vmin, v);
    vmax = std::max(vmax, v);
  }
  const double span_u = std::max(umax - umin, 1e-9), span_v = std::max(vmax - vmin, 1e-9);
  const int margin = 20;
  double scale = (options.width_px - 2 * margin) / span_u;  // px per mm
  if (span_v * scale > options.max_height_px - 2 * margin)
    scale = (options.max_height_px - 2 * margin) / span_v;
  const int plot_w = static_cast<int>(std::ceil(span_u * scale)) + 2 * margin;
  const int plot_h = static_cast<int>(std::ceil(span_v * scale)) + 2 * margin + 30;
  const int legend_w = 190;
  cv::Mat image(std::max(plot_h, 360), plot_w + legend_w, CV_8UC3, cv::Scalar(255, 255, 255));

  double range = options.range_mm;
  if (range <= 0.0) {
    std::vector<double> a;
    for (std::size_t i : finite)
      if (std::isfinite(deviation_mm[i])) a.push_back(std::abs(deviation_mm[i]));
    if (!a.empty()) {
      const auto k = static_cast<std::size_t>(0.99 * static_cast<double>(a.size() - 1));
      std::nth_element(a.begin(), a.begin() + static_cast<std::ptrdiff_t>(k), a.end());
      range = a[k];
    }
    if (!(range > 0.0)) range = 1e-3;
  }
  // Disc radius: points of a scan cover its projected area about uniformly.
  int radius = options.point_radius_px;
  if (radius <= 0) {
    const double px_per_point = span_u * span_v * scale * scale / static_cast<double>(finite.size());
    radius = std::clamp(static_cast<int>(std::ceil(0.75 * std::sqrt(px_per_point))), 1, 8);
  }
  // Far points first, so that nearer ones are drawn over them.
  std::vector<std::size_t> order = finite;
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return e3.dot(points[a]) > e3.dot(points[b]); });
  for (std::size_t i : order) {
    const cv::Point at(margin + static_cast<int>(std::lround((e1.dot(points[i]) - umin) * scale)),
                       margin + 30 + static_cast<int>(std::lround((e2.dot(points[i]) - vmin) * scale)));
    const double d = deviation_mm[i];
    const Eigen::Vector3i c = std::isfinite(d) ? deviation_colour_bgr(d / range)
                                               : Eigen::Vector3i(160, 160, 160);
    cv::circle(image, at, radius, cv::Scalar(c[0], c[1], c[2]), cv::FILLED, cv::LINE_8);
  }
  const cv::Scalar black(0, 0, 0);
  if (!options.title.empty())
    cv::putText(image, options.title, {margin, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.55, black, 1,
                cv::LINE_AA);
  // Scale bar (10^k mm closest to a fifth of the plot width).
  const double bar_mm = std::pow(10.0, std::floor(std::log10(span_u / 5.0)));
  const int bar_px = static_cast<int>(std::lround(bar_mm * scale));
  const int by = image.rows - 12;
  cv::line(image, {margin, by}, {margin + bar_px, by}, black, 2);
  char bar_label[32];
  std::snprintf(bar_label, sizeof bar_label, "%g mm", bar_mm);
  cv::putText(image, bar_label, {margin + bar_px + 6, by + 4},
              cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);

  // Colour bar: +range at the top, −range at the bottom.
  const int bx = plot_w + 20, bw = 28, top = 50, height = std::max(200, image.rows - 110);
  for (int y = 0; y < height; ++y) {
    const Eigen::Vector3i c = deviation_colour_bgr(1.0 - 2.0 * y / (height - 1.0));
    cv::line(image, {bx, top + y}, {bx + bw, top + y}, cv::Scalar(c[0], c[1], c[2]));
  }
  cv::rectangle(image, {bx, top}, {bx + bw, top + height}, black, 1);
  for (int k = 0; k <= 4; ++k) {
    const int y = top + static_cast<int>(std::lround(k * (height - 1) / 4.0));
    cv::line(image, {bx + bw, y}, {bx + bw + 5, y}, black, 1);
    cv::putText(image, format_mm(range * (1.0 - k / 2.0)), {bx + bw + 9, y + 5},
                cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
  }
  cv::putText(image, "deviation, mm", {bx - 8, top - 26}, cv::FONT_HERSHEY_SIMPLEX, 0.5, black, 1,
              cv::LINE_AA);
  cv::putText(image, "+ outside material", {bx - 8, top - 10}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
              black, 1, cv::LINE_AA);
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", image, png)) throw Error("internal: PNG encoding failed");
  return std::string(png.begin(), png.end());
}

void write_deviation_map(const std::string& path, const std::vector<Vector3d>& points,
                         const std::vector<double>& deviation_mm,
                         const DeviationMapOptions& options) {
  write_file_atomic(path, render_deviation_map_png(points, deviation_mm, options));
}

}  // namespace tracemet
