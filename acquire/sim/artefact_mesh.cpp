// The only translation unit that includes CGAL (see artefact_mesh.h).
#include "acquire/sim/artefact_mesh.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Simple_cartesian.h>

#include <list>
#include <vector>

#include "core/error.h"
#include "core/sha256.h"
#include "io/mesh_io.h"

namespace tracemet::sim {
namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Point3 = Kernel::Point_3;
using Triangle3 = Kernel::Triangle_3;
using Ray3 = Kernel::Ray_3;
using TriangleIterator = std::vector<Triangle3>::const_iterator;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, TriangleIterator>;
using Traits = CGAL::AABB_traits<Kernel, Primitive>;
using Tree = CGAL::AABB_tree<Traits>;

}  // namespace

struct MeshArtefact::Impl {
  TriangleMesh mesh;
  Json source;
  std::vector<Triangle3> triangles;  // non-degenerate faces only
  std::vector<Eigen::Vector3d> normals;
  std::vector<Eigen::Vector3d> v0;
  Tree tree;
  Aabb box;
};

MeshArtefact::MeshArtefact(TriangleMesh mesh, Json source) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.mesh = std::move(mesh);
  m.source = std::move(source);
  for (const auto& f : m.mesh.faces) {
    const Eigen::Vector3d& a = m.mesh.vertices.at(f[0]);
    const Eigen::Vector3d& b = m.mesh.vertices.at(f[1]);
    const Eigen::Vector3d& c = m.mesh.vertices.at(f[2]);
    const Eigen::Vector3d n = (b - a).cross(c - a);
    if (!(n.norm() > 1e-300)) continue;  // degenerate: cannot be hit
    m.triangles.emplace_back(Point3(a.x(), a.y(), a.z()), Point3(b.x(), b.y(), b.z()),
                             Point3(c.x(), c.y(), c.z()));
    m.normals.push_back(n.normalized());
    m.v0.push_back(a);
  }
  if (m.triangles.empty()) throw InputError("mesh artefact: no non-degenerate triangle");
  m.tree.insert(m.triangles.cbegin(), m.triangles.cend());
  m.tree.build();
  m.box.min = m.box.max = m.mesh.vertices[m.mesh.faces[0][0]];
  for (const auto& f : m.mesh.faces) {
    for (int k : f) {
      m.box.min = m.box.min.cwiseMin(m.mesh.vertices[k]);
      m.box.max = m.box.max.cwiseMax(m.mesh.vertices[k]);
    }
  }
}

MeshArtefact::~MeshArtefact() = default;

std::optional<SurfaceHit> MeshArtefact::intersect(const Ray& ray) const {
  const Impl& m = *impl_;
  const Ray3 query(Point3(ray.origin.x(), ray.origin.y(), ray.origin.z()),
                   Kernel::Vector_3(ray.direction.x(), ray.direction.y(), ray.direction.z()));
  const auto result = m.tree.first_intersection(query);
  if (!result) return std::nullopt;
  const std::size_t idx = static_cast<std::size_t>(result->second - m.triangles.cbegin());
  const Eigen::Vector3d& n = m.normals[idx];
  const double denom = n.dot(ray.direction);
  SurfaceHit hit;
  if (denom != 0.0) {
    hit.t = n.dot(m.v0[idx] - ray.origin) / denom;
  } else {
    // The ray lies in the triangle's plane (CGAL returns a segment): take its first point.
    const Point3* p = boost::get<Point3>(&result->first);
    const auto* s = boost::get<Kernel::Segment_3>(&result->first);
    Eigen::Vector3d q = ray.origin;
    if (p) q = {p->x(), p->y(), p->z()};
    if (s) {
      const Point3 a = s->source(), b = s->target();
      const Eigen::Vector3d ea(a.x(), a.y(), a.z()), eb(b.x(), b.y(), b.z());
      q = ((ea - ray.origin).dot(ray.direction) < (eb - ray.origin).dot(ray.direction)) ? ea : eb;
    }
    hit.t = (q - ray.origin).dot(ray.direction);
  }
  if (!(hit.t > 0.0)) return std::nullopt;
  hit.point = ray.at(hit.t);
  hit.normal = denom > 0.0 ? Eigen::Vector3d(-n) : n;
  hit.surface_id = 0;
  return hit;
}

Aabb MeshArtefact::bounds() const { return impl_->box; }

ScanExtent MeshArtefact::scan_extent() const {
  const Aabb& b = impl_->box;
  const double yc = 0.5 * (b.min.y() + b.max.y());
  const double zc = 0.5 * (b.min.z() + b.max.z());
  return {{b.min.x(), yc, zc}, {b.max.x(), yc, zc}};
}

Json MeshArtefact::truth_json() const {
  const Impl& m = *impl_;
  return {{"source", m.source},
          {"vertices", m.mesh.vertices.size()},
          {"triangles", m.mesh.faces.size()},
          {"bounds_mm", {{"min", to_json(m.box.min)}, {"max", to_json(m.box.max)}}}};
}

std::unique_ptr<Artefact> load_mesh_artefact(const MeshParams& params) {
  TriangleMesh mesh = read_mesh(params.path);
  for (auto& v : mesh.vertices) v *= params.scale;
  Json source = {
      {"path", params.path}, {"scale", params.scale}, {"sha256", sha256_file_hex(params.path)}};
  return std::make_unique<MeshArtefact>(std::move(mesh), std::move(source));
}

}  // namespace tracemet::sim
