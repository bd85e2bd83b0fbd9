// The Scheimpflug start of calib/tilt_start.h: the tilted camera equivalent to a pinhole
// solution, and the tilt that a pinhole fit's decentred distortion implies.
#include "calib/tilt_start.h"

#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>
#include <opencv2/calib3d.hpp>

#include "calib_synth.h"
#include "test_util.h"

namespace tracemet {
namespace {

// The simulator's Scheimpflug camera (acquire/sim/configs/scheimpflug_step_master.json):
// f = 7246 px on 2456 x 2058 px, k1 = -0.08, sensor tilted 0.05 rad about x.
Camera sim_scheimpflug_camera(double tau_x, double tau_y) {
  return make_scheimpflug_camera(2456, 2058, 7246.376811594203, 7246.376811594203, 1227.5, 1028.5,
                                 tau_x, tau_y, -0.08);
}

// The identity K'·R = K·projZ(R)·R (tilt_start.h) is exact: only rounding remains.
constexpr double kExactPx = 1e-8;

TEST(TiltStart, EquivalentTiltedCameraReproducesThePinholeProjection) {
  const Camera pinhole =
      make_pinhole_camera(2448, 2048, 5012.0, 5008.5, 1221.0, 1030.5, 0, 0, 0, 0, 0);
  const Target target = test::make_target(TargetType::kChessboard, 9, 11, 8.0);
  test::ViewGeometry g;
  g.num_views = 5;
  Rng rng(test::seed_from_test_name());
  const auto poses = test::random_poses(pinhole, target, g, rng);
  std::vector<Vector6d> pose_vectors;
  for (const auto& p : poses) pose_vectors.push_back(p.to_vector());

  for (const Eigen::Vector2d& tau : {Eigen::Vector2d(0.06, -0.17), Eigen::Vector2d(-0.3, 0.2)}) {
    const calib_detail::TiltedStart s =
        calib_detail::tilted_equivalent(pinhole.params, pose_vectors, tau.x(), tau.y(), false);
    ASSERT_EQ(s.camera.size(), 11);
    EXPECT_EQ(s.camera[9], tau.x());
    EXPECT_EQ(s.camera[10], tau.y());
    Camera tilted = pinhole;
    tilted.model = CameraModel::kScheimpflug;
    tilted.params = s.camera;
    double worst = 0;
    for (std::size_t v = 0; v < poses.size(); ++v) {
      for (const auto& p : object_points(target)) {
        const auto a = project(pinhole, transform_point(pose_vectors[v], p));
        const auto b = project(tilted, transform_point(s.poses[v], p));
        ASSERT_TRUE(a && b);
        worst = std::max(worst, (*a - *b).norm());
      }
    }
    std::printf("tau (%.2f, %.2f): worst difference %.3g px\n", tau.x(), tau.y(), worst);
    EXPECT_LT(worst, kExactPx);
  }
}

// The tangential terms that remain after the tilt: those of the decentring c(τ) are removed,
// so the decentring's own tilt leaves p1 = p2 = 0 exactly (the inverse formula).
TEST(TiltStart, TiltOfTheDecentringLeavesNoTangentialTerms) {
  Eigen::VectorXd p(9);
  p << 7246.0, 7246.0, 1227.5, 665.0, -0.08, 0.1, 0.004, -0.0012, 0.0;
  const auto tau = calib_detail::tilt_from_decentering(p);
  ASSERT_TRUE(tau.has_value());
  const auto s = calib_detail::tilted_equivalent(p, {}, tau->x(), tau->y(), true);
  EXPECT_NEAR(s.camera[6], 0.0, 1e-15);
  EXPECT_NEAR(s.camera[7], 0.0, 1e-15);
  // No radial distortion to be decentred: no tilt.
  p[4] = 0;
  EXPECT_FALSE(calib_detail::tilt_from_decentering(p).has_value());
}

// OpenCV's pinhole fit (with p1, p2) of exact images of a tilted camera: its tangential terms
// give the tilt. The tolerance is the second-order remainder of tilt_start.h (k1·c² terms and
// the decentred k2, k3 that p1, p2 cannot take up), measured 0.2 mrad for the sim camera with
// τ = (0.05, 0) and 4.4 mrad with τ = (-0.04, 0.06) on these poses; the bounds leave a factor
// > 2. The refinement starts there and removes the rest.
TEST(TiltStart, PinholeFitOfATiltedCameraGivesItsTilt) {
  const Target target = test::make_target(TargetType::kChessboard, 6, 7, 1.5);
  struct Case {
    Eigen::Vector2d tau;
    double tol_rad;
  };
  for (const Case& c : {Case{{0.05, 0.0}, 5e-4}, Case{{-0.04, 0.06}, 1e-2}}) {
    const Camera camera = sim_scheimpflug_camera(c.tau.x(), c.tau.y());
    test::ViewGeometry g;
    g.num_views = 15;
    Rng rng(test::seed_from_test_name());
    const auto poses = test::random_poses(camera, target, g, rng);
    std::vector<std::vector<cv::Point3f>> object(poses.size());
    std::vector<std::vector<cv::Point2f>> image(poses.size());
    for (std::size_t v = 0; v < poses.size(); ++v) {
      for (const auto& p : object_points(target)) {
        const auto uv = project(camera, poses[v].isometry() * p);
        ASSERT_TRUE(uv);
        object[v].emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), 0.0f);
        image[v].emplace_back(static_cast<float>(uv->x()), static_cast<float>(uv->y()));
      }
    }
    cv::Mat k, dist;
    std::vector<cv::Mat> rvecs, tvecs;
    (void)cv::calibrateCamera(
        object, image, cv::Size(camera.width, camera.height), k, dist, rvecs, tvecs, 0,
        cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, DBL_EPSILON));
    Eigen::VectorXd p(9);
    p << k.at<double>(0, 0), k.at<double>(1, 1), k.at<double>(0, 2), k.at<double>(1, 2),
        dist.at<double>(0), dist.at<double>(1), dist.at<double>(2), dist.at<double>(3),
        dist.at<double>(4);
    const auto tau = calib_detail::tilt_from_decentering(p);
    ASSERT_TRUE(tau.has_value());
    std::printf("true tau (%.3f, %.3f): from the pinhole fit (%.5f, %.5f)\n", c.tau.x(), c.tau.y(),
                tau->x(), tau->y());
    EXPECT_NEAR(tau->x(), c.tau.x(), c.tol_rad);
    EXPECT_NEAR(tau->y(), c.tau.y(), c.tol_rad);
  }
}

}  // namespace
}  // namespace tracemet
