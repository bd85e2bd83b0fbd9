#include "evaluate/mesh_distance.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <mutex>
#include <string>
#include <utility>

#include "core/error.h"
#include "evaluate/triangle_tree.h"
#include "geometry/spatial_order.h"

namespace tracemet {

using Eigen::Vector3d;

void MeshDistanceOptions::validate() const {
  const std::string c = "mesh distance options";
  require(std::isfinite(band_mm), c, "band_mm must be finite");
  require(std::isfinite(cell_mm), c, "cell_mm must be finite");
  require(max_cells >= 1 && max_cells <= kMaxGridCells, c,
          "max_cells must be in [1, " + std::to_string(kMaxGridCells) + "]");
  require(max_entries >= 1 && max_entries <= kMaxGridEntries, c,
          "max_entries must be in [1, " + std::to_string(kMaxGridEntries) + "]");
}

namespace {

// A triangle as the queries read it: vertices, unit normal and the Gram entries of its edge
// vectors (ab = b − a, ac = c − a), so that a query needs two dot products before it knows the
// Voronoi region (Ericson's d3..d6 are d1, d2 minus these).
// The centroid and the distance from it to the farthest vertex give a second lower bound of the
// distance, |p − centroid| − radius, that rejects the neighbours of the closest triangle on a
// smooth surface (whose planes pass close to p, so the plane bound keeps them).
struct PreparedTriangle {
  Vector3d a, b, c, normal, centroid;
  double ab_ab, ab_ac, ac_ac, radius;
};

PreparedTriangle prepare(const Vector3d& a, const Vector3d& b, const Vector3d& c) {
  const Vector3d ab = b - a, ac = c - a, m = (a + b + c) / 3.0;
  const double radius = std::sqrt(std::max({(a - m).squaredNorm(), (b - m).squaredNorm(),
                                            (c - m).squaredNorm()}));
  return {a, b, c, ab.cross(ac).normalized(), m, ab.dot(ab), ab.dot(ac), ac.dot(ac), radius};
}

// Ericson, Real-Time Collision Detection, 5.1.5: Voronoi regions of the vertices, then of the
// edges, else the face (with bp = ap − ab and cp = ap − ac, d3..d6 come from d1, d2).
TrianglePoint closest_on(const Vector3d& p, const PreparedTriangle& t) {
  const Vector3d ab = t.b - t.a, ac = t.c - t.a, ap = p - t.a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return {t.a, SurfaceFeature::kVertex, 0};
  const double d3 = d1 - t.ab_ab, d4 = d2 - t.ab_ac;
  if (d3 >= 0.0 && d4 <= d3) return {t.b, SurfaceFeature::kVertex, 1};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double v = d1 / (d1 - d3);
    return {t.a + v * ab, SurfaceFeature::kEdge, 0};
  }
  const double d5 = d1 - t.ab_ac, d6 = d2 - t.ac_ac;
  if (d6 >= 0.0 && d5 <= d6) return {t.c, SurfaceFeature::kVertex, 2};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double w = d2 / (d2 - d6);
    return {t.a + w * ac, SurfaceFeature::kEdge, 2};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {t.b + w * (t.c - t.b), SurfaceFeature::kEdge, 1};
  }
  const double denom = 1.0 / (va + vb + vc);
  return {t.a + ab * (vb * denom) + ac * (vc * denom), SurfaceFeature::kFace, 0};
}

}  // namespace

TrianglePoint closest_point_on_triangle(const Vector3d& p, const Vector3d& a, const Vector3d& b,
                                        const Vector3d& c) {
  return closest_on(p, prepare(a, b, c));
}

namespace {

using Triangle = std::array<Vector3d, 3>;

// Separating-axis test of one triangle against many axis-aligned boxes of the same half-width
// (Akenine-Möller 2001): the triangle normal and the nine edge × box-axis cross products, with
// the triangle's extent along each axis and the box's radius computed once per triangle, so a
// box costs a dot product per axis. The three box axes are the caller's (the cell ranges of
// the triangle's bounding box).
class TriangleBoxTest {
 public:
  TriangleBoxTest(const Triangle& t, double half) {
    const Vector3d e[3] = {t[1] - t[0], t[2] - t[1], t[0] - t[2]};
    axis_[0] = e[0].cross(e[1]);
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) axis_[1 + 3 * j + k] = Vector3d::Unit(k).cross(e[j]);
    for (int a = 0; a < kAxes; ++a) {
      const double p0 = axis_[a].dot(t[0]), p1 = axis_[a].dot(t[1]), p2 = axis_[a].dot(t[2]);
      lo_[a] = std::min({p0, p1, p2});
      hi_[a] = std::max({p0, p1, p2});
      radius_[a] = half * axis_[a].cwiseAbs().sum();
    }
  }
  // Does the triangle meet the box around `centre`? (A zero axis, an edge parallel to a box
  // axis, never separates.)
  bool overlaps(const Vector3d& centre) const {
    for (int a = 0; a < kAxes; ++a) {
      const double c = axis_[a].dot(centre);
      if (lo_[a] - c > radius_[a] || hi_[a] - c < -radius_[a]) return false;
    }
    return true;
  }

 private:
  static constexpr int kAxes = 10;
  Vector3d axis_[kAxes];
  double lo_[kAxes], hi_[kAxes], radius_[kAxes];
};

}  // namespace

// A triangle counts as degenerate (skipped) when |ab × ac| <= kDegenerateSineRatio ·
// max(|ab|², |ac|²), i.e. its height over the longer of ab, ac is below 1e-12 of that edge: the
// cross product of nearly parallel edges carries a relative rounding error of ~ε/ratio
// (ε = 2.2e-16), so at 1e-12 the normal is good to ~2e-4 rad and below it the normal is noise.
// Such a sliver has no interior that a point could be closest to; its edges and vertices
// belong to its neighbours.
constexpr double kDegenerateSineRatio = 1e-12;
// Pseudo-normal sums shorter than this (sums of unit normals, so dimensionless) cancel: a fold
// or an inconsistent orientation; the face's own normal is used instead.
constexpr double kCancelledNormalSum = 1e-12;

// The default band in mean edge lengths (bench_align BM_ClosestPoint: 0.3 lists ~40 % fewer
// triangles per cell than 0.5 and answers 20 % faster; points beyond it go to the ring search).
constexpr double kDefaultBandEdges = 0.3;

struct MeshDistance::Impl {
  TriangleMesh mesh;
  MeshDistanceOptions options;
  MeshDistanceSummary summary;
  // Non-degenerate faces only, in Morton order of their centroids (so that the triangles of
  // neighbouring cells are near each other in memory); the tree's and the grid's indices.
  std::vector<int> face_of;                            // -> index into mesh.faces
  std::vector<PreparedTriangle> prepared;              // vertices, normal, query data
  std::vector<std::array<Vector3d, 3>> edge_normal;    // ab, bc, ca
  std::vector<std::array<Vector3d, 3>> vertex_normal;  // a, b, c
  // Built on the first query that needs it (std::call_once: concurrent const queries are safe).
  mutable std::unique_ptr<detail::TriangleTree> tree;
  mutable std::once_flag tree_once;
  mutable std::atomic<bool> tree_ready{false};
  // Grid: cell (i, j, k) covers origin + h·[i, i+1) × ...; its triangles are
  // cell_faces[cell_start[c] .. cell_start[c + 1]) with c = i + nx (j + ny k).
  bool grid = false;
  Vector3d origin = Vector3d::Zero();
  double cell = 1.0, inv_cell = 1.0, band = 0.0, band2 = 0.0;
  Eigen::Vector3i dims = Eigen::Vector3i::Zero();
  std::vector<std::uint32_t> cell_start;
  std::vector<std::int32_t> cell_faces;
  mutable std::atomic<std::size_t> grid_hits{0}, ring_hits{0}, tree_hits{0};

  const Vector3d& face_normal(int t) const { return prepared[t].normal; }

  SurfacePoint finish(const Vector3d& p, int t, const TrianglePoint& tp) const {
    SurfacePoint s;
    s.point = tp.point;
    s.face = face_of[t];
    s.feature = tp.feature;
    s.face_normal = face_normal(t);
    switch (tp.feature) {
      case SurfaceFeature::kFace: s.normal = face_normal(t); break;
      case SurfaceFeature::kEdge: s.normal = edge_normal[t][tp.index]; break;
      case SurfaceFeature::kVertex: s.normal = vertex_normal[t][tp.index]; break;
    }
    const Vector3d d = p - tp.point;
    s.distance_mm = d.norm();
    s.signed_distance_mm = d.dot(s.normal) < 0.0 ? -s.distance_mm : s.distance_mm;
    return s;
  }

  const detail::TriangleTree& the_tree() const {
    std::call_once(tree_once, [this] {
      std::vector<Triangle> triangles;
      triangles.reserve(prepared.size());
      for (const PreparedTriangle& t : prepared) triangles.push_back({t.a, t.b, t.c});
      tree = std::make_unique<detail::TriangleTree>(triangles);
      tree_ready.store(true, std::memory_order_release);
    });
    return *tree;
  }

  SurfacePoint by_tree(const Vector3d& p) const {
    const int t = the_tree().nearest_triangle(p);
    return finish(p, t, closest_on(p, prepared[t]));
  }

  // The nearest of cell c's triangles to p if nearer than sqrt(*best2).
  void scan_cell(std::size_t c, const Vector3d& p, double* best2, int* best,
                 TrianglePoint* best_point) const {
    for (std::uint32_t e = cell_start[c]; e < cell_start[c + 1]; ++e) {
      const int t = cell_faces[e];
      const PreparedTriangle& tri = prepared[t];
      // A triangle is no closer than its plane, nor than its bounding sphere.
      const double to_plane = tri.normal.dot(p - tri.a);
      if (to_plane * to_plane >= *best2) continue;
      const double to_centre = (p - tri.centroid).norm() - tri.radius;
      if (to_centre > 0.0 && to_centre * to_centre >= *best2) continue;
      const TrianglePoint tp = closest_on(p, tri);
      const double d2 = (p - tp.point).squaredNorm();
      if (d2 < *best2) {
        *best2 = d2;
        *best = t;
        *best_point = tp;
      }
    }
  }

  bool by_grid(const Vector3d& p, SurfacePoint* out) const;
  void build_normals();
  void build_grid();
  std::string try_build_grid();
};

void MeshDistance::Impl::build_normals() {
  const std::size_t n = prepared.size();
  // Edge pseudo-normal: the sum of the normals of the (two) faces on the edge. Boundary and
  // non-manifold edges, and edges whose two normals cancel (a fold or inconsistent
  // orientation), fall back to the face's own normal.
  struct EdgeUse {
    int lo, hi, t, e;  // vertex ids (lo < hi), triangle, edge of the triangle
    bool operator<(const EdgeUse& o) const {
      return lo != o.lo ? lo < o.lo : hi != o.hi ? hi < o.hi : t < o.t;
    }
  };
  std::vector<EdgeUse> uses;
  uses.reserve(3 * n);
  for (std::size_t t = 0; t < n; ++t) {
    const auto& f = mesh.faces[face_of[t]];
    for (int e = 0; e < 3; ++e) {
      const int i = f[e], j = f[(e + 1) % 3];
      uses.push_back({std::min(i, j), std::max(i, j), static_cast<int>(t), e});
    }
  }
  std::sort(uses.begin(), uses.end());
  edge_normal.resize(n);
  for (std::size_t u = 0; u < uses.size();) {
    std::size_t v = u;  // [u, v): the uses of one edge
    while (v < uses.size() && uses[v].lo == uses[u].lo && uses[v].hi == uses[u].hi) ++v;
    for (std::size_t k = u; k < v; ++k) {
      const Vector3d& own = face_normal(uses[k].t);
      const Vector3d sum = v - u == 2 ? Vector3d(face_normal(uses[u].t) + face_normal(uses[u + 1].t))
                                      : own;
      edge_normal[uses[k].t][uses[k].e] = sum.norm() > kCancelledNormalSum ? sum.normalized() : own;
    }
    u = v;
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
      at_vertex[f[k]] += angle * face_normal(static_cast<int>(t));
    }
  }
  vertex_normal.resize(n);
  for (std::size_t t = 0; t < n; ++t) {
    const auto& f = mesh.faces[face_of[t]];
    for (int k = 0; k < 3; ++k) {
      const Vector3d& sum = at_vertex[f[k]];
      vertex_normal[t][k] =
          sum.norm() > kCancelledNormalSum ? sum.normalized() : face_normal(static_cast<int>(t));
    }
  }
}

void MeshDistance::Impl::build_grid() {
  const std::string why_not = try_build_grid();
  grid = why_not.empty();
  summary.grid = grid;
  summary.grid_note = why_not;
  if (!grid) {
    // Tree only: release what a partial build left.
    dims.setZero();
    summary.grid_cells.setZero();
    summary.grid_entries = 0;
    std::vector<std::uint32_t>().swap(cell_start);
    std::vector<std::int32_t>().swap(cell_faces);
  }
}

// Builds the grid, or returns why it cannot be built within the options' limits (then every
// query goes to the tree).
std::string MeshDistance::Impl::try_build_grid() {
  double edge_sum = 0.0;
  Eigen::AlignedBox3d box;
  for (const PreparedTriangle& t : prepared) {
    edge_sum += (t.b - t.a).norm() + (t.c - t.b).norm() + (t.a - t.c).norm();
    for (const Vector3d& v : {t.a, t.b, t.c}) box.extend(v);
  }
  const double mean_edge = edge_sum / (3.0 * static_cast<double>(prepared.size()));
  summary.mean_edge_mm = mean_edge;
  band = options.band_mm > 0.0 ? options.band_mm : kDefaultBandEdges * mean_edge;
  cell = options.cell_mm > 0.0 ? options.cell_mm : mean_edge;
  origin = box.min() - Vector3d::Constant(band);
  const Vector3d size = box.sizes() + Vector3d::Constant(2.0 * band);
  if (!size.allFinite() || !origin.allFinite() || !(band > 0.0) || !(cell > 0.0) ||
      !std::isfinite(cell))
    return "the mesh's extent (" + std::to_string(size.maxCoeff()) + " mm) or edge length (" +
           std::to_string(mean_edge) + " mm) is not finite in grid cells";
  // Cell counts in double first: a huge or degenerate extent must not overflow an int.
  auto cells_for = [&](double h) {
    return Vector3d((size / h).array().ceil().max(1.0));
  };
  const double max_cells = static_cast<double>(options.max_cells);
  Vector3d n = cells_for(cell);
  for (int grow = 0; n.prod() > max_cells; ++grow) {
    if (grow == 64 || !std::isfinite(n.prod()))
      return "no cell size keeps the grid within max_cells = " + std::to_string(options.max_cells);
    cell *= 1.01 * std::cbrt(n.prod() / max_cells);
    n = cells_for(cell);
  }
  dims = n.cast<int>();  // each <= max_cells <= 2^31
  inv_cell = 1.0 / cell;
  band2 = band * band;
  summary.band_mm = band;
  summary.cell_mm = cell;
  summary.grid_cells = dims;

  // (cell, triangle) pairs: every cell whose box, grown by the band, the triangle overlaps.
  // Cells are walked per column along the triangle's dominant normal axis, over the slab
  // |n·(x − a)| <= R in which the plane can meet a grown box (the plane test of the SAT), so a
  // large triangle costs its area in cells, not its bounding box's volume.
  const double hh = 0.5 * cell + band;
  std::vector<std::pair<std::uint32_t, std::int32_t>> pairs;
  pairs.reserve(std::min(options.max_entries, 16 * prepared.size()));  // ~13 a triangle by default
  const std::size_t max_entries = options.max_entries;
  auto centre_of = [&](int i, int k) { return origin[k] + cell * (i + 0.5); };
  auto index_of = [&](double x, int k) {  // cell of coordinate x, clamped to the grid
    return static_cast<int>(std::clamp(std::floor((x - origin[k]) * inv_cell), 0.0,
                                       static_cast<double>(dims[k] - 1)));
  };
  for (std::size_t t = 0; t < prepared.size(); ++t) {
    const Triangle tri = {prepared[t].a, prepared[t].b, prepared[t].c};
    const Vector3d& nrm = prepared[t].normal;
    const TriangleBoxTest box_test(tri, hh);
    Eigen::AlignedBox3d tb;
    for (const Vector3d& v : tri) tb.extend(v);
    Eigen::Vector3i lo, hi;
    for (int k = 0; k < 3; ++k) {
      lo[k] = index_of(tb.min()[k] - band, k);
      hi[k] = index_of(tb.max()[k] + band, k);
    }
    int kz = 0;
    nrm.cwiseAbs().maxCoeff(&kz);
    const int kx = (kz + 1) % 3, ky = (kz + 2) % 3;
    const double plane = nrm.dot(tri[0]), reach = hh * nrm.cwiseAbs().sum();
    Eigen::Vector3i c;
    for (c[ky] = lo[ky]; c[ky] <= hi[ky]; ++c[ky])
      for (c[kx] = lo[kx]; c[kx] <= hi[kx]; ++c[kx]) {
        // Centres along kz with |n·centre − plane| <= reach (a millionth of a cell of slack
        // for rounding), then the cells whose centres lie in that interval.
        const double rest = plane - nrm[kx] * centre_of(c[kx], kx) - nrm[ky] * centre_of(c[ky], ky);
        const double z0 = (rest - reach) / nrm[kz], z1 = (rest + reach) / nrm[kz];
        const double slack = 1e-6 * cell;
        const double first = std::ceil((std::min(z0, z1) - slack - origin[kz]) * inv_cell - 0.5);
        const double last = std::floor((std::max(z0, z1) + slack - origin[kz]) * inv_cell - 0.5);
        const int from = static_cast<int>(std::max(static_cast<double>(lo[kz]), first));
        const int to = static_cast<int>(std::min(static_cast<double>(hi[kz]), last));
        for (c[kz] = from; c[kz] <= to; ++c[kz]) {
          const Vector3d centre(centre_of(c[0], 0), centre_of(c[1], 1), centre_of(c[2], 2));
          if (!box_test.overlaps(centre)) continue;
          if (pairs.size() == max_entries)
            return "the grid would list more than max_entries = " + std::to_string(max_entries) +
                   " (cell, triangle) pairs (cell " + std::to_string(cell) + " mm, band " +
                   std::to_string(band) + " mm)";
          const auto id = static_cast<std::uint32_t>(
              c[0] + static_cast<std::int64_t>(dims.x()) *
                         (c[1] + static_cast<std::int64_t>(dims.y()) * c[2]));
          pairs.emplace_back(id, static_cast<std::int32_t>(t));
        }
      }
  }
  const auto ncells = static_cast<std::size_t>(dims.x()) * static_cast<std::size_t>(dims.y()) *
                      static_cast<std::size_t>(dims.z());
  cell_start.assign(ncells + 1, 0);
  for (const auto& pr : pairs) ++cell_start[pr.first + 1];
  for (std::size_t c = 0; c < ncells; ++c) cell_start[c + 1] += cell_start[c];
  // Counting sort with cell_start[c] as the fill cursor of cell c (it ends at the start of
  // c + 1), then shifted back: no second array of ncells.
  cell_faces.resize(pairs.size());
  for (const auto& pr : pairs) cell_faces[cell_start[pr.first]++] = pr.second;
  for (std::size_t c = ncells; c > 0; --c) cell_start[c] = cell_start[c - 1];
  cell_start[0] = 0;
  summary.grid_entries = pairs.size();
  return {};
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
  std::vector<int> good;
  std::vector<Vector3d> centroids;
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    const auto& face = mesh.faces[f];
    for (int k : face) {
      if (k < 0 || k >= nv)
        throw InputError("mesh: face " + std::to_string(f) + " has vertex index " +
                         std::to_string(k) + " out of range (" + std::to_string(nv) +
                         " vertices)");
    }
    const Vector3d &a = mesh.vertices[face[0]], &b = mesh.vertices[face[1]],
                   &c = mesh.vertices[face[2]];
    const double scale = std::max({(b - a).squaredNorm(), (c - a).squaredNorm(), 1e-300});
    // Also false for a NaN/inf cross product (coordinates near the double range).
    if (!((b - a).cross(c - a).norm() > kDegenerateSineRatio * scale) ||
        !std::isfinite(scale)) {
      ++m.summary.degenerate_faces;
      continue;
    }
    good.push_back(static_cast<int>(f));
    centroids.push_back((a + b + c) / 3.0);
  }
  m.summary.faces = mesh.faces.size();
  if (good.empty())
    throw InputError("mesh: no non-degenerate triangle (" + std::to_string(mesh.faces.size()) +
                     " faces)");
  m.face_of.reserve(good.size());
  m.prepared.reserve(good.size());
  for (std::size_t k : morton_order(centroids)) {
    const auto& face = mesh.faces[good[k]];
    const Vector3d &a = mesh.vertices[face[0]], &b = mesh.vertices[face[1]],
                   &c = mesh.vertices[face[2]];
    m.face_of.push_back(good[k]);
    m.prepared.push_back(prepare(a, b, c));
  }
  m.build_normals();
  if (options.use_grid) {
    m.build_grid();
  } else {
    m.summary.grid_note = "use_grid = false";
  }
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

bool MeshDistance::Impl::by_grid(const Vector3d& p, SurfacePoint* out) const {
  const Vector3d g = (p - origin) * inv_cell;
  // Farther outside than the rings reach (this also keeps the casts below in range).
  const Vector3d reach = Vector3d::Constant(kMaxRingRadius);
  if (!((g.array() >= -reach.array()).all() &&
        (g.array() < dims.cast<double>().array() + reach.array()).all()))
    return false;
  const Eigen::Vector3i at(static_cast<int>(std::floor(g.x())),
                           static_cast<int>(std::floor(g.y())),
                           static_cast<int>(std::floor(g.z())));
  const bool inside = (at.array() >= 0).all() && (at.array() < dims.array()).all();
  auto id = [&](int i, int j, int k) {
    return static_cast<std::size_t>(i) +
           static_cast<std::size_t>(dims.x()) *
               (static_cast<std::size_t>(j) + static_cast<std::size_t>(dims.y()) * k);
  };
  double best2 = std::numeric_limits<double>::infinity();
  int best = -1;
  TrianglePoint best_point;
  // After the cube of Chebyshev radius r around the point's cell, no unvisited triangle is
  // nearer than (r + f)·cell + band (f: the point's distance to its own cell's faces, in
  // cells): an unvisited triangle is farther than band from every visited cell. Cells farther
  // than the best distance so far are skipped: a nearer part of their triangles would lie in a
  // cell that is visited. r = 0 with f = 0 is the band criterion of the header. A point outside
  // the grid (its cell is virtual) keeps only (r + f)·cell: the segment to its closest point
  // may leave the visited cells through the outside of the grid.
  const Vector3d frac = g - at.cast<double>();
  const double f = std::min(frac.minCoeff(), (Vector3d::Ones() - frac).minCoeff());
  const double margin = inside ? band : 0.0;
  auto found = [&](int r) {
    const double bound = (r + f) * cell + margin;
    return best >= 0 && best2 <= bound * bound;
  };
  if (inside) {
    scan_cell(id(at.x(), at.y(), at.z()), p, &best2, &best, &best_point);
    if (found(0)) {
      grid_hits.fetch_add(1, std::memory_order_relaxed);
      *out = finish(p, best, best_point);
      return true;
    }
  }
  auto visit = [&](int i, int j, int k) {
    const std::size_t c = id(i, j, k);
    if (cell_start[c] == cell_start[c + 1]) return;
    const Vector3d below(i - g.x(), j - g.y(), k - g.z());  // > 0: the cell is above g
    const Vector3d gap = below.cwiseMax(-below - Vector3d::Ones()).cwiseMax(0.0);
    if (gap.squaredNorm() * cell * cell >= best2) return;
    scan_cell(c, p, &best2, &best, &best_point);
  };
  for (int r = 1; r <= kMaxRingRadius; ++r) {
    const int k0 = std::max(at.z() - r, 0), k1 = std::min(at.z() + r, dims.z() - 1);
    const int j0 = std::max(at.y() - r, 0), j1 = std::min(at.y() + r, dims.y() - 1);
    const int i0 = std::max(at.x() - r, 0), i1 = std::min(at.x() + r, dims.x() - 1);
    for (int k = k0; k <= k1; ++k)
      for (int j = j0; j <= j1; ++j) {
        if (std::abs(k - at.z()) == r || std::abs(j - at.y()) == r) {
          for (int i = i0; i <= i1; ++i) visit(i, j, k);  // a face of the shell: the whole row
        } else {                                          // inside: its two ends only
          if (at.x() - r >= 0 && at.x() - r < dims.x()) visit(at.x() - r, j, k);
          if (at.x() + r >= 0 && at.x() + r < dims.x()) visit(at.x() + r, j, k);
        }
      }
    if (found(r)) {
      ring_hits.fetch_add(1, std::memory_order_relaxed);
      *out = finish(p, best, best_point);
      return true;
    }
  }
  return false;
}

SurfacePoint MeshDistance::closest(const Vector3d& p) const {
  const Impl& m = *impl_;
  if (!p.allFinite()) return undefined_surface_point();
  SurfacePoint s;
  if (m.grid && m.by_grid(p, &s)) return s;
  m.tree_hits.fetch_add(1, std::memory_order_relaxed);
  return m.by_tree(p);
}

SurfacePoint MeshDistance::closest_by_tree(const Vector3d& p) const {
  return p.allFinite() ? impl_->by_tree(p) : undefined_surface_point();
}

const MeshDistanceSummary& MeshDistance::summary() const { return impl_->summary; }
const TriangleMesh& MeshDistance::mesh() const { return impl_->mesh; }
std::size_t MeshDistance::grid_queries() const { return impl_->grid_hits.load(); }
std::size_t MeshDistance::ring_queries() const { return impl_->ring_hits.load(); }
std::size_t MeshDistance::tree_queries() const { return impl_->tree_hits.load(); }
bool MeshDistance::tree_built() const { return impl_->tree_ready.load(); }

}  // namespace tracemet
