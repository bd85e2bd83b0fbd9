#include "geometry/mesh_topology.h"

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <string>
#include <vector>

namespace tracemet {
namespace {

// One side of a triangle: the undirected edge (lo, hi) and whether the triangle walks it
// lo -> hi.
struct HalfEdge {
  int lo, hi;
  bool forward;
};

}  // namespace

MeshTopology analyse_mesh_topology(const TriangleMesh& mesh) {
  MeshTopology t;
  const auto& v = mesh.vertices;
  t.vertices = v.size();
  t.triangles = mesh.faces.size();

  std::vector<int> order(v.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    if (v[a].x() != v[b].x()) return v[a].x() < v[b].x();
    if (v[a].y() != v[b].y()) return v[a].y() < v[b].y();
    return v[a].z() < v[b].z();
  });
  for (std::size_t i = 1; i < order.size(); ++i)
    if (v[order[i]] == v[order[i - 1]]) ++t.duplicate_vertices;

  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : v) centroid += p;
  if (!v.empty()) centroid /= static_cast<double>(v.size());

  std::vector<char> referenced(v.size(), 0);
  std::vector<HalfEdge> half_edges;
  half_edges.reserve(3 * mesh.faces.size());
  for (const auto& f : mesh.faces) {
    for (int k : f) referenced[k] = 1;
    const Eigen::Vector3d a = v[f[0]] - centroid, b = v[f[1]] - centroid, c = v[f[2]] - centroid;
    const bool repeated = f[0] == f[1] || f[1] == f[2] || f[0] == f[2];
    const double longest2 =
        std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    const double twice_area = (b - a).cross(c - a).norm();
    if (repeated || !(twice_area > 1e-12 * longest2)) ++t.degenerate_triangles;
    if (repeated) continue;
    t.signed_volume_mm3 += a.dot(b.cross(c)) / 6.0;
    for (int e = 0; e < 3; ++e) {
      const int p = f[e], q = f[(e + 1) % 3];
      half_edges.push_back({std::min(p, q), std::max(p, q), p < q});
    }
  }
  t.unreferenced_vertices =
      static_cast<std::size_t>(std::count(referenced.begin(), referenced.end(), 0));

  std::sort(half_edges.begin(), half_edges.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return x.lo != y.lo ? x.lo < y.lo : x.hi < y.hi;
  });
  for (std::size_t i = 0; i < half_edges.size();) {
    std::size_t j = i;
    while (j < half_edges.size() && half_edges[j].lo == half_edges[i].lo &&
           half_edges[j].hi == half_edges[i].hi)
      ++j;
    const std::size_t uses = j - i;
    ++t.edges;
    if (uses == 1) ++t.boundary_edges;
    if (uses > 2) ++t.non_manifold_edges;
    // Two triangles agree when they walk the shared edge in opposite directions.
    if (uses == 2 && half_edges[i].forward == half_edges[i + 1].forward)
      ++t.inconsistently_oriented_edges;
    i = j;
  }
  return t;
}

std::vector<std::string> topology_warnings(const MeshTopology& t, const std::string& name) {
  std::vector<std::string> w;
  const auto n = [](std::size_t k) { return std::to_string(k); };
  if (t.degenerate_triangles > 0)
    w.push_back(name + ": " + n(t.degenerate_triangles) + " of " + n(t.triangles) +
                " triangles are degenerate (repeated vertex or zero area): they have no normal "
                "and are ignored where one is needed");
  if (t.duplicate_vertices > 0)
    w.push_back(name + ": " + n(t.duplicate_vertices) +
                " vertices repeat the coordinates of another vertex: the mesh is not connected "
                "through them, so edges there count as open");
  if (t.unreferenced_vertices > 0)
    w.push_back(name + ": " + n(t.unreferenced_vertices) +
                " vertices belong to no triangle (ignored)");
  if (t.boundary_edges > 0)
    w.push_back(name + ": open mesh: " + n(t.boundary_edges) +
                " boundary edges (used by one triangle); distances are defined, but inside and "
                "outside are not");
  if (t.non_manifold_edges > 0)
    w.push_back(name + ": " + n(t.non_manifold_edges) +
                " non-manifold edges (used by more than two triangles); distances are defined, "
                "the sign of a deviation near them may not be");
  if (t.inconsistently_oriented_edges > 0)
    w.push_back(name + ": inconsistent normals: " + n(t.inconsistently_oriented_edges) +
                " edges are traversed in the same direction by both of their triangles (one is "
                "wound the other way); signed deviations flip sign across them");
  if (t.closed() && t.consistently_oriented() && t.triangles > 0 && t.signed_volume_mm3 < 0.0)
    w.push_back(name +
                ": the triangles are wound clockwise seen from outside (negative "
                "volume): every normal points inward, so signed deviations have the opposite "
                "sign");
  return w;
}

}  // namespace tracemet
