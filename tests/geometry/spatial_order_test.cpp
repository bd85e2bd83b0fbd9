// The Morton order of points (geometry/spatial_order.h): a deterministic permutation with the
// non-finite points last, and consecutive points close in space.
#include "geometry/spatial_order.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "test_util.h"

namespace tracemet {
namespace {

using Eigen::Vector3d;

TEST(MortonOrder, IsADeterministicPermutationWithNonFinitePointsLast) {
  Rng rng(test::seed_from_test_name());
  std::vector<Vector3d> pts;
  for (int i = 0; i < 5000; ++i) pts.emplace_back(rng.uniform(), 10 * rng.uniform(), -rng.uniform());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  pts[17] = Vector3d(nan, 0, 0);
  pts[4000] = Vector3d(0, std::numeric_limits<double>::infinity(), 0);
  const std::vector<std::size_t> order = morton_order(pts);
  ASSERT_EQ(order.size(), pts.size());
  std::vector<std::size_t> sorted = order;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t i = 0; i < sorted.size(); ++i) ASSERT_EQ(sorted[i], i);
  EXPECT_EQ(order[order.size() - 2], 17u);
  EXPECT_EQ(order.back(), 4000u);
  EXPECT_EQ(morton_order(pts), order);
  EXPECT_TRUE(morton_order({}).empty());
}

// Along the curve, consecutive points of a uniform cloud are on average much closer than
// random pairs (the golden value: the mean distance of random pairs in the unit cube, 0.66).
TEST(MortonOrder, KeepsNeighboursTogether) {
  Rng rng(test::seed_from_test_name());
  std::vector<Vector3d> pts;
  for (int i = 0; i < 20000; ++i) pts.emplace_back(rng.uniform(), rng.uniform(), rng.uniform());
  const std::vector<std::size_t> order = morton_order(pts);
  double along = 0.0, given = 0.0;
  for (std::size_t i = 1; i < pts.size(); ++i) {
    along += (pts[order[i]] - pts[order[i - 1]]).norm();
    given += (pts[i] - pts[i - 1]).norm();
  }
  along /= static_cast<double>(pts.size() - 1);
  given /= static_cast<double>(pts.size() - 1);
  constexpr double kRandomPairMean = 0.66, kTolerance = 0.02;
  EXPECT_NEAR(given, kRandomPairMean, kTolerance);
  // Mean spacing of 20000 points in the unit cube ~0.037; the curve's jumps add a little.
  constexpr double kMaxMeanStep = 0.1;
  EXPECT_LT(along, kMaxMeanStep);
}

}  // namespace
}  // namespace tracemet
