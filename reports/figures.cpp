#include "reports/figures.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/file_util.h"
#include "io/cloud_io.h"
#include "io/ply.h"
#include "reports/svg_plot.h"

namespace tracemet::reports {

void FigureOptions::validate() const {
  if (max_profile_points < 100)
    throw InputError("FigureOptions.max_profile_points: must be >= 100");
  if (depth_map_width_px < 100)
    throw InputError("FigureOptions.depth_map_width_px: must be >= 100");
}

namespace {

Eigen::Vector3d vec3(const Json& j) {
  if (!j.is_array() || j.size() != 3) return Eigen::Vector3d::Zero();
  return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()};
}

std::string hex_colour(const cv::Vec3b& bgr) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", bgr[2], bgr[1], bgr[0]);
  return buf;
}

// The step profile: every n-th point as (position along the step axis, height above the
// reference level) in µm, the fitted level planes over their central parts and the excluded
// edge bands.
std::string step_profile(const Json& steps, const std::vector<Eigen::Vector3d>& xyz,
                         const FigureOptions& options) {
  const Eigen::Vector3d up = vec3(steps["up"]), axis = vec3(steps["step_axis"]);
  const std::string reference = steps["reference_level"].get<std::string>();
  double ref_offset = 0.0;
  for (const auto& l : steps["levels"])
    if (l["name"] == reference) ref_offset = l["offset_mm"].get<double>();
  SvgSeries points;
  points.kind = SvgSeries::Kind::kPoints;
  points.colour = "#555";
  points.width = 0.9;
  points.opacity = 0.5;
  points.label = "points";
  const std::size_t stride =
      std::max<std::size_t>(1, xyz.size() / static_cast<std::size_t>(options.max_profile_points));
  for (std::size_t i = 0; i < xyz.size(); i += stride) {
    points.x.push_back(axis.dot(xyz[i]));
    points.y.push_back(1e3 * (up.dot(xyz[i]) - ref_offset));
  }
  std::vector<SvgSeries> series;
  for (const auto& l : steps["levels"]) {
    if (!l["axis_start_mm"].is_number()) continue;  // a result from before the extent was kept
    const double s0 = l["axis_start_mm"].get<double>(), w = l["width_mm"].get<double>();
    const double band = l["edge_band_mm"].get<double>();
    const double h = 1e3 * (l["offset_mm"].get<double>() - ref_offset);
    const std::string name = l["name"].get<std::string>();
    const double pad = 4.0;  // µm above and below the plane for the shaded bands
    series.push_back({SvgSeries::Kind::kBand, {s0 + band, s0 + w - band}, {h - pad, h + pad},
                      "#4393c3", name + ": evaluated (central part)", 1.0, 0.18});
    for (const auto& [a, b] : {std::pair{s0, s0 + band}, std::pair{s0 + w - band, s0 + w}})
      series.push_back({SvgSeries::Kind::kBand, {a, b}, {h - pad, h + pad}, "#bbbbbb",
                        name + ": edge band (not evaluated)", 1.0, 0.35});
    series.push_back({SvgSeries::Kind::kLine, {s0 + band, s0 + w - band}, {h, h}, "#b2182b",
                      name, 1.6, 1.0});
  }
  series.push_back(points);
  SvgPlotOptions o;
  o.id = "fig-step-profile";
  o.title = "Step profile: points and fitted level planes (blue: evaluated part, grey: edge bands)";
  o.x_label = "position along the step axis (mm)";
  o.y_label = "height above " + reference + " (µm)";
  o.height_px = 360;
  return svg_plot(series, o);
}

// Heights above a plane, rasterised on cells sized so that most cells get a point, coloured by
// viridis between the 1st and 99th percentiles.
DepthMap depth_map(const std::vector<Eigen::Vector3d>& xyz, Eigen::Vector3d up,
                   Eigen::Vector3d axis, double ref_offset, const std::string& cloud,
                   const FigureOptions& options) {
  DepthMap map;
  map.cloud = cloud;
  if (xyz.size() < 10) return map;
  // A missing or degenerate orientation (zero, non-finite, step axis along up): the LS plane.
  const bool oriented = up.allFinite() && axis.allFinite() && up.norm() > 0.5 &&
                        (axis - axis.dot(up.normalized()) * up.normalized()).norm() > 1e-3;
  if (!oriented) {
    // No step result: the least-squares plane of the points.
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& p : xyz) mean += p;
    mean /= static_cast<double>(xyz.size());
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    for (const auto& p : xyz) scatter += (p - mean) * (p - mean).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
    up = eig.eigenvectors().col(0);
    if (up.z() > 0) up = -up;  // facing the sensor, as the step evaluation orients it
    axis = eig.eigenvectors().col(2);
    ref_offset = up.dot(mean);
  }
  up.normalize();
  axis = (axis - axis.dot(up) * up).normalized();
  const Eigen::Vector3d across = up.cross(axis);
  double a0 = 1e300, a1 = -1e300, b0 = 1e300, b1 = -1e300;
  std::vector<double> heights;
  heights.reserve(xyz.size());
  for (const auto& p : xyz) {
    a0 = std::min(a0, axis.dot(p));
    a1 = std::max(a1, axis.dot(p));
    b0 = std::min(b0, across.dot(p));
    b1 = std::max(b1, across.dot(p));
    heights.push_back(1e3 * (up.dot(p) - ref_offset));
  }
  // About three points per cell: few empty cells inside the data, holes (occlusion) still show.
  // The cell is at least 1/4000 of the larger extent (a nearly collinear cloud stays bounded).
  const double extent = std::max({a1 - a0, b1 - b0, 1e-9});
  const double area = std::max((a1 - a0) * (b1 - b0), 0.0);
  const double cell =
      std::max(std::sqrt(3.0 * area / static_cast<double>(xyz.size())), extent / 4000.0);
  const auto cells = [&](double length) {
    return static_cast<int>(std::clamp(std::ceil(length / cell), 1.0, 4000.0));
  };
  const int cols = cells(a1 - a0), rows = cells(b1 - b0);
  const auto bin = [](double t, int n) {
    return static_cast<int>(std::clamp(std::floor(t), 0.0, static_cast<double>(n - 1)));
  };
  std::vector<double> sorted = heights;
  const auto q = [&](double f) {
    const std::size_t k = static_cast<std::size_t>(f * static_cast<double>(sorted.size() - 1));
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(k), sorted.end());
    return sorted[k];
  };
  map.lo_um = q(0.01);
  map.hi_um = q(0.99);
  if (!(map.hi_um > map.lo_um)) map.hi_um = map.lo_um + 1e-3;
  cv::Mat sum(rows, cols, CV_64F, cv::Scalar(0)), count(rows, cols, CV_32S, cv::Scalar(0));
  for (std::size_t i = 0; i < xyz.size(); ++i) {
    const int c = bin((axis.dot(xyz[i]) - a0) / cell, cols);
    const int r = bin((b1 - across.dot(xyz[i])) / cell, rows);
    sum.at<double>(r, c) += heights[i];
    count.at<int>(r, c) += 1;
  }
  cv::Mat level(rows, cols, CV_8U, cv::Scalar(0)), empty(rows, cols, CV_8U, cv::Scalar(0));
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const int n = count.at<int>(r, c);
      if (n == 0) {
        empty.at<std::uint8_t>(r, c) = 255;
        continue;
      }
      const double t = (sum.at<double>(r, c) / n - map.lo_um) / (map.hi_um - map.lo_um);
      level.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(std::lround(255.0 * std::clamp(t, 0.0, 1.0)));
    }
  cv::Mat colour;
  cv::applyColorMap(level, colour, cv::COLORMAP_VIRIDIS);
  colour.setTo(cv::Scalar(235, 235, 235), empty);  // no data: light grey
  // Fit into width × 2/3 width, keeping the aspect ratio (a long scan is not drawn metres high).
  const double scale = std::min(static_cast<double>(options.depth_map_width_px) / cols,
                                2.0 / 3.0 * options.depth_map_width_px / rows);
  cv::Mat shown;
  cv::resize(colour, shown,
             cv::Size(std::max(1, static_cast<int>(std::lround(cols * scale))),
                      std::max(1, static_cast<int>(std::lround(rows * scale)))),
             0, 0, cv::INTER_NEAREST);
  std::vector<std::uint8_t> bytes;
  if (!cv::imencode(".png", shown, bytes)) throw IoError("depth map: PNG encoding failed");
  map.png.assign(bytes.begin(), bytes.end());
  map.pixel_mm = cell;
  cv::Mat ramp(1, 9, CV_8U);
  for (int i = 0; i < 9; ++i) ramp.at<std::uint8_t>(0, i) = static_cast<std::uint8_t>(i * 255 / 8);
  cv::Mat ramp_colour;
  cv::applyColorMap(ramp, ramp_colour, cv::COLORMAP_VIRIDIS);
  for (int i = 0; i < 9; ++i) map.stops.push_back(hex_colour(ramp_colour.at<cv::Vec3b>(0, i)));
  return map;
}

}  // namespace

ReportFigures make_figures(const Json& report, const FigureOptions& options) {
  options.validate();
  ReportFigures figures;
  const Json& results = report.at("results");
  const Json& steps = results.at("steps");
  const Json& flatness = results.at("flatness");
  const Json& deviation = results.at("deviation");
  std::string cloud_path;
  if (!steps.is_null()) cloud_path = steps.at("cloud").get<std::string>();
  else if (!flatness.is_null()) cloud_path = flatness.at("cloud").get<std::string>();
  else if (!deviation.is_null()) cloud_path = deviation.at("cloud").get<std::string>();
  if (!cloud_path.empty()) {
    // Positions only: the figures need no covariances (and a PLY is read ~20x faster so).
    PointCloud cloud;
    if (lowercase_extension(cloud_path) == ".ply") cloud.xyz = read_ply_positions(cloud_path);
    else cloud = read_cloud(cloud_path);
    Eigen::Vector3d up = Eigen::Vector3d::Zero(), axis = Eigen::Vector3d::Zero();
    double ref_offset = 0.0;
    if (!steps.is_null()) {
      figures.step_profile_svg = step_profile(steps, cloud.xyz, options);
      up = vec3(steps["up"]);
      axis = vec3(steps["step_axis"]);
      for (const auto& l : steps["levels"])
        if (l["name"] == steps["reference_level"]) ref_offset = l["offset_mm"].get<double>();
    }
    figures.depth_map = depth_map(cloud.xyz, up, axis, ref_offset, cloud_path, options);
  }
  if (!deviation.is_null() && deviation.at("deviation_map").is_object())
    figures.deviation_map_png = read_file(deviation["deviation_map"]["file"].get<std::string>());
  return figures;
}

}  // namespace tracemet::reports
