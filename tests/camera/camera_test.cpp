// Tests of lib/camera: OpenCV agreement, analytic Jacobians against central finite
// differences, back-projection round trips over the whole image, edge cases, JSON.
#include "camera/camera.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <new>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/json_reader.h"
#include "core/random.h"
#include "test_util.h"

// Counts heap allocations so that a test can check that the hot path allocates nothing.
namespace {
std::atomic<long> g_allocations{0};
}  // namespace
// noinline: otherwise GCC 12 sees free() on a pointer from operator new at every inlined call
// site and warns (-Wmismatched-new-delete), although the pair below is consistent.
__attribute__((noinline)) void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
__attribute__((noinline)) void operator delete(void* p) noexcept { std::free(p); }
__attribute__((noinline)) void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace tracemet {
namespace {

using ::testing::HasSubstr;

// Agreement with cv::projectPoints: both evaluate the same expressions in double precision;
// the residual difference is rounding of u ~ 2500 px (ulp 4.5e-13 px) through a few dozen
// operations. Bound from the issue.
constexpr double kOpenCvTolPx = 1e-9;
// Central finite differences with step h = kFdRelStep * (natural scale of the variable):
// truncation ~ (h/scale)^2 = 1e-10, rounding ~ 1e-16 * |u| / (h * |du/dp|) <= 1e-9 for the
// columns here. Bound from the issue ("1e-6 relative").
constexpr double kFdRelStep = 1e-5;
constexpr double kJacobianRelTol = 1e-6;
// A parameter whose FD step moves the pixel by less than this has (at that point) a column
// too small to difference: FD rounding (~5e-13 px / h) would dominate. Such a column is
// compared relative to kMinFdEffectPx / h instead of its own size, i.e. absolutely.
constexpr double kMinFdEffectPx = 1e-4;
// OpenCV's own analytic Jacobian (projectPoints jacobian output) against ours: two analytic
// evaluations of the same derivative, so only rounding separates them.
constexpr double kOpenCvJacobianRelTol = 1e-9;
// Round trips: back_project stops at |residual| < 1e-10 px (BackProjectOptions default); a
// pixel error of 1e-10 px is < 1e-12 mm at 500 mm for f >= 1700 px. Bounds from the issue.
constexpr double kRoundTripPx = 1e-9;
constexpr double kRoundTripMm = 1e-9;

struct TestCamera {
  std::string name;
  Camera camera;
  // Half-size of the sampling box of undistorted points: normalised x/z, y/z for the central
  // models, mm for the telecentric one (slightly larger than the image).
  double box_x = 0, box_y = 0;
  // Radius (normalised or mm) that sets the natural scale of the distortion coefficients
  // for finite-difference steps: k_i ~ 1/r^(2i), p ~ 1/r, centre ~ r.
  double r_scale = 1;
};

// IGV-B2520M (2456 x 2058, 3.45 µm) with the 0.429x telecentric lens of seed 000.
TestCamera telecentric_mild() {
  return {"telecentric_mild",
          make_telecentric_camera(2456, 2058, 124.34782608695652, 1228.3, 1027.6, 8e-6, -2e-8, 0.35,
                                  -0.22),
          10.5, 8.8, 12.9};
}
// Same lens with a distortion ~100x larger, so every term matters in the Jacobian checks.
TestCamera telecentric_strong() {
  return {"telecentric_strong",
          make_telecentric_camera(2456, 2058, 124.34782608695652, 1228.3, 1027.6, 5e-4, -1e-6, 0.8,
                                  -0.5),
          10.5, 8.8, 12.9};
}
// 25 mm lens on a 2448 x 2048 sensor with 3.45 µm pixels: f = 25 / 0.00345 = 7246 px.
TestCamera pinhole_25mm() {
  return {"pinhole_25mm",
          make_pinhole_camera(2448, 2048, 7246.4, 7247.1, 1230.4, 1019.8, -0.12, 0.35, 2e-4, -1e-4,
                              -0.8),
          0.19, 0.16, 0.22};
}
// 6 mm wide-angle lens on the same sensor: f = 1739 px, strong barrel distortion (the
// corner sits at r ~ 0.9 distorted, ~1.25 undistorted).
TestCamera pinhole_wide() {
  return {"pinhole_wide",
          make_pinhole_camera(2448, 2048, 1750.2, 1749.6, 1223.7, 1025.2, -0.28, 0.09, 4e-4, -3e-4,
                              -0.012),
          1.0, 0.85, 1.0};
}
// Scheimpflug tilts like seed 003 Table 2 (tau_y = -0.2154 rad).
TestCamera scheimpflug_25mm() {
  TestCamera c = pinhole_25mm();
  const Eigen::VectorXd& p = c.camera.params;
  return {"scheimpflug_25mm",
          make_scheimpflug_camera(2448, 2048, p[0], p[1], p[2], p[3], 0.05, -0.2154, p[4], p[5],
                                  p[6], p[7], p[8]),
          c.box_x, c.box_y, c.r_scale};
}
TestCamera scheimpflug_wide() {
  TestCamera c = pinhole_wide();
  const Eigen::VectorXd& p = c.camera.params;
  return {"scheimpflug_wide",
          make_scheimpflug_camera(2448, 2048, p[0], p[1], p[2], p[3], 0.25, 0.1, p[4], p[5], p[6],
                                  p[7], p[8]),
          c.box_x, c.box_y, c.r_scale};
}

std::vector<TestCamera> all_cameras() {
  return {telecentric_mild(), telecentric_strong(), pinhole_25mm(),
          pinhole_wide(),     scheimpflug_25mm(),   scheimpflug_wide()};
}

double uniform(Rng& rng, double lo, double hi) { return lo + (hi - lo) * rng.uniform(); }

// A random point in the camera frame whose undistorted image lies in the sampling box.
Eigen::Vector3d random_point(Rng& rng, const TestCamera& tc) {
  const double a = uniform(rng, -tc.box_x, tc.box_x);
  const double b = uniform(rng, -tc.box_y, tc.box_y);
  const double z = uniform(rng, 80.0, 500.0);
  if (tc.camera.is_telecentric()) return {a, b, uniform(rng, -20.0, 20.0)};
  return {a * z, b * z, z};
}

// Natural scale of each parameter, for finite-difference steps.
Eigen::VectorXd param_scales(const TestCamera& tc) {
  const Camera& c = tc.camera;
  const double r = tc.r_scale;
  Eigen::VectorXd s(c.params.size());
  if (c.is_telecentric()) {
    s << c.params[0], 100, 100, 1 / (r * r), 1 / std::pow(r, 4), r, r;
    return s;
  }
  s.head<9>() << c.params[0], c.params[1], 100, 100, 1 / (r * r), 1 / std::pow(r, 4), 1 / r, 1 / r,
      1 / std::pow(r, 6);
  if (c.model == CameraModel::kScheimpflug) s.tail<2>() << 1.0, 1.0;
  return s;
}

// max over columns j of |fd - analytic|_inf / max(|analytic|_inf, floor_j). With floor 0 an
// all-zero analytic column must have an exactly zero FD column.
double column_relative_error(const Eigen::MatrixXd& analytic, const Eigen::MatrixXd& fd,
                             const Eigen::VectorXd& floor) {
  double worst = 0;
  for (Eigen::Index j = 0; j < analytic.cols(); ++j) {
    const double scale = std::max(analytic.col(j).lpNorm<Eigen::Infinity>(), floor[j]);
    const double diff = (fd.col(j) - analytic.col(j)).lpNorm<Eigen::Infinity>();
    worst = std::max(worst, scale > 0 ? diff / scale : (diff > 0 ? INFINITY : 0.0));
  }
  return worst;
}
double column_relative_error(const Eigen::MatrixXd& analytic, const Eigen::MatrixXd& fd) {
  return column_relative_error(analytic, fd, Eigen::VectorXd::Zero(analytic.cols()));
}

double distance_to_ray(const Ray& ray, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = p - ray.origin;
  return (d - d.dot(ray.direction) * ray.direction).norm();
}

cv::Matx33d camera_matrix(const Camera& c) {
  return {c.params[0], 0, c.params[2], 0, c.params[1], c.params[3], 0, 0, 1};
}

// OpenCV's distortion vector: 5 coefficients for the pinhole, 14 for the tilted model
// (k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4, tau_x, tau_y).
cv::Mat opencv_distortion(const Camera& c) {
  if (c.model == CameraModel::kPinhole)
    return (cv::Mat_<double>(1, 5) << c.params[4], c.params[5], c.params[6], c.params[7],
            c.params[8]);
  cv::Mat d = cv::Mat::zeros(1, 14, CV_64F);
  for (int i = 0; i < 5; ++i) d.at<double>(0, i) = c.params[4 + i];
  d.at<double>(0, 12) = c.params[9];
  d.at<double>(0, 13) = c.params[10];
  return d;
}

void expect_same(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const std::string& what) {
  ASSERT_EQ(a.rows(), b.rows()) << what;
  ASSERT_EQ(a.cols(), b.cols()) << what;
  for (Eigen::Index i = 0; i < a.rows(); ++i)
    for (Eigen::Index j = 0; j < a.cols(); ++j)
      EXPECT_EQ(a(i, j), b(i, j)) << what << " (" << i << ", " << j << ")";
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected InputError";
  return "";
}

// ------------------------------------------------------------------------------------------

TEST(CameraModelNames, RoundTripAndCounts) {
  for (CameraModel m :
       {CameraModel::kTelecentric, CameraModel::kPinhole, CameraModel::kScheimpflug}) {
    EXPECT_EQ(camera_model_from_string(to_string(m), "x"), m);
    EXPECT_EQ(static_cast<int>(param_names(m).size()), num_params(m));
  }
  EXPECT_EQ(num_params(CameraModel::kTelecentric), 7);
  EXPECT_EQ(num_params(CameraModel::kPinhole), 9);
  EXPECT_EQ(num_params(CameraModel::kScheimpflug), 11);
  EXPECT_EQ(param_names(CameraModel::kTelecentric).front(), "m_px_per_mm");
  EXPECT_EQ(param_names(CameraModel::kScheimpflug)[9], "tau_x");
  EXPECT_EQ(param_names(CameraModel::kScheimpflug)[10], "tau_y");
  const std::string msg = error_of([] { (void)camera_model_from_string("fisheye", "cam.json"); });
  EXPECT_THAT(msg, HasSubstr("cam.json"));
  EXPECT_THAT(msg, HasSubstr("'fisheye'"));
}

TEST(CameraConstructors, StorageOrderOfCameraH) {
  const Camera s = make_scheimpflug_camera(10, 20, 1, 2, 3, 4, 0.1, 0.2, 5, 6, 7, 8, 9);
  Eigen::VectorXd expected(11);
  expected << 1, 2, 3, 4, 5, 6, 7, 8, 9, 0.1, 0.2;
  expect_same(s.params, expected, "scheimpflug");
  EXPECT_EQ(s.width, 10);
  EXPECT_EQ(s.height, 20);
  const Camera t = make_telecentric_camera(10, 20, 1, 2, 3, 4, 5, 6, 7);
  Eigen::VectorXd et(7);
  et << 1, 2, 3, 4, 5, 6, 7;
  expect_same(t.params, et, "telecentric");
  EXPECT_TRUE(t.is_telecentric());
}

// Golden value computed by hand from the formula in camera.h: c = (1, 2), p = (4, 6):
// x_u = (3, 4), r² = 25, s = 1 + 1e-3·25 = 1.025, x_d = (1 + 3.075, 2 + 4.1) = (4.075, 6.1),
// u = 100·4.075 + 1000 = 1407.5, v = 100·6.1 + 800 = 1410.
TEST(Telecentric, HandComputedValueAndZIndependence) {
  constexpr double kHandTolPx = 1e-9;  // the decimals above are exact; only rounding remains
  const Camera c = make_telecentric_camera(2000, 1600, 100, 1000, 800, 1e-3, 0, 1, 2);
  for (double z : {-50.0, 0.0, 33.0}) {
    const auto uv = project(c, {4, 6, z});
    ASSERT_TRUE(uv.has_value());
    EXPECT_NEAR(uv->x(), 1407.5, kHandTolPx);
    EXPECT_NEAR(uv->y(), 1410.0, kHandTolPx);
  }
  const auto ray = back_project(c, {1407.5, 1410.0});
  ASSERT_TRUE(ray.has_value());
  EXPECT_NEAR(ray->origin.x(), 4.0, 1e-9);
  EXPECT_NEAR(ray->origin.y(), 6.0, 1e-9);
  EXPECT_EQ(ray->origin.z(), 0.0);
  EXPECT_EQ(ray->direction, Eigen::Vector3d(0, 0, 1));
}

TEST(CentralModels, MatchOpenCvProjectPoints) {
  constexpr int kPoints = 500;
  Rng rng(test::seed_from_test_name());
  for (const TestCamera& tc : all_cameras()) {
    if (tc.camera.is_telecentric()) continue;
    SCOPED_TRACE(tc.name);
    std::vector<cv::Point3d> object;
    for (int i = 0; i < kPoints; ++i) {
      const Eigen::Vector3d p = random_point(rng, tc);
      object.emplace_back(p.x(), p.y(), p.z());
    }
    std::vector<cv::Point2d> image;
    cv::Mat jacobian;
    cv::projectPoints(object, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), camera_matrix(tc.camera),
                      opencv_distortion(tc.camera), image, jacobian);
    double max_diff = 0, max_jac = 0;
    for (int i = 0; i < kPoints; ++i) {
      Eigen::Matrix<double, 2, 3> j_point;
      Eigen::Matrix<double, 2, Eigen::Dynamic> j_params;
      const auto uv =
          project(tc.camera, {object[i].x, object[i].y, object[i].z}, &j_point, &j_params);
      ASSERT_TRUE(uv.has_value()) << i;
      max_diff =
          std::max({max_diff, std::abs(uv->x() - image[i].x), std::abs(uv->y() - image[i].y)});
      // OpenCV's Jacobian rows 2i, 2i+1; columns: rvec(3), tvec(3), f(2), c(2), distortion.
      // With rvec = tvec = 0, d/dtvec is d/dpoint.
      Eigen::MatrixXd ours(2, 3 + j_params.cols());
      ours << j_point, j_params;
      Eigen::MatrixXd theirs(2, 3 + j_params.cols());
      for (int r = 0; r < 2; ++r) {
        const double* row = jacobian.ptr<double>(2 * i + r);
        for (int k = 0; k < 3; ++k) theirs(r, k) = row[3 + k];
        for (int k = 0; k < 4; ++k) theirs(r, 3 + k) = row[6 + k];
        for (int k = 0; k < 5; ++k) theirs(r, 7 + k) = row[10 + k];
        if (tc.camera.model == CameraModel::kScheimpflug)
          for (int k = 0; k < 2; ++k) theirs(r, 12 + k) = row[10 + 12 + k];
      }
      max_jac = std::max(max_jac, column_relative_error(ours, theirs));
    }
    std::printf(
        "[ measured ] %s: max |ours - cv::projectPoints| = %.3g px, max rel. Jacobian "
        "difference to OpenCV = %.3g\n",
        tc.name.c_str(), max_diff, max_jac);
    EXPECT_LT(max_diff, kOpenCvTolPx);
    EXPECT_LT(max_jac, kOpenCvJacobianRelTol);
  }
}

TEST(AllModels, JacobiansMatchCentralFiniteDifferences) {
  constexpr int kPoints = 300;
  Rng rng(test::seed_from_test_name());
  for (const TestCamera& tc : all_cameras()) {
    SCOPED_TRACE(tc.name);
    const Eigen::VectorXd scales = param_scales(tc);
    double worst_point = 0, worst_params = 0;
    for (int i = 0; i < kPoints; ++i) {
      const Eigen::Vector3d p = random_point(rng, tc);
      Eigen::Matrix<double, 2, 3> j_point;
      Eigen::Matrix<double, 2, Eigen::Dynamic> j_params;
      ASSERT_TRUE(project(tc.camera, p, &j_point, &j_params).has_value());
      ASSERT_EQ(j_params.cols(), tc.camera.params.size());

      Eigen::MatrixXd fd_point(2, 3);
      const double point_scale = tc.camera.is_telecentric() ? 10.0 : p.norm();
      for (int k = 0; k < 3; ++k) {
        const double h = kFdRelStep * point_scale;
        Eigen::Vector3d hi = p, lo = p;
        hi[k] += h;
        lo[k] -= h;
        const auto uh = project(tc.camera, hi), ul = project(tc.camera, lo);
        ASSERT_TRUE(uh && ul);
        fd_point.col(k) = (*uh - *ul) / (2 * h);
      }
      Eigen::MatrixXd fd_params(2, tc.camera.params.size());
      Eigen::VectorXd floor(tc.camera.params.size());
      for (Eigen::Index k = 0; k < tc.camera.params.size(); ++k) {
        const double h = kFdRelStep * scales[k];
        floor[k] = kMinFdEffectPx / h;
        Camera hi = tc.camera, lo = tc.camera;
        hi.params[k] += h;
        lo.params[k] -= h;
        const auto uh = project(hi, p), ul = project(lo, p);
        ASSERT_TRUE(uh && ul);
        fd_params.col(k) = (*uh - *ul) / (2 * h);
      }
      worst_point = std::max(worst_point, column_relative_error(j_point, fd_point));
      worst_params = std::max(worst_params, column_relative_error(j_params, fd_params, floor));
    }
    std::printf("[ measured ] %s: max FD rel. error d_uv_d_point %.3g, d_uv_d_params %.3g\n",
                tc.name.c_str(), worst_point, worst_params);
    EXPECT_LT(worst_point, kJacobianRelTol);
    EXPECT_LT(worst_params, kJacobianRelTol);
  }
}

// Every pixel of a grid that includes the four corners and the edges: back-project, then
// project points of the ray at several depths back to the same pixel.
TEST(AllModels, BackProjectThenProjectOverWholeImage) {
  constexpr int kNu = 41, kNv = 35;
  for (const TestCamera& tc : all_cameras()) {
    SCOPED_TRACE(tc.name);
    const Camera& c = tc.camera;
    double worst_px = 0;
    for (int i = 0; i < kNu; ++i) {
      for (int j = 0; j < kNv; ++j) {
        const Eigen::Vector2d uv(i * (c.width - 1.0) / (kNu - 1), j * (c.height - 1.0) / (kNv - 1));
        const auto ray = back_project(c, uv);
        ASSERT_TRUE(ray.has_value()) << uv.transpose();
        EXPECT_NEAR(ray->direction.norm(), 1.0, 1e-15);
        for (double depth : {-20.0, 50.0, 300.0, 2000.0}) {
          if (!c.is_telecentric() && depth <= 0) continue;
          // Central models: depth is z, so t = z / direction.z.
          const double t = c.is_telecentric() ? depth : depth / ray->direction.z();
          const auto back = project(c, ray->at(t));
          ASSERT_TRUE(back.has_value());
          worst_px = std::max(worst_px, (*back - uv).norm());
        }
      }
    }
    std::printf(
        "[ measured ] %s: max |project(back_project(uv) ray point) - uv| = %.3g px over "
        "%d x %d grid incl. corners\n",
        tc.name.c_str(), worst_px, kNu, kNv);
    EXPECT_LT(worst_px, kRoundTripPx);
  }
}

TEST(AllModels, ProjectThenBackProjectGivesRayThroughPoint) {
  constexpr int kPoints = 500;
  Rng rng(test::seed_from_test_name());
  for (const TestCamera& tc : all_cameras()) {
    SCOPED_TRACE(tc.name);
    double worst_mm = 0;
    int in_image = 0;
    for (int i = 0; i < kPoints; ++i) {
      const Eigen::Vector3d p = random_point(rng, tc);
      const auto uv = project(tc.camera, p);
      ASSERT_TRUE(uv.has_value());
      const auto ray = back_project(tc.camera, *uv);
      ASSERT_TRUE(ray.has_value()) << uv->transpose();
      worst_mm = std::max(worst_mm, distance_to_ray(*ray, p));
      if (uv->x() >= 0 && uv->y() >= 0 && uv->x() <= tc.camera.width - 1 &&
          uv->y() <= tc.camera.height - 1)
        ++in_image;
    }
    std::printf(
        "[ measured ] %s: max distance of p to back_project(project(p)) = %.3g mm "
        "(%d of %d points inside the image)\n",
        tc.name.c_str(), worst_mm, in_image, kPoints);
    EXPECT_LT(worst_mm, kRoundTripMm);
    // The sampling box must cover most of the image, or the test would miss the field edge.
    EXPECT_GT(in_image, kPoints / 2);
  }
}

TEST(Scheimpflug, ZeroTiltEqualsPinholeExactly) {
  Rng rng(test::seed_from_test_name());
  for (const TestCamera& tc : {pinhole_25mm(), pinhole_wide()}) {
    SCOPED_TRACE(tc.name);
    const Eigen::VectorXd& p = tc.camera.params;
    const Camera s = make_scheimpflug_camera(tc.camera.width, tc.camera.height, p[0], p[1], p[2],
                                             p[3], 0.0, 0.0, p[4], p[5], p[6], p[7], p[8]);
    for (int i = 0; i < 200; ++i) {
      const Eigen::Vector3d point = random_point(rng, tc);
      Eigen::Matrix<double, 2, 3> jp_pin, jp_s;
      Eigen::Matrix<double, 2, Eigen::Dynamic> jk_pin, jk_s;
      const auto a = project(tc.camera, point, &jp_pin, &jk_pin);
      const auto b = project(s, point, &jp_s, &jk_s);
      ASSERT_TRUE(a && b);
      expect_same(*a, *b, "uv");
      expect_same(jp_pin, jp_s, "d_uv_d_point");
      expect_same(jk_pin, jk_s.leftCols<9>(), "d_uv_d_params");
      const auto ra = back_project(tc.camera, *a);
      const auto rb = back_project(s, *a);
      ASSERT_TRUE(ra && rb);
      expect_same(ra->direction, rb->direction, "ray");
    }
  }
}

TEST(CentralModels, PointNotInFrontGivesNullopt) {
  for (const TestCamera& tc : {pinhole_25mm(), scheimpflug_wide()}) {
    SCOPED_TRACE(tc.name);
    const Eigen::Matrix<double, 2, 3> sentinel = Eigen::Matrix<double, 2, 3>::Constant(7.0);
    Eigen::Matrix<double, 2, 3> j = sentinel;
    EXPECT_FALSE(project(tc.camera, {1, 2, 0}, &j).has_value());
    EXPECT_FALSE(project(tc.camera, {1, 2, -100}).has_value());
    EXPECT_FALSE(project(tc.camera, {0, 0, -1e-300}).has_value());
    EXPECT_EQ(j, sentinel) << "Jacobian must stay untouched";
    EXPECT_TRUE(project(tc.camera, {0, 0, 1e-3}).has_value());
  }
}

TEST(AllModels, NonFiniteInputGivesNullopt) {
  for (const TestCamera& tc : all_cameras()) {
    SCOPED_TRACE(tc.name);
    EXPECT_FALSE(project(tc.camera, {NAN, 0, 100}).has_value());
    EXPECT_FALSE(project(tc.camera, {0, INFINITY, 100}).has_value());
    EXPECT_FALSE(project(tc.camera, {0, 0, NAN}).has_value());
    EXPECT_FALSE(back_project(tc.camera, {NAN, 10}).has_value());
  }
}

// k1 = -50 folds the radial polynomial at r = 1/sqrt(150) = 0.082 (distorted radius at most
// 0.054), while the image corner is at r ~ 0.22: those pixels have no physical preimage.
TEST(CentralModels, AbsurdDistortionGivesNullopt) {
  for (CameraModel model : {CameraModel::kPinhole, CameraModel::kScheimpflug}) {
    SCOPED_TRACE(to_string(model));
    Camera c =
        model == CameraModel::kPinhole
            ? make_pinhole_camera(2448, 2048, 7246.4, 7246.4, 1223.5, 1023.5, -50)
            : make_scheimpflug_camera(2448, 2048, 7246.4, 7246.4, 1223.5, 1023.5, 0.05, -0.2, -50);
    EXPECT_FALSE(back_project(c, {0, 0}).has_value());
    EXPECT_FALSE(back_project(c, {2447, 2047}).has_value());
    // Beyond the fold project() refuses too: the pixel would belong to another point.
    EXPECT_FALSE(project(c, {0.15 * 100, 0, 100}).has_value());
    // Inside the fold radius the model is still invertible.
    const auto uv = project(c, {0.02 * 100, 0.01 * 100, 100});
    ASSERT_TRUE(uv.has_value());
    EXPECT_TRUE(back_project(c, *uv).has_value());
  }
}

TEST(Telecentric, AbsurdDistortionGivesNullopt) {
  // k1 = -0.01 /mm² folds at r = 5.8 mm (distorted radius <= 3.8 mm); corners are at 12.9 mm.
  const Camera c = make_telecentric_camera(2456, 2058, 124.35, 1228.3, 1027.6, -0.01);
  EXPECT_FALSE(back_project(c, {0, 0}).has_value());
  EXPECT_FALSE(project(c, {8, 0, 0}).has_value());
  EXPECT_TRUE(back_project(c, {1300, 1000}).has_value());
}

// Non-convergence within the iteration budget is nullopt, not a half-converged ray.
TEST(AllModels, NewtonBudgetExhaustedGivesNullopt) {
  for (const TestCamera& tc : {telecentric_strong(), pinhole_wide(), scheimpflug_wide()}) {
    SCOPED_TRACE(tc.name);
    const Eigen::Vector2d corner(0, 0);
    EXPECT_TRUE(back_project(tc.camera, corner).has_value());
    BackProjectOptions one;
    one.max_iterations = 1;
    EXPECT_FALSE(back_project(tc.camera, corner, one).has_value());
    BackProjectOptions none;
    none.max_iterations = 0;
    EXPECT_FALSE(back_project(tc.camera, corner, none).has_value());
  }
}

TEST(AllModels, HotPathDoesNotAllocate) {
  Rng rng(test::seed_from_test_name());
  for (const TestCamera& tc : all_cameras()) {
    SCOPED_TRACE(tc.name);
    std::vector<Eigen::Vector3d> points;
    for (int i = 0; i < 100; ++i) points.push_back(random_point(rng, tc));
    Eigen::Matrix<double, 2, 3> j_point;
    const long before = g_allocations.load();
    double sink = 0;
    for (const auto& p : points) {
      const auto uv = project(tc.camera, p, &j_point);
      const auto ray = back_project(tc.camera, *uv);
      sink += ray->direction.x();
    }
    const long after = g_allocations.load();
    EXPECT_EQ(after - before, 0);
    EXPECT_TRUE(std::isfinite(sink));
  }
}

TEST(Camera, WrongParameterCountThrows) {
  Camera c = pinhole_25mm().camera;
  c.params.conservativeResize(5);
  EXPECT_THAT(error_of([&] { (void)project(c, {0, 0, 1}); }), HasSubstr("9 parameters"));
  EXPECT_THAT(error_of([&] { (void)back_project(c, {0, 0}); }), HasSubstr("got 5"));
}

// ------------------------------------------------------------------------------------------
// validate()

TEST(CameraValidate, AcceptsTestCameras) {
  for (const TestCamera& tc : all_cameras()) EXPECT_NO_THROW(tc.camera.validate(tc.name));
}

TEST(CameraValidate, EachRuleNamesTheField) {
  struct Case {
    std::string name;
    Camera camera;
    std::string expected;
  };
  std::vector<Case> cases;
  auto with = [](Camera c, int index, double value) {
    c.params[index] = value;
    return c;
  };
  const Camera tel = telecentric_mild().camera;
  const Camera pin = pinhole_25mm().camera;
  const Camera sch = scheimpflug_25mm().camera;
  Camera short_params = pin;
  short_params.params.conservativeResize(8);
  Camera zero_width = pin;
  zero_width.width = 0;
  Camera neg_height = tel;
  neg_height.height = -3;
  cases.push_back({"count", short_params, "needs 9 parameters, got 8"});
  cases.push_back({"nan", with(pin, 6, NAN), "params.p1 must be finite"});
  cases.push_back({"inf", with(tel, 5, INFINITY), "params.xd_mm must be finite"});
  cases.push_back({"m", with(tel, 0, 0.0), "params.m_px_per_mm"});
  cases.push_back({"fx", with(pin, 0, -7000), "params.fx"});
  cases.push_back({"fy", with(sch, 1, 0.0), "params.fy"});
  cases.push_back({"width", zero_width, "width must be > 0"});
  cases.push_back({"height", neg_height, "height must be > 0"});
  cases.push_back({"tau_x", with(sch, 9, 0.7854), "params.tau_x"});
  cases.push_back({"tau_y", with(sch, 10, -0.7854), "params.tau_y"});
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string msg = error_of([&] { c.camera.validate("calib.json: camera"); });
    EXPECT_THAT(msg, HasSubstr("calib.json: camera"));
    EXPECT_THAT(msg, HasSubstr(c.expected));
  }
  // Just inside the tilt limit is valid.
  EXPECT_NO_THROW(with(sch, 9, 0.785).validate("x"));
}

TEST(BackProjectOptionsValidate, NamesTheField) {
  EXPECT_NO_THROW(BackProjectOptions{}.validate("opts"));
  BackProjectOptions a;
  a.max_iterations = -1;
  EXPECT_THAT(error_of([&] { a.validate("opts"); }), HasSubstr("max_iterations"));
  BackProjectOptions b;
  b.tolerance_px = 0;
  EXPECT_THAT(error_of([&] { b.validate("opts"); }), HasSubstr("tolerance_px"));
  b.tolerance_px = NAN;
  EXPECT_THAT(error_of([&] { b.validate("opts"); }), HasSubstr("tolerance_px"));
}

// ------------------------------------------------------------------------------------------
// JSON

TEST(CameraJson, RoundTripIsExact) {
  for (const TestCamera& tc : all_cameras()) {
    SCOPED_TRACE(tc.name);
    const Json j = to_json(tc.camera);
    EXPECT_EQ(j.at("model"), to_string(tc.camera.model));
    const auto& names = param_names(tc.camera.model);
    ASSERT_EQ(j.at("params").size(), names.size());
    for (std::size_t i = 0; i < names.size(); ++i)
      EXPECT_EQ(j.at("params").at(names[i]).get<double>(), tc.camera.params[i]) << names[i];
    // Through text, as on disk: shortest round-trip decimal representation.
    const Camera back = camera_from_json(parse_json(dump_json(j), "cam.json"), "cam.json");
    EXPECT_EQ(back.model, tc.camera.model);
    EXPECT_EQ(back.width, tc.camera.width);
    EXPECT_EQ(back.height, tc.camera.height);
    expect_same(back.params, tc.camera.params, "params");
  }
}

TEST(CameraJson, ErrorsNameTheField) {
  const Json good = to_json(scheimpflug_25mm().camera);
  auto message = [](const Json& j) {
    return error_of([&] { (void)camera_from_json(j, "calib.json: camera"); });
  };
  {
    Json j = good;
    j["focal_mm"] = 25;
    const std::string msg = message(j);
    EXPECT_THAT(msg, HasSubstr("unknown field"));
    EXPECT_THAT(msg, HasSubstr("'focal_mm'"));
  }
  {
    Json j = good;
    j["params"]["k4"] = 0.0;
    const std::string msg = message(j);
    EXPECT_THAT(msg, HasSubstr("calib.json: camera.params"));
    EXPECT_THAT(msg, HasSubstr("'k4'"));
  }
  {
    Json j = good;
    j["params"].erase("tau_y");
    const std::string msg = message(j);
    EXPECT_THAT(msg, HasSubstr("calib.json: camera.params"));
    EXPECT_THAT(msg, HasSubstr("missing parameter(s) 'tau_y'"));
  }
  {
    // A typo: the message names both the missing and the unknown name.
    Json j = good;
    j["params"].erase("fx");
    j["params"]["fxx"] = 7000;
    const std::string msg = message(j);
    EXPECT_THAT(msg, HasSubstr("'fx'"));
    EXPECT_THAT(msg, HasSubstr("'fxx'"));
  }
  {
    Json j = good;
    j["model"] = "pinhol";
    const std::string msg = message(j);
    EXPECT_THAT(msg, HasSubstr("calib.json: camera.model"));
    EXPECT_THAT(msg, HasSubstr("'pinhol'"));
  }
  {
    // A pinhole model with Scheimpflug parameters: tau_x, tau_y are unknown fields.
    Json j = good;
    j["model"] = "pinhole";
    const std::string msg = message(j);
    EXPECT_THAT(msg, HasSubstr("'tau_x'"));
  }
  {
    Json j = good;
    j.erase("model");
    EXPECT_THAT(message(j), HasSubstr("calib.json: camera.model: required field is missing"));
  }
  {
    Json j = good;
    j["width"] = 2448.5;
    EXPECT_THAT(message(j), HasSubstr("calib.json: camera.width"));
  }
  {
    Json j = good;
    j["height"] = 0;
    EXPECT_THAT(message(j), HasSubstr("calib.json: camera.height"));
  }
  {
    Json j = good;
    j["params"]["k1"] = "0.1";
    EXPECT_THAT(message(j), HasSubstr("calib.json: camera.params.k1"));
  }
  {
    // Values that parse but fail validate().
    Json j = good;
    j["params"]["fx"] = -7000.0;
    EXPECT_THAT(message(j), HasSubstr("params.fx"));
    j = good;
    j["params"]["tau_y"] = 1.0;
    EXPECT_THAT(message(j), HasSubstr("params.tau_y"));
  }
  { EXPECT_THAT(message(Json::array({1, 2})), HasSubstr("expected a JSON object")); }
}

}  // namespace
}  // namespace tracemet
