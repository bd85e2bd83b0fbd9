// Internal to evaluate/flatness.cpp and evaluate/flatness_cgal.cpp (not an API): the CGAL steps
// without their own exact coplanarity test, for a caller that has already made it (the minimum
// zone runs all_points_coplanar once per evaluation, then these).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "evaluate/flatness.h"

namespace tracemet::flatness_internal {

// convex_hull_vertices() of points known not to be all coplanar (and at least 4).
[[nodiscard]] std::vector<std::size_t> hull_vertices_not_coplanar(
    const std::vector<Eigen::Vector3d>& points);
// cgal_width_3() of points known not to be all coplanar (and at least 4), e.g. hull vertices.
[[nodiscard]] ExactWidth width_not_coplanar(const std::vector<Eigen::Vector3d>& points);

}  // namespace tracemet::flatness_internal
