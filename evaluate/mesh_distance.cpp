#include "evaluate/mesh_distance.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <utility>

#include "core/error.h"
#include "evaluate/triangle_tree.h"

namespace tracemet {

using Eigen::Vector3d;

void MeshDistanceOptions::validate() const {
  const std::string c = "mesh distance options";
  require(std::isfinite(band_mm), c, "band_mm must be finite");
  require(std::isfinite(cell_mm), c, "cell_mm must be finite");
  require(max_cells >= 1, c, "max_cells must be >= 1");
}

TrianglePoint closest_point_on_triangle(const Vector3d& p, const Vector3d& a, const Vector3d& b,
                                        const Vector3d& c) {
  // Ericson, Real-Time Collision Detection, 5.1.5: Voronoi regions of the vertices, then of the
  // edges, else the face.
  const Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return {a, SurfaceFeature::kVertex, 0};
  const Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return {b, SurfaceFeature::kVertex, 1};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double v = d1 / (d1 - d3);
    return {a + v * ab, SurfaceFeature::kEdge, 0};
  }
  const Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return {c, SurfaceFeature::kVertex, 2};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double w = d2 / (d2 - d6);
    return {a + w * ac, SurfaceFeature::kEdge, 2};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {b + w * (c - b), SurfaceFeature::kEdge, 1};
  }
  const double denom = 1.0 / (va + vb + vc);
  return {a + ab * (vb * denom) + ac * (vc * denom), SurfaceFeature::kFace, 0};
}

namespace {

using Triangle = std::array<Vector3d, 3>;

// Separating-axis test of a triangle against an axis-aligned box (Akenine-Möller 2001): the
// three box axes, the triangle normal and the nine edge × axis cross products.
bool triangle_overlaps_box(const Triangle& t, const Vector3d& centre, const Vector3d& half) {
  const Vector3d v0 = t[0] - centre, v1 = t[1] - centre, v2 = t[2] - centre;
  for (int k = 0; k < 3; ++k) {
    const double lo = std::min({v0[k], v1[k], v2[k]}), hi = std::max({v0[k], v1[k], v2[k]});
    if (lo > half[k] || hi < -half[k]) return false;
  }
  const Vector3d e[3] = {v1 - v0, v2 - v1, v0 - v2};
  const Vector3d n = e[0].cross(e[1]);
  const double r = half.dot(n.cwiseAbs());
  if (std::abs(n.dot(v0)) > r) return false;
  for (const Vector3d& edge : e) {
    for (int k = 0; k < 3; ++k) {
      const Vector3d axis = Vector3d::Unit(k).cross(edge);
      const double p0 = axis.dot(v0), p1 = axis.dot(v1), p2 = axis.dot(v2);
      const double rad = half.dot(axis.cwiseAbs());
      if (std::min({p0, p1, p2}) > rad || std::max({p0, p1, p2}) < -rad) return false;
    }
  }
  return true;
}

}  // namespace

struct MeshDistance::Impl {
  TriangleMesh mesh;
  MeshDistanceOptions options;
  MeshDistanceSummary summary;
  // Non-degenerate faces only, in this order (the tree's and the grid's indices).
  std::vector<int> face_of;                 // -> index into mesh.faces
  std::vector<Triangle> triangles;
  std::vector<Vector3d> face_normal;        // unit, outward if the mesh is oriented outward
  std::vector<std::array<Vector3d, 3>> edge_normal;    // ab, bc, ca
  std::vector<std::array<Vector3d, 3>> vertex_normal;  // a, b, c
  std::unique_ptr<detail::TriangleTree> tree;
  // Grid: cell (i, j, k) covers origin + h·[i, i+1) × ...; its triangles are
  // cell_faces[cell_start[c] .. cell_start[c + 1]) with c = i + nx (j + ny k).
  Vector3d origin = Vector3d::Zero();
  double cell = 1.0, inv_cell = 1.0, band = 0.0, band2 = 0.0;
  Eigen::Vector3i dims = Eigen::Vector3i::Zero();
  std::vector<std::uint32_t> cell_start;
  std::vector<std::int32_t> cell_faces;
  mutable std::atomic<std::size_t> grid_hits{0}, tree_hits{0};

  SurfacePoint finish(const Vector3d& p, int t, const TrianglePoint& tp) const {
    SurfacePoint s;
    s.point = tp.point;
    s.face = face_of[t];
    s.feature = tp.feature;
    s.face_normal = face_normal[t];
    switch (tp.feature) {
      case SurfaceFeature::kFace: s.normal = face_normal[t]; break;
      case SurfaceFeature::kEdge: s.normal = edge_normal[t][tp.index]; break;
      case SurfaceFeature::kVertex: s.normal = vertex_normal[t][tp.index]; break;
    }
    const Vector3d d = p - tp.point;
    s.distance_mm = d.norm();
    s.signed_distance_mm = d.dot(s.normal) < 0.0 ? -s.distance_mm : s.distance_mm;
    return s;
  }

  SurfacePoint by_tree(const Vector3d& p) const {
    const int t = tree->nearest_triangle(p);
    const Triangle& tri = triangles[t];
    return finish(p, t, closest_point_on_triangle(p, tri[0], tri[1], tri[2]));
  }

  void build_normals();
  void build_grid();
};

void MeshDistance::Impl::build_normals() {
  const std::size_t n = triangles.size();
  face_normal.resize(n);
  for (std::size_t t = 0; t < n; ++t) {
    const Triangle& tri = triangles[t];
    face_normal[t] = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalized();
  }
  // Edge pseudo-normal: the sum of the normals of the (two) faces on the edge. Boundary and
  // non-manifold edges, and edges whose two normals cancel (a fold or inconsistent
  // orientation), fall back to the face's own normal.
  std::map<std::pair<int, int>, std::vector<int>> faces_on_edge;
  for (std::size_t t = 0; t < n; ++t) {
    const auto& f = mesh.faces[face_of[t]];
    for (int e = 0; e < 3; ++e) {
      const int i = f[e], j = f[(e + 1) % 3];
      faces_on_edge[{std::min(i, j), std::max(i, j)}].push_back(static_cast<int>(t));
    }
  }
  edge_normal.resize(n);
  for (std::size_t t = 0; t < n; ++t) {
    const auto& f = mesh.faces[face_of[t]];
    for (int e = 0; e < 3; ++e) {
      const int i = f[e], j = f[(e + 1) % 3];
      const auto& on = faces_on_edge[{std::min(i, j), std::max(i, j)}];
      Vector3d sum = face_normal[t];
      if (on.size() == 2) sum = face_normal[on[0]] + face_normal[on[1]];
      edge_normal[t][e] = sum.norm() > 1e-12 ? sum.normalized() : face_normal[t];
    }
  }
  // Vertex pseudo-normal: the sum of the incident face normals weighted by the face's angle at
  // the vertex.
  std::vector<Vector3d> at_vertex(mesh.vertices.size(), Vector3d::Zero());
  for (std::size_t t = 0; t < n; ++t) {
    const auto& f = mesh.faces[face_of[t]];
    for (int k = 0; k < 3; ++k) {
      const Vector3d& p = mesh.vertices[f[k]];
      const Vector3d u = (mesh.vertices[f[(k + 1) % 3]] - p).normalized();
      const Vector3d v = (mesh.vertices[f[(k + 2) % 3]] - p).normalized();
      const double angle = std::acos(std::clamp(u.dot(v), -1.0, 1.0));
      at_vertex[f[k]] += angle * face_normal[t];
    }
  }
  vertex_normal.resize(n);
  for (std::size_t t = 0; t < n; ++t) {
    const auto& f = mesh.faces[face_of[t]];
    for (int k = 0; k < 3; ++k) {
      const Vector3d& sum = at_vertex[f[k]];
      vertex_normal[t][k] = sum.norm() > 1e-12 ? sum.normalized() : face_normal[t];
    }
  }
}

void MeshDistance::Impl::build_grid() {
  double edge_sum = 0.0;
  Eigen::AlignedBox3d box;
  for (const Triangle& t : triangles) {
    edge_sum += (t[1] - t[0]).norm() + (t[2] - t[1]).norm() + (t[0] - t[2]).norm();
    for (const Vector3d& v : t) box.extend(v);
  }
  const double mean_edge = edge_sum / (3.0 * static_cast<double>(triangles.size()));
  summary.mean_edge_mm = mean_edge;
  band = options.band_mm > 0.0 ? options.band_mm : 0.5 * mean_edge;
  cell = options.cell_mm > 0.0 ? options.cell_mm : mean_edge;
  origin = box.min() - Vector3d::Constant(band);
  const Vector3d size = box.sizes() + Vector3d::Constant(2.0 * band);
  auto cells_for = [&](double h) {
    return Eigen::Vector3i(std::max(1, static_cast<int>(std::ceil(size.x() / h))),
                           std::max(1, static_cast<int>(std::ceil(size.y() / h))),
                           std::max(1, static_cast<int>(std::ceil(size.z() / h))));
  };
  auto count = [](const Eigen::Vector3i& d) {
    return static_cast<double>(d.x()) * d.y() * d.z();
  };
  dims = cells_for(cell);
  while (count(dims) > static_cast<double>(options.max_cells)) {
    cell *= 1.01 * std::cbrt(count(dims) / static_cast<double>(options.max_cells));
    dims = cells_for(cell);
  }
  inv_cell = 1.0 / cell;
  band2 = band * band;
  summary.band_mm = band;
  summary.cell_mm = cell;
  summary.grid_cells = dims;

  // (cell, triangle) pairs: every cell whose box, grown by the band, the triangle overlaps.
  const Vector3d half = Vector3d::Constant(0.5 * cell + band);
  std::vector<std::pair<std::uint32_t, std::int32_t>> pairs;
  for (std::size_t t = 0; t < triangles.size(); ++t) {
    const Triangle& tri = triangles[t];
    Eigen::AlignedBox3d tb;
    for (const Vector3d& v : tri) tb.extend(v);
    Eigen::Vector3i lo, hi;
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::clamp(static_cast<int>(std::floor((tb.min()[k] - band - origin[k]) * inv_cell)),
                         0, dims[k] - 1);
      hi[k] = std::clamp(static_cast<int>(std::floor((tb.max()[k] + band - origin[k]) * inv_cell)),
                         0, dims[k] - 1);
    }
    for (int k = lo.z(); k <= hi.z(); ++k)
      for (int j = lo.y(); j <= hi.y(); ++j)
        for (int i = lo.x(); i <= hi.x(); ++i) {
          const Vector3d centre = origin + cell * Vector3d(i + 0.5, j + 0.5, k + 0.5);
          if (!triangle_overlaps_box(tri, centre, half)) continue;
          const auto c = static_cast<std::uint32_t>(
              i + static_cast<std::int64_t>(dims.x()) * (j + static_cast<std::int64_t>(dims.y()) * k));
          pairs.emplace_back(c, static_cast<std::int32_t>(t));
        }
  }
  const std::size_t ncells = static_cast<std::size_t>(count(dims));
  cell_start.assign(ncells + 1, 0);
  for (const auto& pr : pairs) ++cell_start[pr.first + 1];
  for (std::size_t c = 0; c < ncells; ++c) cell_start[c + 1] += cell_start[c];
  cell_faces.resize(pairs.size());
  std::vector<std::uint32_t> next(cell_start.begin(), cell_start.end() - 1);
  for (const auto& pr : pairs) cell_faces[next[pr.first]++] = pr.second;
  summary.grid_entries = pairs.size();
}

MeshDistance::MeshDistance(const TriangleMesh& mesh, const MeshDistanceOptions& options)
    : impl_(std::make_unique<Impl>()) {
  options.validate();
  Impl& m = *impl_;
  m.mesh = mesh;
  m.options = options;
  const int nv = static_cast<int>(mesh.vertices.size());
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    if (!mesh.vertices[i].allFinite())
      throw InputError("mesh: vertex " + std::to_string(i) + " has a non-finite coordinate");
  }
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    const auto& face = mesh.faces[f];
    for (int k : face) {
      if (k < 0 || k >= nv)
        throw InputError("mesh: face " + std::to_string(f) + " has vertex index " +
                         std::to_string(k) + " out of range (" + std::to_string(nv) +
                         " vertices)");
    }
    const Triangle tri = {mesh.vertices[face[0]], mesh.vertices[face[1]], mesh.vertices[face[2]]};
    const Vector3d n = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
    // Zero area (or below what the normal can be computed from): never the unique closest
    // feature, its edges and vertices belong to the neighbouring faces.
    const double scale = std::max({(tri[1] - tri[0]).squaredNorm(),
                                   (tri[2] - tri[0]).squaredNorm(), 1e-300});
    if (!(n.norm() > 1e-12 * scale)) {
      ++m.summary.degenerate_faces;
      continue;
    }
    m.face_of.push_back(static_cast<int>(f));
    m.triangles.push_back(tri);
  }
  m.summary.faces = mesh.faces.size();
  if (m.triangles.empty())
    throw InputError("mesh: no non-degenerate triangle (" + std::to_string(mesh.faces.size()) +
                     " faces)");
  m.build_normals();
  m.tree = std::make_unique<detail::TriangleTree>(m.triangles);
  if (options.use_grid) m.build_grid();
}

MeshDistance::~MeshDistance() = default;
MeshDistance::MeshDistance(MeshDistance&&) noexcept = default;
MeshDistance& MeshDistance::operator=(MeshDistance&&) noexcept = default;

namespace {
SurfacePoint undefined_surface_point() {
  SurfacePoint s;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  s.point = s.normal = s.face_normal = Vector3d::Constant(nan);
  s.distance_mm = s.signed_distance_mm = nan;
  return s;
}
}  // namespace

SurfacePoint MeshDistance::closest(const Vector3d& p) const {
  const Impl& m = *impl_;
  if (!p.allFinite()) return undefined_surface_point();
  if (m.options.use_grid) {
    const Vector3d g = (p - m.origin) * m.inv_cell;
    if (g.x() >= 0.0 && g.y() >= 0.0 && g.z() >= 0.0 && g.x() < m.dims.x() &&
        g.y() < m.dims.y() && g.z() < m.dims.z()) {
      const auto i = static_cast<std::int64_t>(g.x()), j = static_cast<std::int64_t>(g.y()),
                 k = static_cast<std::int64_t>(g.z());
      const std::size_t c = static_cast<std::size_t>(i + m.dims.x() * (j + m.dims.y() * k));
      double best2 = std::numeric_limits<double>::infinity();
      int best = -1;
      TrianglePoint best_point;
      for (std::uint32_t e = m.cell_start[c]; e < m.cell_start[c + 1]; ++e) {
        const int t = m.cell_faces[e];
        const Triangle& tri = m.triangles[t];
        // A triangle is no closer than its plane: one dot product rejects most candidates.
        const double to_plane = m.face_normal[t].dot(p - tri[0]);
        if (to_plane * to_plane >= best2) continue;
        const TrianglePoint tp = closest_point_on_triangle(p, tri[0], tri[1], tri[2]);
        const double d2 = (p - tp.point).squaredNorm();
        if (d2 < best2) {
          best2 = d2;
          best = t;
          best_point = tp;
        }
      }
      if (best >= 0 && best2 <= m.band2) {
        m.grid_hits.fetch_add(1, std::memory_order_relaxed);
        return m.finish(p, best, best_point);
      }
    }
  }
  m.tree_hits.fetch_add(1, std::memory_order_relaxed);
  return m.by_tree(p);
}

SurfacePoint MeshDistance::closest_by_tree(const Vector3d& p) const {
  return p.allFinite() ? impl_->by_tree(p) : undefined_surface_point();
}

const MeshDistanceSummary& MeshDistance::summary() const { return impl_->summary; }
const TriangleMesh& MeshDistance::mesh() const { return impl_->mesh; }
std::size_t MeshDistance::grid_queries() const { return impl_->grid_hits.load(); }
std::size_t MeshDistance::tree_queries() const { return impl_->tree_hits.load(); }

}  // namespace tracemet
