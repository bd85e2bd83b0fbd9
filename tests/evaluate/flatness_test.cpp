// Flatness (evaluate/flatness.h): minimum zone against constructed sets of known width and
// against CGAL::Width_3, LS flatness >= minimum zone, degenerate and duplicate points, outlier
// removal, small Monte Carlo cases (seeding, threads, JSON), bad input. The statistical Monte
// Carlo checks are in flatness_mc_test.cpp (label slow).
#include "evaluate/flatness.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/random.h"
#include "flatness_test_util.h"
#include "test_util.h"

namespace tracemet {
namespace {

using namespace flatness_test;
// Acceptance (issue 5): minimum zone of the constructed sets to 1e-9 relative.
constexpr double kKnownWidthRelTol = 1e-9;

FlatnessOptions no_mc() {
  FlatnessOptions o;
  o.monte_carlo_trials = 0;
  return o;
}

bool has_warning(const FlatnessResult& r, const std::string& needle) {
  return std::any_of(r.warnings.begin(), r.warnings.end(),
                     [&](const std::string& w) { return w.find(needle) != std::string::npos; });
}

// n·p of a point at ~1e3 mm with a unit normal rounded to double: a few ulps of 1e3 mm plus
// |p|·ε from the normal, ~5e-13 mm; generous because it only has to catch a wrong plane.
constexpr double kPlaneTolMm = 1e-10;

// The zone's planes enclose all points and pass through its critical points (at least 4: 3 + 1
// or 2 + 2, more when hull faces lie in the planes), which are inputs.
void expect_planes_hold_the_points(const Points& pts, const MinimumZone& z) {
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& p : pts) {
    lo = std::min(lo, z.normal.dot(p));
    hi = std::max(hi, z.normal.dot(p));
  }
  EXPECT_NEAR(lo, z.lower_offset_mm, kPlaneTolMm);
  EXPECT_NEAR(hi, z.upper_offset_mm, kPlaneTolMm);
  EXPECT_GE(z.critical_points.size(), 4u);
  for (std::size_t i : z.critical_points) {
    ASSERT_LT(i, pts.size());
    const double s = z.normal.dot(pts[i]);
    EXPECT_LE(std::min(std::abs(s - z.lower_offset_mm), std::abs(s - z.upper_offset_mm)),
              kPlaneTolMm)
        << "critical point " << i;
  }
  EXPECT_TRUE(z.kind == "face-vertex" || z.kind == "edge-edge") << z.kind;
}

TEST(FlatnessMinimumZone, ConstructedSetsOfKnownWidthRotatedAndOffset) {
  Rng rng(test::seed_from_test_name());
  int sets = 0;
  double worst = 0;  // largest |F − w| / w, printed for flatness.h
  for (double w : {1e-3, 1e-2, 0.1, 1.0, 5.0}) {
    for (Certificate cert : {Certificate::kFaceVertex, Certificate::kEdgeEdge}) {
      for (int rep = 0; rep < 4; ++rep) {
        const Points local = known_zone_local(rng, w, cert, 1500, rep * 100);
        const Eigen::Vector3d offset(uniform(rng, 500, 1000), uniform(rng, -1000, -500),
                                     uniform(rng, 500, 1000));
        const Points pts = place(local, random_rotation(rng), offset);
        const FlatnessResult r = evaluate_flatness(pts, {}, [] {
          FlatnessOptions o;
          o.monte_carlo_trials = 0;
          return o;
        }());
        SCOPED_TRACE("w = " + std::to_string(w) + " mm, set " + std::to_string(sets));
        EXPECT_NEAR(r.minimum_zone.width_mm, w, kKnownWidthRelTol * w);
        worst = std::max(worst, std::abs(r.minimum_zone.width_mm - w) / w);
        // LS flatness >= minimum zone on every set (the LS slab is one of the zones).
        EXPECT_GE(r.ls_peak_to_valley_mm, r.minimum_zone.width_mm);
        expect_planes_hold_the_points(pts, r.minimum_zone);
        ++sets;
      }
    }
  }
  EXPECT_EQ(sets, 40);
  std::printf("constructed sets: largest relative deviation from the known width %.2g\n", worst);
}

// Hull edges on the two zone planes that are (nearly) parallel: a square grid of points on
// z = w and the same grid turned by β about z on z = 0, plus points inside. The grids span
// 90 x 90 mm, so no tilted zone is narrower than w (the argument of known_zone_local). A
// triangulated hull has edges along the grid rows on both faces, parallel to within β (or
// ~1e-16 after the rotation's rounding when β = 0), and their Gaussian-map crossing is
// ill-conditioned: the floating-point caliper walk of an earlier version found widths down to
// 0.3 % of w here, or did not terminate. Golden value: w; and CGAL::Width_3 on all the input
// doubles (the same exact width).
TEST(FlatnessMinimumZone, NearlyParallelHullEdgesOnBothPlanes) {
  Rng rng(test::seed_from_test_name());
  int sets = 0;
  for (double w : {1e-3, 0.1, 5.0}) {
    for (double beta : {0.0, 1e-12, 1e-9, 1e-6, 1e-3}) {
      for (bool rotate : {false, true}) {
        Points local;
        const double cb = std::cos(beta), sb = std::sin(beta);
        for (int i = 0; i < 10; ++i)
          for (int k = 0; k < 10; ++k) {
            const double x = -45.0 + 10.0 * i, y = -45.0 + 10.0 * k;
            local.push_back({x, y, w});
            local.push_back({cb * x - sb * y, sb * x + cb * y, 0.0});
          }
        for (int i = 0; i < 300; ++i)
          local.push_back(
              {uniform(rng, -40, 40), uniform(rng, -40, 40), w * uniform(rng, 0.02, 0.98)});
        const Eigen::Matrix3d r = rotate ? random_rotation(rng) : Eigen::Matrix3d::Identity();
        const Points pts = place(local, r, Eigen::Vector3d(900, -700, 800));
        char label[80];
        std::snprintf(label, sizeof label, "w = %g mm, beta = %g rad%s", w, beta,
                      rotate ? ", rotated" : "");
        SCOPED_TRACE(label);
        const MinimumZone z = minimum_zone(pts);
        EXPECT_NEAR(z.width_mm, w, kKnownWidthRelTol * w);
        EXPECT_EQ(z.width_mm, cgal_width_3(pts).width_mm);
        expect_planes_hold_the_points(pts, z);
        ++sets;
      }
    }
  }
  EXPECT_EQ(sets, 30);
}

// Random sets of several shapes against CGAL::Width_3 (exact integer kernel) on all the input
// doubles: minimum_zone runs Width_3 on the hull vertices only, so this checks that the hull
// keeps every vertex the width needs; both are the exact width of the same doubles, rounded
// once, hence equal.
TEST(FlatnessMinimumZone, MatchesCgalWidth3OnRandomSets) {
  Rng rng(test::seed_from_test_name());
  struct Shape {
    const char* name;
    int n;
    Eigen::Vector3d half_extent;
    bool sphere;
    bool bowed;
  };
  const Shape shapes[] = {
      {"slab", 300, {50, 40, 0.02}, false, false},
      {"cube", 200, {1, 1, 1}, false, false},
      {"sphere", 150, {10, 10, 10}, true, false},
      {"bowed plane", 300, {50, 50, 0.001}, false, true},
      {"tetrahedron+1", 5, {3, 2, 1}, false, false},
  };
  for (const Shape& s : shapes) {
    for (double offset : {0.0, 1000.0}) {
      for (int rep = 0; rep < 3; ++rep) {
        Points local;
        for (int i = 0; i < s.n; ++i) {
          Eigen::Vector3d p(uniform(rng, -1, 1), uniform(rng, -1, 1), uniform(rng, -1, 1));
          if (s.sphere) p = Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
          p = p.cwiseProduct(s.half_extent);
          if (s.bowed) p.z() += 0.01 * (p.x() * p.x() + p.y() * p.y()) / 2500.0;
          local.push_back(p);
        }
        const Points pts = place(local, random_rotation(rng), Eigen::Vector3d::Constant(offset));
        const MinimumZone mine = minimum_zone(pts);
        const ExactWidth ref = cgal_width_3(pts);
        SCOPED_TRACE(std::string(s.name) + ", offset " + std::to_string(offset));
        EXPECT_EQ(mine.width_mm, ref.width_mm);
        // The optimum of random data is unique: the normals agree (sign is arbitrary).
        EXPECT_GT(std::abs(mine.normal.dot(ref.normal)), 1.0 - 1e-9);
      }
    }
  }
}

TEST(FlatnessMinimumZone, ExactlyCoplanarPointsHaveZeroWidth) {
  Rng rng(test::seed_from_test_name());
  Points pts;
  for (int i = 0; i < 100; ++i) pts.push_back({uniform(rng, 0, 50), uniform(rng, 0, 50), 7.0});
  const MinimumZone z = minimum_zone(pts);
  EXPECT_EQ(z.width_mm, 0.0);
  EXPECT_EQ(z.kind, "coplanar");
  EXPECT_NEAR(z.normal.z(), 1.0, 1e-15);
  EXPECT_NEAR(z.lower_offset_mm, 7.0, 1e-12);
}

// Exactly coplanar measured points: width 0, and the result warns (measured points are not).
TEST(FlatnessDegenerate, ExactlyCoplanarSetGivesZeroWidthWithAWarning) {
  Rng rng(test::seed_from_test_name());
  Points pts;
  for (int i = 0; i < 300; ++i) pts.push_back({uniform(rng, 0, 50), uniform(rng, 0, 30), -2.5});
  const FlatnessResult r = evaluate_flatness(pts, {}, no_mc());
  EXPECT_EQ(r.status, "ok");
  EXPECT_EQ(r.minimum_zone.width_mm, 0.0);
  EXPECT_EQ(r.minimum_zone.kind, "coplanar");
  EXPECT_EQ(r.ls_peak_to_valley_mm, 0.0);  // z is exactly -2.5: every residual is 0
  EXPECT_TRUE(has_warning(r, "exactly coplanar")) << dump_json(to_json(r));
  EXPECT_FALSE(has_warning(r, "poorly defined"));
}

// The smallest sets: exactly 4 points. In general position (the two certificates of
// known_zone_local with nothing else: width w exactly, all 4 critical) and coplanar (width 0).
TEST(FlatnessDegenerate, ExactlyFourPoints) {
  Rng rng(test::seed_from_test_name());
  for (Certificate cert : {Certificate::kFaceVertex, Certificate::kEdgeEdge}) {
    const bool face = cert == Certificate::kFaceVertex;
    SCOPED_TRACE(face ? "face-vertex" : "edge-edge");
    for (double w : {1e-3, 0.5}) {
      const Points pts = place(known_zone_local(rng, w, cert, 0, 0), random_rotation(rng),
                               Eigen::Vector3d(700, -600, 900));
      ASSERT_EQ(pts.size(), 4u);
      const FlatnessResult r = evaluate_flatness(pts, {}, no_mc());
      EXPECT_NEAR(r.minimum_zone.width_mm, w, kKnownWidthRelTol * w);
      EXPECT_EQ(r.minimum_zone.kind, face ? "face-vertex" : "edge-edge");
      std::vector<std::size_t> crit = r.minimum_zone.critical_points;
      std::sort(crit.begin(), crit.end());
      EXPECT_EQ(crit, (std::vector<std::size_t>{0, 1, 2, 3}));
      EXPECT_EQ(r.minimum_zone.hull_vertices, 4u);
      // LS PV >= MZ; for the symmetric 2 + 2 set the LS plane is the zone's mid-plane, so they
      // are equal up to the rounding of the LS residuals n·p + d (~1e-13 mm at 1e3 mm).
      EXPECT_GE(r.ls_peak_to_valley_mm, r.minimum_zone.width_mm - kPlaneTolMm);
      expect_planes_hold_the_points(pts, r.minimum_zone);
    }
  }
  const Points square = {{0, 0, 5}, {10, 0, 5}, {0, 10, 5}, {10, 10, 5}};
  const FlatnessResult r = evaluate_flatness(square, {}, no_mc());
  EXPECT_EQ(r.minimum_zone.width_mm, 0.0);
  EXPECT_EQ(r.minimum_zone.kind, "coplanar");
  EXPECT_TRUE(has_warning(r, "exactly coplanar"));
  EXPECT_EQ(r.ls_plane.normal, Eigen::Vector3d::UnitZ());
}

// Repeated points (each 1–3 times, some with −0.0 for +0.0) give the width of the distinct
// points, and every hull vertex and critical point is the first index of its coordinates: the
// hull's map from CGAL's points back to input indices (BitsKey, ±0 equal).
TEST(FlatnessMinimumZone, DuplicatePointsMapToTheirFirstIndex) {
  Rng rng(test::seed_from_test_name());
  Points distinct;
  for (int i = 0; i < 300; ++i)
    distinct.push_back({uniform(rng, -50, 50), uniform(rng, -40, 40), uniform(rng, 0, 0.02)});
  // Hull vertices with exact zeros: their copies carry −0.0.
  distinct.push_back({60.0, 0.0, 0.0});
  distinct.push_back({0.0, 50.0, 0.02});
  distinct.push_back({-60.0, 0.0, 0.01});
  distinct.push_back({0.0, -50.0, 0.0});
  auto negate_zeros = [](Eigen::Vector3d p) {
    for (int k = 0; k < 3; ++k)
      if (p[k] == 0.0) p[k] = -0.0;
    return p;
  };
  Points pts;
  for (int copy = 0; copy < 3; ++copy)
    for (const auto& p : distinct)
      if (copy == 0 || rng.uniform() < 0.5) pts.push_back(copy == 1 ? negate_zeros(p) : p);
  // Shuffle so that first occurrences are spread (Fisher–Yates with the seeded generator).
  for (std::size_t i = pts.size() - 1; i > 0; --i)
    std::swap(pts[i], pts[static_cast<std::size_t>(rng.uniform() * (i + 1)) % (i + 1)]);
  ASSERT_GT(pts.size(), distinct.size() + 200);
  auto first_index_of = [&](const Eigen::Vector3d& p) {
    for (std::size_t j = 0; j < pts.size(); ++j)
      if (pts[j] == p) return j;  // == compares values: −0.0 == +0.0
    return pts.size();
  };

  const std::vector<std::size_t> hull = convex_hull_vertices(pts);
  EXPECT_EQ(hull.size(), convex_hull_vertices(distinct).size());
  for (std::size_t i : hull) {
    ASSERT_LT(i, pts.size());
    EXPECT_EQ(i, first_index_of(pts[i])) << "hull vertex " << i;
  }
  std::vector<std::size_t> sorted = hull;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(std::adjacent_find(sorted.begin(), sorted.end()), sorted.end()) << "repeated vertex";
  int zero_vertices = 0;
  for (std::size_t i : hull) zero_vertices += (pts[i].array() == 0.0).any() ? 1 : 0;
  EXPECT_EQ(zero_vertices, 4);  // the four points with zeros are hull vertices

  const FlatnessResult r = evaluate_flatness(pts, {}, no_mc());
  EXPECT_EQ(r.minimum_zone.width_mm, cgal_width_3(distinct).width_mm);
  EXPECT_EQ(r.minimum_zone.width_mm, minimum_zone(distinct).width_mm);
  for (std::size_t i : r.minimum_zone.critical_points)
    EXPECT_EQ(i, first_index_of(pts[i])) << "critical point " << i;
  expect_planes_hold_the_points(pts, r.minimum_zone);
}

// A single sheet-of-light profile: points on one laser plane y = const (rotated into a scan
// frame), 100 mm long, with a 5 µm bow and 1 µm noise across it. The minor in-plane extent is
// the bow and noise (RMS ~2 µm, ~6e-5 of the RMS length), so it is rejected instead of reporting the laser
// plane's own ~0 flatness. A narrow but real strip (100 x 2 mm, ratio ~0.02) is accepted.
TEST(FlatnessDegenerate, SingleProfileIsAnError) {
  Rng rng(test::seed_from_test_name());
  const Eigen::Matrix3d rot = random_rotation(rng);
  Points profile, strip;
  for (int i = 0; i < 2000; ++i) {
    const double x = uniform(rng, -50, 50);
    profile.push_back({x, 12.5, 0.005 * x * x / 2500 + 1e-3 * rng.normal()});
    strip.push_back({x, uniform(rng, -1, 1), 0.005 * x * x / 2500 + 1e-3 * rng.normal()});
  }
  const Points pts = place(profile, rot, Eigen::Vector3d(800, 700, -600));
  const std::string msg = [&] {
    try {
      (void)evaluate_flatness(pts, {}, no_mc());
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("<no InputError>");
  }();
  EXPECT_NE(msg.find("points are (nearly) collinear: in-plane extent"), std::string::npos) << msg;
  EXPECT_THROW((void)minimum_zone(pts), InputError);
  // Exactly on the plane y = 12.5 (no rotation): also an error, not a "coplanar" zone of 0.
  EXPECT_THROW((void)evaluate_flatness(profile, {}, no_mc()), InputError);

  const FlatnessResult r = evaluate_flatness(place(strip, rot, Eigen::Vector3d(800, 700, -600)),
                                             {}, no_mc());
  EXPECT_GT(r.minimum_zone.width_mm, 0.004);  // the 5 µm bow (plus the noise)
  EXPECT_FALSE(has_warning(r, "poorly defined"));
}

// A thick blob (a cube of points) has no meaningful plane: evaluated, with a warning.
TEST(FlatnessDegenerate, PoorlyDefinedNormalIsWarned) {
  Rng rng(test::seed_from_test_name());
  Points cube, flat;
  for (int i = 0; i < 500; ++i) {
    cube.push_back({uniform(rng, 0, 10), uniform(rng, 0, 10), uniform(rng, 0, 10)});
    flat.push_back({uniform(rng, 0, 10), uniform(rng, 0, 10), uniform(rng, 0, 1)});
  }
  const FlatnessResult r = evaluate_flatness(cube, {}, no_mc());
  EXPECT_TRUE(has_warning(r, "least-squares normal is poorly defined")) << dump_json(to_json(r));
  // A slab 10 % as thick as it is wide: σ2/σ1 ~ 0.01, no warning.
  EXPECT_FALSE(has_warning(evaluate_flatness(flat, {}, no_mc()), "poorly defined"));
}

TEST(FlatnessOutliers, KSigmaRemovesPlantedOutliersAndReportsThem) {
  Rng rng(test::seed_from_test_name());
  // Uniform noise of σ = 1 µm (|e| <= √3 σ), so no genuine point lies beyond 4σ.
  const double sigma = 1e-3, half = std::sqrt(3.0) * sigma;
  Points clean, all;
  std::vector<std::size_t> planted;
  const Eigen::Matrix3d rot = random_rotation(rng);
  const Eigen::Vector3d off(800, -700, 900);
  Points local;
  for (int i = 0; i < 5000; ++i)
    local.push_back({uniform(rng, -30, 30), uniform(rng, -20, 20), uniform(rng, -half, half)});
  const double spikes[] = {0.050, -0.040, 0.030, 0.025, -0.060};
  Points local_all;
  int s = 0;
  for (int i = 0; i < 5000; ++i) {
    if (i % 1000 == 500) {
      planted.push_back(local_all.size());
      local_all.push_back({uniform(rng, -30, 30), uniform(rng, -20, 20), spikes[s++]});
    }
    local_all.push_back(local[i]);
  }
  all = place(local_all, rot, off);
  for (std::size_t i = 0; i < all.size(); ++i)
    if (std::find(planted.begin(), planted.end(), i) == planted.end()) clean.push_back(all[i]);

  FlatnessOptions o;
  o.monte_carlo_trials = 0;
  const FlatnessResult without = evaluate_flatness(all, {}, o);
  EXPECT_EQ(without.points_removed, 0u);

  o.outlier_rule = FlatnessOutlierRule::kSigma;
  o.outlier_k = 4.0;
  const FlatnessResult with = evaluate_flatness(all, {}, o);
  EXPECT_EQ(with.removed_points, planted);
  EXPECT_EQ(with.points_removed, planted.size());
  EXPECT_EQ(with.points_used, all.size() - planted.size());
  EXPECT_GE(with.outlier_iterations, 2);  // the last round removes nothing
  // Same points as the clean set, same order: the same minimum zone.
  EXPECT_DOUBLE_EQ(with.minimum_zone.width_mm, minimum_zone(clean).width_mm);
  EXPECT_LE(with.minimum_zone.width_mm, 2 * half);
  EXPECT_GT(without.minimum_zone.width_mm, 10 * with.minimum_zone.width_mm);  // the spikes count
  EXPECT_GE(with.ls_peak_to_valley_mm, with.minimum_zone.width_mm);
  const Json j = to_json(with);
  EXPECT_EQ(j.at("outliers").at("removed").get<std::size_t>(), planted.size());
  EXPECT_EQ(j.at("outliers").at("removed_indices").get<std::vector<std::size_t>>(), planted);

  // On the clean set the rule removes nothing.
  EXPECT_EQ(evaluate_flatness(clean, {}, o).points_removed, 0u);
}

// Same seed: byte-identical JSON whatever the threads (only options.threads may differ, so it
// is removed before comparing the whole document); another seed: other Monte Carlo values.
TEST(FlatnessMonteCarlo, SeededAndIndependentOfThreads) {
  Rng rng(test::seed_from_test_name());
  Points pts;
  for (int i = 0; i < 200; ++i)
    pts.push_back({uniform(rng, 0, 20), uniform(rng, 0, 20), 1e-3 * rng.normal()});
  const std::vector<Eigen::Matrix3d> cov(pts.size(), 1e-6 * Eigen::Matrix3d::Identity());
  FlatnessOptions o;
  o.monte_carlo_trials = 30;
  auto run = [&](int threads, std::uint64_t seed) {
    o.threads = threads;
    o.seed = seed;
    Json j = to_json(evaluate_flatness(pts, cov, o));
    j.at("options").erase("threads");
    return j;
  };
  const Json one = run(1, 1);
  ASSERT_TRUE(one.at("uncertainty").at("evaluated").get<bool>());
  ASSERT_TRUE(one.at("uncertainty").contains("minimum_zone"));
  for (int threads : {2, 0}) {
    const Json other_threads = run(threads, 1);
    EXPECT_EQ(dump_json(one), dump_json(other_threads)) << threads << " threads";
  }
  const Json other_seed = run(1, 2);
  EXPECT_NE(one.at("uncertainty").at("minimum_zone"), other_seed.at("uncertainty").at("minimum_zone"));
  EXPECT_EQ(one.at("minimum_zone"), other_seed.at("minimum_zone"));  // the measured value
}

// The smallest Monte Carlo of the default run (40 trials, 200 points), through the cloud API and
// the JSON: the path is exercised even without the slow suite.
TEST(FlatnessResultJson, HasSchemaAndBias) {
  Rng rng(test::seed_from_test_name());
  PointCloud cloud;
  for (int i = 0; i < 200; ++i) {
    cloud.xyz.push_back({uniform(rng, 0, 20), uniform(rng, 0, 20), 1e-3 * rng.normal()});
    cloud.covariance_mm2.push_back(pack_covariance(1e-6 * Eigen::Matrix3d::Identity()));
  }
  FlatnessOptions o;
  o.monte_carlo_trials = 40;
  const FlatnessResult r = evaluate_flatness(cloud, o);
  EXPECT_TRUE(r.warnings.empty()) << r.warnings.front();
  const Json j = to_json(r);
  EXPECT_EQ(j.at("schema"), kFlatnessSchema);
  EXPECT_EQ(j.at("status"), "ok");
  const Json& u = j.at("uncertainty");
  EXPECT_TRUE(u.at("evaluated").get<bool>());
  EXPECT_EQ(u.at("status"), "ok");
  EXPECT_EQ(u.at("trials").get<int>(), 40);
  // A perfect plane with noise: the upward noise bias of a peak-to-valley (flatness.h).
  EXPECT_GT(u.at("minimum_zone").at("noise_bias_mm").get<double>(), 0.0);
  EXPECT_GT(u.at("ls_peak_to_valley").at("noise_bias_mm").get<double>(), 0.0);
  for (const char* block : {"minimum_zone", "ls_peak_to_valley", "ls_rms"}) {
    SCOPED_TRACE(block);
    const Json& b = u.at(block);
    EXPECT_FALSE(b.contains("noise_bias_of_peak_to_valley_mm"));
    EXPECT_DOUBLE_EQ(b.at("noise_bias_mm").get<double>(),
                     b.at("mc_mean_mm").get<double>() - b.at("value_mm").get<double>());
    const auto ci = b.at("coverage_interval_mm").get<std::vector<double>>();
    ASSERT_EQ(ci.size(), 2u);
    EXPECT_LT(ci[0], ci[1]);
    EXPECT_GT(b.at("u_mm").get<double>(), 0.0);
  }
  EXPECT_NO_THROW((void)dump_json(j));
}

// Without covariances: an InputError when trials are asked for, unless the caller allows the
// evaluation without uncertainty; then the result says so (status, warning, trials 0).
TEST(FlatnessMonteCarlo, WithoutCovarianceTheResultSaysSo) {
  Rng rng(test::seed_from_test_name());
  Points pts;
  for (int i = 0; i < 100; ++i)
    pts.push_back({uniform(rng, 0, 20), uniform(rng, 0, 20), 1e-3 * rng.normal()});
  FlatnessOptions o;  // default trials
  o.skip_uncertainty_without_covariance = true;
  const FlatnessResult r = evaluate_flatness(pts, {}, o);
  EXPECT_EQ(r.status, "ok");
  EXPECT_FALSE(r.uncertainty.evaluated);
  EXPECT_EQ(r.uncertainty.status, "not evaluated: cloud has no per-point covariance");
  EXPECT_EQ(r.uncertainty.trials, 0);
  EXPECT_TRUE(has_warning(r, "uncertainty was not evaluated")) << dump_json(to_json(r));
  EXPECT_GT(r.minimum_zone.width_mm, 0.0);
  const Json j = to_json(r);
  EXPECT_FALSE(j.at("uncertainty").contains("minimum_zone"));
  EXPECT_TRUE(j.at("options").at("skip_uncertainty_without_covariance").get<bool>());

  const FlatnessResult zero = evaluate_flatness(pts, {}, no_mc());
  EXPECT_EQ(zero.uncertainty.status, "not evaluated: monte_carlo_trials = 0");
  EXPECT_TRUE(has_warning(zero, "uncertainty was not evaluated (monte_carlo_trials = 0)"));
}

// ---- bad input ---------------------------------------------------------------------------

template <class F>
std::string input_error_of(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "<no InputError>";
}

TEST(FlatnessBadInput, TooFewPoints) {
  const Points pts = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  EXPECT_NE(input_error_of([&] { (void)evaluate_flatness(pts, {}, no_mc()); })
                .find("fewer than 4 points (got 3)"),
            std::string::npos);
}

TEST(FlatnessBadInput, NanCoordinateNamesThePoint) {
  Points pts = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0.1}, {2, 1, 0}, {3, 0, 0},
                {0, 3, 0}, {2, 2, 0}};
  pts[7].y() = std::nan("");
  const std::string msg = input_error_of([&] { (void)evaluate_flatness(pts, {}, no_mc()); });
  EXPECT_NE(msg.find("point 7 has a non-finite y coordinate"), std::string::npos) << msg;
  pts[7].y() = 2;
  pts[2].z() = INFINITY;
  EXPECT_NE(input_error_of([&] { (void)minimum_zone(pts); }).find("point 2"), std::string::npos);
}

TEST(FlatnessBadInput, AllPointsCollinear) {
  Rng rng(test::seed_from_test_name());
  Points local;
  for (int i = 0; i < 100; ++i) local.push_back({uniform(rng, -50, 50), 0, 0});
  const Points pts = place(local, random_rotation(rng), Eigen::Vector3d(900, 900, 900));
  const std::string msg = input_error_of([&] { (void)evaluate_flatness(pts, {}, no_mc()); });
  EXPECT_NE(msg.find("points are (nearly) collinear"), std::string::npos) << msg;
  const Points same(10, Eigen::Vector3d(1, 2, 3));
  EXPECT_NE(input_error_of([&] { (void)minimum_zone(same); }).find("coincide"),
            std::string::npos);
}

// |coordinate| <= 1e6 mm, and no nonzero magnitude below 1e-200 mm (exact zeros are fine).
TEST(FlatnessBadInput, CoordinateMagnitudesAreBounded) {
  Points pts = {{0, 0, 0}, {10, 0, 0}, {0, 10, 0}, {10, 10, 0.1}, {5, 5, 0.05}, {0, 5, -0.0}};
  EXPECT_NO_THROW((void)evaluate_flatness(pts, {}, no_mc()));
  pts[4].x() = 2e6;
  std::string msg = input_error_of([&] { (void)evaluate_flatness(pts, {}, no_mc()); });
  EXPECT_NE(msg.find("point 4 has x = 2e+06 mm, beyond ±1e+06 mm"), std::string::npos) << msg;
  pts[4].x() = 5;
  pts[3].y() = -1e-300;
  msg = input_error_of([&] { (void)minimum_zone(pts); });
  EXPECT_NE(msg.find("point 3 has y = -1e-300 mm"), std::string::npos) << msg;
  EXPECT_NE(msg.find("below 1e-200 mm"), std::string::npos) << msg;
}

// Removal that leaves a (nearly) collinear set: 1000 points on a line (1 µm noise in z) and two
// points 10 mm off it, 1 mm above and below the plane they span with it. Those two are the only
// ones beyond 4σ, and what is left is a line: a NumericalError (the input was valid), not a
// made-up plane. (Fewer than 4 points left cannot happen for k >= 2: flatness.h.)
TEST(FlatnessOutliers, RemovalLeavingACollinearSetIsANumericalError) {
  Rng rng(test::seed_from_test_name());
  Points pts;
  for (int i = 0; i < 1000; ++i) pts.push_back({uniform(rng, -50, 50), 0.0, 1e-3 * rng.normal()});
  pts.push_back({-20, 10, 1.0});
  pts.push_back({20, 10, -1.0});
  FlatnessOptions o = no_mc();
  EXPECT_NO_THROW((void)evaluate_flatness(pts, {}, o));  // without removal: a (poor) plane
  o.outlier_rule = FlatnessOutlierRule::kSigma;
  std::string msg = "<no NumericalError>";
  try {
    (void)evaluate_flatness(pts, {}, o);
  } catch (const NumericalError& e) {
    msg = e.what();
  }
  EXPECT_NE(msg.find("after the outlier removal (k = 4): points are (nearly) collinear"),
            std::string::npos)
      << msg;
  EXPECT_NE(msg.find("increase outlier_k"), std::string::npos) << msg;
}

TEST(FlatnessBadInput, CovarianceProblems) {
  Points pts = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0.1}, {2, 1, 0}};
  FlatnessOptions o;
  o.monte_carlo_trials = 20;
  EXPECT_NE(input_error_of([&] { (void)evaluate_flatness(pts, {}, o); })
                .find("no per-point covariance"),
            std::string::npos);
  std::vector<Eigen::Matrix3d> cov(4, Eigen::Matrix3d::Identity());
  EXPECT_NE(input_error_of([&] { (void)evaluate_flatness(pts, cov, o); })
                .find("4 covariances for 5 points"),
            std::string::npos);
  cov.assign(5, 1e-6 * Eigen::Matrix3d::Identity());
  cov[2](0, 1) = std::nan("");
  EXPECT_NE(input_error_of([&] { (void)evaluate_flatness(pts, cov, o); })
                .find("point 2 has a non-finite covariance term"),
            std::string::npos);
  cov[2] = 1e-6 * Eigen::Matrix3d::Identity();
  cov[3](2, 2) = -1e-6;
  EXPECT_NE(input_error_of([&] { (void)evaluate_flatness(pts, cov, o); })
                .find("point 3: covariance is not positive semi-definite"),
            std::string::npos);
}

TEST(FlatnessBadInput, InvalidOptions) {
  const Points pts = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0.1}};
  FlatnessOptions o = no_mc();
  o.outlier_k = 1.0;
  EXPECT_NE(input_error_of([&] { (void)evaluate_flatness(pts, {}, o); }).find("outlier_k"),
            std::string::npos);
  o = FlatnessOptions();
  o.monte_carlo_trials = 10;  // < 1/(1 − 0.95) = 20
  EXPECT_NE(input_error_of([&] { o.validate(); }).find("monte_carlo_trials"), std::string::npos);
  EXPECT_NE(input_error_of([] { (void)parse_flatness_outlier_rule("tukey", "cfg"); })
                .find("unknown outlier rule"),
            std::string::npos);
}

}  // namespace
}  // namespace tracemet
