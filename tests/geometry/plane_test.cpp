// fit_plane (geometry/plane.h): the index overload equals the fit of the selected points, the
// residual extremes and scatter singular values, and the orientation rule for vertical planes.
#include "geometry/plane.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "core/error.h"
#include "core/random.h"
#include "test_util.h"

namespace tracemet {
namespace {

using Points = std::vector<Eigen::Vector3d>;

double uniform(Rng& rng, double lo, double hi) { return lo + (hi - lo) * rng.uniform(); }

// Points of the plane z = 0.01·x − 0.02·y + 3 plus uniform noise in [−h, h] along z.
Points noisy_plane(Rng& rng, int n, double h) {
  Points p;
  for (int i = 0; i < n; ++i) {
    const double x = uniform(rng, -50, 50), y = uniform(rng, -30, 30);
    p.push_back({x, y, 0.01 * x - 0.02 * y + 3 + uniform(rng, -h, h)});
  }
  return p;
}

TEST(FitPlane, IndexOverloadEqualsTheFitOfTheSelection) {
  Rng rng(test::seed_from_test_name());
  const Points all = noisy_plane(rng, 400, 1e-3);
  std::vector<std::size_t> idx;
  Points chosen;
  for (std::size_t i = 0; i < all.size(); i += 3) {
    idx.push_back(i);
    chosen.push_back(all[i]);
  }
  const PlaneFit a = fit_plane(all, idx), b = fit_plane(chosen);
  // The same arithmetic in the same order: bit-identical.
  EXPECT_EQ(a.plane.normal, b.plane.normal);
  EXPECT_EQ(a.plane.d, b.plane.d);
  EXPECT_EQ(a.rms_mm, b.rms_mm);
  EXPECT_EQ(a.residual_min_mm, b.residual_min_mm);
  EXPECT_EQ(a.residual_max_mm, b.residual_max_mm);
  EXPECT_EQ(a.scatter_singular_values, b.scatter_singular_values);
  EXPECT_EQ(a.count, idx.size());
}

TEST(FitPlane, ResidualExtremesAndSingularValues) {
  Rng rng(test::seed_from_test_name());
  const Points p = noisy_plane(rng, 1000, 1e-3);
  const PlaneFit f = fit_plane(p);
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& q : p) {
    lo = std::min(lo, f.plane.signed_distance(q));
    hi = std::max(hi, f.plane.signed_distance(q));
  }
  EXPECT_EQ(f.residual_min_mm, lo);
  EXPECT_EQ(f.residual_max_mm, hi);
  EXPECT_EQ(f.max_abs_mm, std::max(-lo, hi));
  EXPECT_LT(lo, 0.0);
  EXPECT_GT(hi, 0.0);
  const Eigen::Vector3d& s = f.scatter_singular_values;
  EXPECT_GE(s(0), s(1));
  EXPECT_GE(s(1), s(2));
  // σ2 is the sum of squared residuals (the LS cost), to rounding.
  EXPECT_NEAR(s(2), f.rms_mm * f.rms_mm * p.size(), 1e-9 * s(2));
  // RMS extents: x uniform on 100 mm (28.9 mm), y on 60 mm (17.3 mm), to sampling error.
  EXPECT_NEAR(std::sqrt(s(0) / p.size()), 100 / std::sqrt(12.0), 2.0);
  EXPECT_NEAR(std::sqrt(s(1) / p.size()), 60 / std::sqrt(12.0), 2.0);
}

// Vertical planes (normal ⟂ the default preferred +z; the points on the plane to rounding): the
// normal's z is rounding noise (or exactly 0), so its sign would be arbitrary; the rule makes y positive (x when y is ~0). 24 random azimuths: the
// SVD returns both signs among them, so the check would fail without the rule.
TEST(FitPlane, VerticalPlaneOrientationIsDefined) {
  Rng rng(test::seed_from_test_name());
  for (int k = 0; k < 24; ++k) {
    const double a = uniform(rng, 0.05, 3.09);  // sin a > 0.05
    const Eigen::Vector3d n(std::cos(a), std::sin(a), 0.0), t(-std::sin(a), std::cos(a), 0.0);
    Points p;
    for (int i = 0; i < 200; ++i)
      p.push_back(Eigen::Vector3d(100, -50, 20) + uniform(rng, -40, 40) * t +
                  uniform(rng, -10, 10) * Eigen::Vector3d::UnitZ());
    const PlaneFit f = fit_plane(p);
    SCOPED_TRACE("azimuth " + std::to_string(a));
    ASSERT_LT(std::abs(f.plane.normal.z()), 1e-12);  // on the plane to rounding
    EXPECT_GT(f.plane.normal.dot(n), 0.99);
  }
  // Exactly x = 3: normal exactly ±x, y and z exactly 0: x positive.
  Points q;
  for (int i = 0; i < 50; ++i) q.push_back({3.0, uniform(rng, 0, 10), uniform(rng, 0, 10)});
  EXPECT_EQ(fit_plane(q).plane.normal, Eigen::Vector3d::UnitX());
}

TEST(FitPlane, DegenerateSetsThrow) {
  EXPECT_THROW((void)fit_plane(Points{{0, 0, 0}, {1, 0, 0}}), NumericalError);
  EXPECT_THROW((void)fit_plane(Points{{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}}), NumericalError);
  const Points p = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {5, 5, 5}};
  EXPECT_THROW((void)fit_plane(p, std::vector<std::size_t>{0, 1}), NumericalError);
}

}  // namespace
}  // namespace tracemet
