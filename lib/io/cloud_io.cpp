#include "io/cloud_io.h"

#include "core/error.h"
#include "core/file_util.h"
#include "geometry/triangle_mesh.h"
#include "io/cloud_formats.h"
#include "io/ply.h"
#include "io/ply_format.h"

namespace tracemet {

void CloudReadOptions::validate() const { units.validate("cloud read options"); }

Json to_json(const CloudSummary& s) {
  return {{"status", s.status},
          {"source", s.source},
          {"format", s.format},
          {"units", unit_name(s.units)},
          {"points", s.points},
          {"dropped_points", s.dropped_points},
          {"extent_mm", {s.extent_mm.x(), s.extent_mm.y(), s.extent_mm.z()}},
          {"warnings", s.warnings}};
}

CloudFormat cloud_format_from_path(const std::string& path) {
  const std::string ext = lowercase_extension(path);
  if (ext == ".ply") return CloudFormat::kPly;
  if (ext == ".pcd") return CloudFormat::kPcd;
  if (ext == ".xyz") return CloudFormat::kXyz;
  throw InputError(path + ": unknown point-cloud format '" + ext +
                   "' (expected .ply, .pcd or .xyz)");
}

PointCloud parse_cloud(const std::string& bytes, const std::string& name, CloudFormat format,
                       const CloudReadOptions& options, CloudSummary* summary) {
  options.validate();
  cloud_formats::ParsedCloud parsed;
  switch (format) {
    case CloudFormat::kPly:
      parsed.cloud = parse_ply_cloud(bytes, name);
      // The header again, for its encoding only (cheap next to the data).
      parsed.format = ply::encoding_name(ply::parse_header(bytes, name).encoding) + " PLY";
      break;
    case CloudFormat::kPcd:
      parsed = cloud_formats::parse_pcd(bytes, name);
      break;
    case CloudFormat::kXyz:
      parsed = cloud_formats::parse_xyz(bytes, name);
      break;
  }
  PointCloud& cloud = parsed.cloud;
  if (cloud.xyz.empty())
    throw InputError(name + ": empty cloud: the " + parsed.format + " file has no points");
  const double scale = mm_per_unit(options.units.unit);
  if (scale != 1.0) {
    for (auto& p : cloud.xyz) p *= scale;
    // Covariances are in length²: they scale with the square.
    const auto s2 = static_cast<float>(scale * scale);
    for (auto& c : cloud.covariance_mm2)
      for (float& t : c) t *= s2;
    for (auto& c : cloud.total_covariance_mm2)
      for (float& t : c) t *= s2;
  }
  CloudSummary s;
  s.source = name;
  s.format = parsed.format;
  s.units = options.units.unit;
  s.points = cloud.size();
  s.dropped_points = parsed.dropped_points;
  s.extent_mm = bounding_box(cloud.xyz).sizes();
  s.warnings = std::move(parsed.warnings);
  if (auto w = options.units.extent_warning(s.extent_mm.maxCoeff(), name)) s.warnings.push_back(*w);
  s.status = "ok";
  if (summary) *summary = std::move(s);
  return std::move(parsed.cloud);
}

PointCloud read_cloud(const std::string& path, const CloudReadOptions& options,
                      CloudSummary* summary) {
  const CloudFormat format = cloud_format_from_path(path);
  return parse_cloud(read_file(path), path, format, options, summary);
}

}  // namespace tracemet
