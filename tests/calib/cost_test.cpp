// Tests of the calibration's residual: the pose transform and its Jacobian (against finite
// differences and ceres::AngleAxisRotatePoint), the Ceres cost function's analytic Jacobians
// against central finite differences for all central models, and the tilted model through
// the cost function against cv::projectPoints with CALIB_TILTED_MODEL.
#include <ceres/jet.h>
#include <ceres/rotation.h>
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "calib/pose.h"
#include "calib/reprojection_cost.h"
#include "camera/camera.h"
#include "core/random.h"
#include "test_util.h"

namespace tracemet {
namespace {

// Central differences with a relative step h: truncation O(h²) ~ 1e-10 relative, rounding
// ~1e-16 · |value| / h ~ 1e-11 · |value|; 1e-6 relative to the column's size leaves margin
// (the same bound as tests/camera).
constexpr double kFdRelStep = 1e-5;
constexpr double kJacobianRelTol = 1e-6;
// Rotation and its Jacobian against Ceres' own angle-axis code (Jets): two exact evaluations
// of the same formula, so only rounding separates them.
constexpr double kCeresRotationTol = 1e-12;
// Issue 3: the tilted model through our pipeline equals cv::projectPoints to 1e-9 px.
constexpr double kOpenCvTolPx = 1e-9;

Vector6d random_pose(Rng& rng, double angle) {
  Eigen::Vector3d axis(rng.normal(), rng.normal(), rng.normal());
  axis.normalize();
  Vector6d pose;
  pose << angle * axis, 30 * (2 * rng.uniform() - 1), 20 * (2 * rng.uniform() - 1),
      400 + 100 * rng.uniform();
  return pose;
}

// Angles from tiny (series branch) to near π.
const std::vector<double> kAngles = {0.0, 1e-7, 5e-5, 2e-4, 0.3, 1.2, 2.5, 3.1};

TEST(PoseTransform, MatchesCeresAngleAxisRotatePointWithJets) {
  Rng rng(test::seed_from_test_name());
  using Jet = ceres::Jet<double, 3>;
  for (double angle : kAngles) {
    // Ceres evaluates the closed form down to θ² > eps, losing ~eps/θ² relative precision in
    // its Jet derivative for tiny θ; our series branch there is checked by finite differences
    // (ReprojectionCost test), so Ceres is the reference only at 0 and for θ >= 1e-3.
    if (angle > 0 && angle < 1e-3) continue;
    const Vector6d pose = random_pose(rng, angle);
    const Eigen::Vector3d p(40 * rng.uniform(), 30 * rng.uniform(), 0.0);
    Eigen::Matrix<double, 3, 6> j;
    const Eigen::Vector3d q = transform_point(pose, p, &j);
    Jet w[3], pj[3], out[3];
    for (int i = 0; i < 3; ++i) {
      w[i] = Jet(pose[i], i);
      pj[i] = Jet(p[i]);
    }
    ceres::AngleAxisRotatePoint(w, pj, out);
    for (int r = 0; r < 3; ++r) {
      EXPECT_NEAR(q[r], out[r].a + pose[3 + r], kCeresRotationTol * 500) << "angle " << angle;
      for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(j(r, c), out[r].v[c], kCeresRotationTol * 100)
            << "angle " << angle << " d" << r << "/dw" << c;
    }
    EXPECT_TRUE(j.rightCols<3>().isIdentity());
  }
}

TEST(PoseTransform, RotationRoundTripAndOpenCvRodrigues) {
  Rng rng(test::seed_from_test_name());
  for (double angle : kAngles) {
    const Vector6d pose = random_pose(rng, angle);
    const Eigen::Matrix3d r = angle_axis_to_rotation(pose.head<3>());
    EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 1e-14);
    EXPECT_LT((rotation_to_angle_axis(r) - pose.head<3>()).norm(), 1e-9) << angle;
    cv::Mat rvec = (cv::Mat_<double>(3, 1) << pose[0], pose[1], pose[2]), rmat;
    cv::Rodrigues(rvec, rmat);
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) EXPECT_NEAR(r(a, b), rmat.at<double>(a, b), 1e-14) << angle;
  }
}

struct CostCase {
  std::string name;
  Camera camera;
};

std::vector<CostCase> cost_cases() {
  return {
      {"pinhole", make_pinhole_camera(2448, 2048, 7246.4, 7248.1, 1230.2, 1019.6, -0.08, 0.3, 2e-4,
                                      -1e-4, 0.05)},
      {"wide_angle", make_pinhole_camera(1920, 1200, 1105.3, 1104.1, 962.4, 597.8, -0.28, 0.09,
                                         5e-4, -3e-4, -0.012)},
      {"scheimpflug", make_scheimpflug_camera(2448, 2048, 5012.0, 5008.5, 1221.0, 1030.5, 0.06,
                                              -0.17, -0.3, 0.2, 1e-4, -2e-4, 0.01)},
  };
}

// Natural scale of each parameter for the finite-difference step.
double param_scale(const Camera& c, int i) {
  const double v = std::abs(c.params[i]);
  return v > 1e-3 ? v : 1e-2;
}

TEST(ReprojectionCost, AnalyticJacobiansMatchCentralDifferences) {
  Rng rng(test::seed_from_test_name());
  for (const CostCase& cc : cost_cases()) {
    const int n = num_params(cc.camera.model);
    for (double angle : kAngles) {
      Vector6d pose = random_pose(rng, angle);
      pose.tail<3>() << 5 * rng.normal(), 5 * rng.normal(), 450;
      const Eigen::Vector3d p(60 * (2 * rng.uniform() - 1), 40 * (2 * rng.uniform() - 1), 0.0);
      // Observation near the prediction (the Jacobian does not depend on it).
      const Eigen::Vector2d obs(1000.5, 900.25);
      const double sigma = 0.07;
      const ReprojectionCost cost(cc.camera.model, cc.camera.width, cc.camera.height, p, obs,
                                  sigma);
      Eigen::VectorXd cam = cc.camera.params;
      double r0[2];
      Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor> j_cam(2, n);
      Eigen::Matrix<double, 2, 6, Eigen::RowMajor> j_pose;
      const double* params[2] = {cam.data(), pose.data()};
      double* jac[2] = {j_cam.data(), j_pose.data()};
      ASSERT_TRUE(cost.Evaluate(params, r0, jac)) << cc.name << " angle " << angle;

      const auto residual = [&](const Eigen::VectorXd& c, const Vector6d& q) {
        double r[2];
        const double* ps[2] = {c.data(), q.data()};
        EXPECT_TRUE(cost.Evaluate(ps, r, nullptr));
        return Eigen::Vector2d(r[0], r[1]);
      };
      for (int i = 0; i < n; ++i) {
        const double h = kFdRelStep * param_scale(cc.camera, i);
        Eigen::VectorXd cp = cam, cm = cam;
        cp[i] += h;
        cm[i] -= h;
        const Eigen::Vector2d fd = (residual(cp, pose) - residual(cm, pose)) / (2 * h);
        const double scale = std::max(fd.norm(), 1e-3 / h);
        EXPECT_LT((fd - j_cam.col(i)).norm(), kJacobianRelTol * scale)
            << cc.name << " angle " << angle << " param " << param_names(cc.camera.model)[i];
      }
      for (int i = 0; i < 6; ++i) {
        const double h = kFdRelStep * (i < 3 ? 1.0 : 100.0);
        Vector6d qp = pose, qm = pose;
        qp[i] += h;
        qm[i] -= h;
        const Eigen::Vector2d fd = (residual(cam, qp) - residual(cam, qm)) / (2 * h);
        EXPECT_LT((fd - j_pose.col(i)).norm(), kJacobianRelTol * std::max(fd.norm(), 1.0))
            << cc.name << " angle " << angle << " pose " << i;
      }
      // The residual is (uv - obs) / sigma.
      const auto uv = project(cc.camera, transform_point(pose, p));
      ASSERT_TRUE(uv.has_value());
      EXPECT_NEAR(r0[0], (uv->x() - obs.x()) / sigma, 1e-9);
      EXPECT_NEAR(r0[1], (uv->y() - obs.y()) / sigma, 1e-9);
    }
  }
}

TEST(ReprojectionCost, TiltedModelEqualsOpenCvProjectPoints) {
  Rng rng(test::seed_from_test_name());
  const Camera cam = cost_cases()[2].camera;
  const double* c = cam.params.data();
  const cv::Mat k = (cv::Mat_<double>(3, 3) << c[0], 0, c[2], 0, c[1], c[3], 0, 0, 1);
  // OpenCV's 14-coefficient order: k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4 tau_x tau_y.
  cv::Mat dist = cv::Mat::zeros(1, 14, CV_64F);
  for (int i = 0; i < 5; ++i) dist.at<double>(i) = c[4 + i];
  dist.at<double>(12) = c[9];
  dist.at<double>(13) = c[10];
  double worst = 0;
  for (double angle : kAngles) {
    const Vector6d pose = random_pose(rng, std::min(angle, 0.9));  // target faces the camera
    std::vector<cv::Point3d> object;
    std::vector<Eigen::Vector3d> object_eigen;
    for (int i = 0; i < 20; ++i) {
      object_eigen.emplace_back(60 * (2 * rng.uniform() - 1), 40 * (2 * rng.uniform() - 1), 0);
      object.emplace_back(object_eigen.back().x(), object_eigen.back().y(), 0);
    }
    const cv::Mat rvec = (cv::Mat_<double>(3, 1) << pose[0], pose[1], pose[2]);
    const cv::Mat tvec = (cv::Mat_<double>(3, 1) << pose[3], pose[4], pose[5]);
    std::vector<cv::Point2d> image;
    cv::projectPoints(object, rvec, tvec, k, dist, image);
    for (std::size_t i = 0; i < object.size(); ++i) {
      // obs = 0, sigma = 1: the residual is the predicted pixel.
      const ReprojectionCost cost(cam.model, cam.width, cam.height, object_eigen[i],
                                  Eigen::Vector2d::Zero(), 1.0);
      double r[2];
      const double* params[2] = {cam.params.data(), pose.data()};
      ASSERT_TRUE(cost.Evaluate(params, r, nullptr));
      worst = std::max({worst, std::abs(r[0] - image[i].x), std::abs(r[1] - image[i].y)});
    }
  }
  std::printf("tilted model vs cv::projectPoints: worst difference %.3g px\n", worst);
  EXPECT_LT(worst, kOpenCvTolPx);
}

}  // namespace
}  // namespace tracemet
