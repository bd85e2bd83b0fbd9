// The only translation unit of evaluate/ that includes CGAL (see flatness.h): the hull vertices,
// the exact coplanarity test and CGAL::Width_3.
// CGAL::Width_3 alone costs ~50 s and 1.6 GB to compile (PITFALLS.md); it stays here.
#include <CGAL/Exact_integer.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Exact_rational.h>
#include <CGAL/Homogeneous.h>
#include <CGAL/Width_3.h>
#include <CGAL/Width_default_traits_3.h>
#include <CGAL/convex_hull_3.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <unordered_map>

#include "core/error.h"
#include "evaluate/flatness.h"
#include "evaluate/flatness_internal.h"

namespace tracemet {

namespace {

using Epick = CGAL::Exact_predicates_inexact_constructions_kernel;
using EpickPoint = Epick::Point_3;

struct BitsKey {
  std::uint64_t x, y, z;
  bool operator==(const BitsKey& o) const { return x == o.x && y == o.y && z == o.z; }
};
struct BitsHash {
  std::size_t operator()(const BitsKey& k) const {
    std::uint64_t h = k.x * 0x9E3779B97F4A7C15ull;
    h ^= k.y + 0x7F4A7C159E3779B9ull + (h << 6) + (h >> 2);
    h ^= k.z + 0x94D049BB133111EBull + (h << 6) + (h >> 2);
    return static_cast<std::size_t>(h);
  }
};
BitsKey key_of(double x, double y, double z) {
  BitsKey k{};
  // +0.0 and -0.0 are the same point.
  if (x == 0.0) x = 0.0;
  if (y == 0.0) y = 0.0;
  if (z == 0.0) z = 0.0;
  std::memcpy(&k.x, &x, 8);
  std::memcpy(&k.y, &y, 8);
  std::memcpy(&k.z, &z, 8);
  return k;
}

using Q = CGAL::Exact_rational;

// 2^s as an exact integer, s >= 0.
CGAL::Exact_integer pow2(int s) {
  CGAL::Exact_integer r(1), b(2);
  while (s > 0) {
    if (s & 1) r = CGAL::Exact_integer(r * b);
    b = CGAL::Exact_integer(b * b);
    s >>= 1;
  }
  return r;
}

}  // namespace

std::vector<std::size_t> convex_hull_vertices(const std::vector<Eigen::Vector3d>& points) {
  if (points.size() < 4)
    throw NumericalError("convex hull: needs at least 4 points, got " +
                         std::to_string(points.size()));
  if (all_points_coplanar(points))
    throw NumericalError("convex hull: all points are coplanar (no 3D hull)");
  return flatness_internal::hull_vertices_not_coplanar(points);
}

std::vector<std::size_t> flatness_internal::hull_vertices_not_coplanar(
    const std::vector<Eigen::Vector3d>& points) {
  std::vector<EpickPoint> in;
  in.reserve(points.size());
  for (const auto& p : points) in.emplace_back(p.x(), p.y(), p.z());
  // extreme_points_3 picks Convex_hull_traits_3<Epick, ..., Tag_true>, whose plane-side test is
  // exact. Not the (points, vertices, triangles) overload of CGAL 5.5: it passes the bare kernel
  // as traits, i.e. inexactly constructed planes (fixed upstream in CGAL PR #8954, which cites
  // crashes); on the step-master cloud of the tests it returns 245 vertices where there are
  // 184 extreme points.
  std::vector<EpickPoint> hull_points;
  CGAL::extreme_points_3(in, std::back_inserter(hull_points));

  // Back to input indices: the first input index with those exact coordinates (duplicates are
  // the same point).
  std::unordered_map<BitsKey, std::size_t, BitsHash> slot;
  slot.reserve(hull_points.size() * 2);
  for (std::size_t h = 0; h < hull_points.size(); ++h)
    slot.emplace(key_of(hull_points[h].x(), hull_points[h].y(), hull_points[h].z()), h);
  std::vector<std::size_t> index(hull_points.size(), points.size());
  std::size_t found = 0;
  for (std::size_t i = 0; i < points.size() && found < hull_points.size(); ++i) {
    auto it = slot.find(key_of(points[i].x(), points[i].y(), points[i].z()));
    if (it != slot.end() && index[it->second] == points.size()) {
      index[it->second] = i;
      ++found;
    }
  }
  if (found != hull_points.size())
    throw NumericalError("convex hull: a hull vertex is not one of the input points");
  return index;
}

bool all_points_coplanar(const std::vector<Eigen::Vector3d>& points) {
  if (points.size() < 4) return true;
  const Eigen::Vector3d& a = points[0];
  std::size_t ib = 0, ic = 0;
  double best = -1.0;
  for (std::size_t i = 1; i < points.size(); ++i) {
    const double d = (points[i] - a).squaredNorm();
    if (d > best) best = d, ib = i;
  }
  best = -1.0;
  const Eigen::Vector3d ab = points[ib] - a;
  for (std::size_t i = 1; i < points.size(); ++i) {
    const double d = ab.cross(points[i] - a).squaredNorm();
    if (d > best) best = d, ic = i;
  }
  const EpickPoint pa(a.x(), a.y(), a.z());
  const EpickPoint pb(points[ib].x(), points[ib].y(), points[ib].z());
  const EpickPoint pc(points[ic].x(), points[ic].y(), points[ic].z());
  if (CGAL::collinear(pa, pb, pc)) {
    // The two chosen points may be collinear with a by rounding only; fall back to a scan.
    for (std::size_t i = 1; i < points.size(); ++i) {
      const EpickPoint pi(points[i].x(), points[i].y(), points[i].z());
      if (!CGAL::collinear(pa, pb, pi)) {
        ic = i;
        break;
      }
    }
  }
  const EpickPoint pc2(points[ic].x(), points[ic].y(), points[ic].z());
  if (CGAL::collinear(pa, pb, pc2)) return true;  // all collinear: coplanar too
  for (const auto& p : points)
    if (CGAL::orientation(pa, pb, pc2, EpickPoint(p.x(), p.y(), p.z())) != CGAL::COPLANAR)
      return false;
  return true;
}

ExactWidth cgal_width_3(const std::vector<Eigen::Vector3d>& points) {
  if (points.size() < 4 || all_points_coplanar(points))
    throw NumericalError("CGAL::Width_3: needs at least 4 non-coplanar points");
  return flatness_internal::width_not_coplanar(points);
}

ExactWidth flatness_internal::width_not_coplanar(const std::vector<Eigen::Vector3d>& points) {
  using K = CGAL::Homogeneous<CGAL::Exact_integer>;
  using Traits = CGAL::Width_default_traits_3<K>;
  using Width = CGAL::Width_3<Traits>;
  using RT = K::RT;
  // Every double is m·2^e with an integer m (|m| < 2^53); with the smallest e over all
  // coordinates as the common homogeneous scale the points are exact integers.
  int lsb = 0;
  for (const auto& p : points)
    for (int k = 0; k < 3; ++k) {
      if (!std::isfinite(p[k])) throw InputError("CGAL::Width_3: non-finite point");
      if (p[k] == 0.0) continue;
      int e = 0;
      (void)std::frexp(p[k], &e);
      lsb = std::min(lsb, e - 53);
    }
  const RT w = pow2(-lsb);
  auto to_rt = [&](double x) -> RT {
    if (x == 0.0) return RT(0);
    int e = 0;
    const double f = std::frexp(x, &e);
    const RT m(std::ldexp(f, 53));  // exact: |m| < 2^53
    return RT(m * pow2(e - 53 - lsb));
  };
  std::vector<K::Point_3> in;
  in.reserve(points.size());
  for (const auto& p : points) in.emplace_back(to_rt(p.x()), to_rt(p.y()), to_rt(p.z()), w);
  Width width(in.begin(), in.end());
  RT num, denom;
  width.get_squared_width(num, denom);
  ExactWidth ref;
  ref.width_mm = std::sqrt(CGAL::to_double(Q(num) / Q(denom)));
  K::Plane_3 e1, e2;
  width.get_width_planes(e1, e2);
  // The coefficients are big integers: scale by the largest before converting.
  const Q a(e1.a()), b(e1.b()), c(e1.c());
  Q big = CGAL::abs(a);
  if (CGAL::abs(b) > big) big = CGAL::abs(b);
  if (CGAL::abs(c) > big) big = CGAL::abs(c);
  if (CGAL::is_zero(big)) throw NumericalError("CGAL::Width_3: no width planes");
  ref.normal = Eigen::Vector3d(CGAL::to_double(Q(a / big)), CGAL::to_double(Q(b / big)),
                               CGAL::to_double(Q(c / big)))
                   .normalized();
  for (std::size_t i = 0; i < in.size(); ++i) {
    if (e1.has_on(in[i])) ref.on_plane[0].push_back(i);
    if (e2.has_on(in[i])) ref.on_plane[1].push_back(i);
  }
  return ref;
}

}  // namespace tracemet
