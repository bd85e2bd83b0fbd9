// The only translation unit of evaluate/ that includes CGAL's AABB tree (see triangle_tree.h).
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Simple_cartesian.h>

#include "evaluate/triangle_tree.h"

namespace tracemet::detail {
namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Point3 = Kernel::Point_3;
using Triangle3 = Kernel::Triangle_3;
using TriangleIterator = std::vector<Triangle3>::const_iterator;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, TriangleIterator>;
using Traits = CGAL::AABB_traits<Kernel, Primitive>;
using Tree = CGAL::AABB_tree<Traits>;

Point3 to_cgal(const Eigen::Vector3d& p) { return Point3(p.x(), p.y(), p.z()); }

}  // namespace

struct TriangleTree::Impl {
  std::vector<Triangle3> triangles;
  Tree tree;
};

TriangleTree::TriangleTree(const std::vector<std::array<Eigen::Vector3d, 3>>& triangles)
    : impl_(std::make_unique<Impl>()) {
  impl_->triangles.reserve(triangles.size());
  for (const auto& t : triangles)
    impl_->triangles.emplace_back(to_cgal(t[0]), to_cgal(t[1]), to_cgal(t[2]));
  impl_->tree.insert(impl_->triangles.cbegin(), impl_->triangles.cend());
  impl_->tree.build();
  // Built now, not lazily on the first query, so that concurrent const queries are safe.
  impl_->tree.accelerate_distance_queries();
}

TriangleTree::~TriangleTree() = default;

int TriangleTree::nearest_triangle(const Eigen::Vector3d& p) const {
  const auto hit = impl_->tree.closest_point_and_primitive(to_cgal(p));
  return static_cast<int>(hit.second - impl_->triangles.cbegin());
}

}  // namespace tracemet::detail
