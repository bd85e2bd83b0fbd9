// Triangulation against exact synthetic geometry: points on the laser plane are projected with
// the camera model and must come back from triangulate_pixel; golden values are the points
// themselves, so the tolerances only cover floating-point rounding and the Newton stop.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "core/error.h"
#include "test_util.h"
#include "triangulate/sensor.h"
#include "triangulate/triangulate.h"

namespace tracemet {
namespace {

using ::testing::HasSubstr;

// Round trip tolerance: Newton undistortion stops at 1e-10 px; at ~8 µm/px and a 30° plane
// this is < 1e-11 mm, so 1e-9 mm leaves ample room for rounding.
constexpr double kRoundTripTolMm = 1e-9;

SheetOfLightSensor telecentric_sensor() {
  SheetOfLightSensor s;
  s.camera = make_telecentric_camera(2456, 2058, 0.4269 / 0.00345, 1227.5, 1028.5, -5e-6, 0,
                                     0.1, -0.2);
  s.laser_plane_in_cam.normal = Eigen::Vector3d(-0.00982, -0.86241, 0.50612).normalized();
  s.laser_plane_in_cam.d = 0.0;
  s.stage_direction_in_cam = Eigen::Vector3d(-0.02641, -0.86659, 0.49832).normalized();
  return s;
}

SheetOfLightSensor pinhole_sensor(bool tilted) {
  SheetOfLightSensor s;
  s.camera = tilted ? make_scheimpflug_camera(2456, 2058, 7246, 7246, 1228, 1029, 0.05, -0.02,
                                              -0.08, 0.1, 1e-4, -2e-4, 0.0)
                    : make_pinhole_camera(2456, 2058, 7246, 7246, 1228, 1029, -0.08, 0.1, 1e-4,
                                          -2e-4, 0.0);
  s.laser_plane_in_cam.normal = Eigen::Vector3d(0, -0.866, 0.5).normalized();
  s.laser_plane_in_cam.d = -30.0;  // plane 60 mm in front along the axis
  s.stage_direction_in_cam = Eigen::Vector3d(0, -0.866, 0.5).normalized();
  return s;
}

void check_round_trip(const SheetOfLightSensor& sensor) {
  Rng rng(test::seed_from_test_name());
  const Plane& plane = sensor.laser_plane_in_cam;
  const Eigen::Vector3d e1 = plane.normal.unitOrthogonal();
  const Eigen::Vector3d e2 = plane.normal.cross(e1);
  // Start where the optical axis meets the plane, so the samples are in view.
  const Eigen::Vector3d p0(0, 0, -plane.d / plane.normal.z());
  int tested = 0;
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d p = p0 + (rng.uniform() - 0.5) * 8.0 * e1 + (rng.uniform() - 0.5) * 8.0 * e2;
    const auto uv = project(sensor.camera, p);
    if (!uv || uv->x() < 0 || uv->y() < 0 || uv->x() > sensor.camera.width - 1 ||
        uv->y() > sensor.camera.height - 1)
      continue;
    const auto back = triangulate_pixel(sensor, *uv);
    ASSERT_TRUE(back.has_value()) << "pixel " << uv->transpose();
    EXPECT_LT((*back - p).norm(), kRoundTripTolMm) << "point " << p.transpose();
    ++tested;
  }
  EXPECT_GT(tested, 500);
}

TEST(Triangulate, TelecentricRoundTrip) { check_round_trip(telecentric_sensor()); }
TEST(Triangulate, PinholeRoundTrip) { check_round_trip(pinhole_sensor(false)); }
TEST(Triangulate, ScheimpflugRoundTrip) { check_round_trip(pinhole_sensor(true)); }

// Seed 000 eq 16 in closed form for the distortion-free telecentric camera.
TEST(Triangulate, TelecentricMatchesSeedEquation16) {
  SheetOfLightSensor s = telecentric_sensor();
  s.camera = make_telecentric_camera(2456, 2058, 123.7, 1227.5, 1028.5);
  const Eigen::Vector3d& n = s.laser_plane_in_cam.normal;
  const double m = 123.7, u0 = 1227.5, v0 = 1028.5;
  for (double u : {10.0, 700.25, 2400.0})
    for (double v : {3.5, 1000.0, 2050.75}) {
      const Eigen::Vector3d expected((u - u0) / m, (v - v0) / m,
                                     -(n.x() * (u - u0) + n.y() * (v - v0)) / (n.z() * m));
      const auto p = triangulate_pixel(s, {u, v});
      ASSERT_TRUE(p);
      EXPECT_LT((*p - expected).norm(), 1e-12);
    }
}

// Seed 000 eq 17: the mosaic subtracts d_i·n_d.
TEST(Triangulate, MosaicSubtractsStageMotion) {
  const SheetOfLightSensor s = telecentric_sensor();
  const Eigen::Vector3d p(1, 2, 3);
  const Eigen::Vector3d q = scan_from_cam_at(s, p, 0.25);
  EXPECT_LT((q - (p - 0.25 * s.stage_direction_in_cam)).norm(), 1e-15);
}

TEST(Triangulate, RayParallelToPlaneIsRejected) {
  SheetOfLightSensor s = pinhole_sensor(false);
  // Plane containing the optical axis direction: the central ray is parallel to it.
  s.laser_plane_in_cam.normal = Eigen::Vector3d::UnitX();
  s.laser_plane_in_cam.d = -1.0;
  EXPECT_FALSE(triangulate_pixel(s, {1228, 1029}).has_value());
}

TEST(SensorJson, RoundTripAndErrors) {
  const SheetOfLightSensor s = telecentric_sensor();
  const SheetOfLightSensor back = sensor_from_json(to_json(s), "calib.json");
  EXPECT_EQ(back.camera.params, s.camera.params);
  EXPECT_EQ(back.laser_plane_in_cam.normal, s.laser_plane_in_cam.normal);
  EXPECT_EQ(back.stage_direction_in_cam, s.stage_direction_in_cam);

  Json j = to_json(s);
  j["laser_plane"]["normal"] = {0.0, 0.0, 1.5};
  try {
    (void)sensor_from_json(j, "calib.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("calib.json: laser_plane.normal: must be a unit vector"));
  }
  j = to_json(s);
  j["stage"]["speed"] = 1;
  try {
    (void)sensor_from_json(j, "calib.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("calib.json: stage: unknown field(s) 'speed'"));
  }
}

}  // namespace
}  // namespace tracemet
