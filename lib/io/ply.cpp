#include "io/ply.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/error.h"
#include "core/file_util.h"
#include "io/byte_order.h"
#include "io/ply_format.h"

namespace tracemet {
namespace {

const char* const kCovarianceNames[6] = {"cxx", "cxy", "cxz", "cyy", "cyz", "czz"};

}  // namespace

std::string encode_ply(const PointCloud& cloud, const std::vector<std::string>& comments) {
  const bool extras = cloud.has_image_extras() && cloud.u.size() == cloud.size() &&
                      cloud.v.size() == cloud.size() && cloud.sigma_px.size() == cloud.size();
  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\n";
  for (const auto& c : comments) header << "comment " << c << "\n";
  header << "element vertex " << cloud.size() << "\n"
         << "property double x\nproperty double y\nproperty double z\n";
  if (extras)
    header << "property int frame\nproperty float u\nproperty float v\nproperty float sigma_px\n";
  const bool covariance = cloud.has_covariance();
  const bool total = cloud.has_total_covariance();
  if (covariance)
    for (const char* n : kCovarianceNames) header << "property float " << n << "\n";
  if (total)
    for (const char* n : kCovarianceNames) header << "property float " << n << "_total\n";
  header << "end_header\n";
  std::string out = header.str();
  out.reserve(out.size() + cloud.size() * (24 + (extras ? 16 : 0) + (covariance ? 24 : 0) +
                                           (total ? 24 : 0)));
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    append_le(out, cloud.xyz[i].x());
    append_le(out, cloud.xyz[i].y());
    append_le(out, cloud.xyz[i].z());
    if (extras) {
      append_le(out, cloud.frame[i]);
      append_le(out, cloud.u[i]);
      append_le(out, cloud.v[i]);
      append_le(out, cloud.sigma_px[i]);
    }
    if (covariance)
      for (float c : cloud.covariance_mm2[i]) append_le(out, c);
    if (total)
      for (float c : cloud.total_covariance_mm2[i]) append_le(out, c);
  }
  return out;
}

void write_ply(const std::string& path, const PointCloud& cloud,
               const std::vector<std::string>& comments) {
  write_file_atomic(path, encode_ply(cloud, comments));
}

PointCloud parse_ply_cloud(const std::string& bytes, const std::string& name) {
  const ply::Header header = ply::parse_header(bytes, name);
  ply::DataReader reader(bytes, header, name);
  PointCloud cloud;
  bool have_vertex = false;
  std::vector<double> values;
  std::vector<double> unused_list;
  for (const ply::Element& e : header.elements) {
    const bool is_vertex = e.name == "vertex";
    const int ix = e.property_index("x"), iy = e.property_index("y"), iz = e.property_index("z");
    const int iframe = e.property_index("frame"), iu = e.property_index("u"),
              iv = e.property_index("v"), isig = e.property_index("sigma_px");
    int icov[6], itotal[6];
    for (int t = 0; t < 6; ++t) {
      icov[t] = e.property_index(kCovarianceNames[t]);
      itotal[t] = e.property_index(std::string(kCovarianceNames[t]) + "_total");
    }
    if (is_vertex) {
      if (ix < 0 || iy < 0 || iz < 0) throw InputError(name + ": vertex element lacks x, y, z");
      have_vertex = true;
      cloud.xyz.resize(e.count);
      if (iframe >= 0 && iu >= 0 && iv >= 0 && isig >= 0) {
        cloud.frame.resize(e.count);
        cloud.u.resize(e.count);
        cloud.v.resize(e.count);
        cloud.sigma_px.resize(e.count);
      }
      auto all_present = [](const int* idx) {
        for (int t = 0; t < 6; ++t)
          if (idx[t] < 0) return false;
        return true;
      };
      if (all_present(icov)) cloud.covariance_mm2.resize(e.count);
      if (all_present(itotal)) cloud.total_covariance_mm2.resize(e.count);
    }
    for (std::size_t i = 0; i < e.count; ++i) {
      reader.read_record(e, i, values, -1, unused_list);
      if (!is_vertex) continue;  // other elements (faces, range_grid, ...) are skipped
      cloud.xyz[i] = Eigen::Vector3d(values[ix], values[iy], values[iz]);
      if (!cloud.xyz[i].allFinite())
        throw InputError(reader.record_context() + ": non-finite coordinate");
      if (!cloud.frame.empty()) {
        if (!(values[iframe] >= 0 && values[iframe] <= 2147483647.0))
          throw InputError(reader.record_context() + ": frame index out of range");
        cloud.frame[i] = static_cast<std::int32_t>(values[iframe]);
        cloud.u[i] = static_cast<float>(values[iu]);
        cloud.v[i] = static_cast<float>(values[iv]);
        cloud.sigma_px[i] = static_cast<float>(values[isig]);
      }
      // Covariance terms: finite, variances (xx, yy, zz = terms 0, 3, 5) non-negative.
      auto read_covariance = [&](const int* idx, std::array<float, 6>& out, const char* which) {
        for (int t = 0; t < 6; ++t) {
          out[t] = static_cast<float>(values[idx[t]]);
          if (!std::isfinite(out[t]) || ((t == 0 || t == 3 || t == 5) && out[t] < 0))
            throw InputError(reader.record_context() + ": " + which + " term " +
                             kCovarianceNames[t] + " is not finite or a negative variance");
        }
      };
      if (!cloud.covariance_mm2.empty())
        read_covariance(icov, cloud.covariance_mm2[i], "covariance");
      if (!cloud.total_covariance_mm2.empty())
        read_covariance(itotal, cloud.total_covariance_mm2[i], "total covariance");
    }
  }
  if (!have_vertex) throw InputError(name + ": PLY has no vertex element");
  return cloud;
}

PointCloud read_ply(const std::string& path) { return parse_ply_cloud(read_file(path), path); }

std::vector<Eigen::Vector3d> parse_ply_positions(const std::string& bytes, const std::string& name) {
  const ply::Header header = ply::parse_header(bytes, name);
  // Fast path: binary, every element before the vertices and the vertices themselves of
  // scalars only, so that every record has one size and the positions one offset.
  bool fixed = header.encoding != ply::Encoding::kAscii;
  std::size_t offset = header.data_offset;
  const ply::Element* vertex = nullptr;
  for (const ply::Element& e : header.elements) {
    std::size_t record = 0;
    for (const ply::Property& p : e.properties) {
      fixed = fixed && !p.is_list;
      record += static_cast<std::size_t>(ply::scalar_size(p.type));
    }
    if (!fixed) break;
    if (e.name == "vertex") {
      vertex = &e;
      break;
    }
    offset += e.count * record;  // fits the file: parse_header checked the counts
  }
  if (!fixed || !vertex) return parse_ply_cloud(bytes, name).xyz;
  std::size_t record = 0, at[3] = {0, 0, 0};
  ply::ScalarType type[3] = {};
  bool found[3] = {false, false, false};  // the first property of each name, as the full reader
  for (const ply::Property& p : vertex->properties) {
    for (int c = 0; c < 3; ++c)
      if (!found[c] && p.name == std::string(1, static_cast<char>('x' + c))) {
        at[c] = record;
        type[c] = p.type;
        found[c] = true;
      }
    record += static_cast<std::size_t>(ply::scalar_size(p.type));
  }
  if (!found[0] || !found[1] || !found[2]) throw InputError(name + ": vertex element lacks x, y, z");
  if (vertex->count > (bytes.size() - offset) / std::max<std::size_t>(record, 1))
    throw InputError(name + ": file is truncated (the vertex records need " +
                     std::to_string(vertex->count * record) + " bytes)");
  std::vector<Eigen::Vector3d> xyz(vertex->count);
  const char* data = bytes.data() + offset;
  for (std::size_t i = 0; i < vertex->count; ++i, data += record) {
    for (int c = 0; c < 3; ++c) xyz[i][c] = ply::decode_scalar(data + at[c], type[c], header.encoding);
    if (!xyz[i].allFinite())
      throw InputError(name + ": byte offset " + std::to_string(data - bytes.data()) + ": vertex " +
                       std::to_string(i) + ": non-finite coordinate");
  }
  return xyz;
}

std::vector<Eigen::Vector3d> read_ply_positions(const std::string& path) {
  return parse_ply_positions(read_file(path), path);
}

}  // namespace tracemet
