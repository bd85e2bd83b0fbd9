// Tests of calib/detect.h on rendered images of each target type: the detected points are
// the projected object points in the documented order (up to the rotations of the numbering
// that target.h allows, never a mirror), light-on-dark circles, not-found reporting, file
// reading with hashes, and a calibration from rendered chessboard images end to end.
#include "calib/detect.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "calib/intrinsics.h"
#include "calib_synth.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/sha256.h"
#include "test_util.h"

namespace tracemet {
namespace {

using ::testing::HasSubstr;

// Rendered images: 4x4 supersampled edges, Gaussian blur σ = 0.8 px, noise σ = 2 DN. Bounds
// are ~1.5-2x the errors measured when this test was written (chessboard cornerSubPix RMS
// 0.04-0.06 px, max 0.14 px; findChessboardCornersSB RMS 0.07-0.13 px, max 0.29 px; blob
// centroids against the centroid of the imaged disc RMS 0.006-0.010 px, max 0.02 px). An
// ordering mistake gives errors of a full pitch (> 30 px).
constexpr double kChessboardRmsTolPx = 0.10;
constexpr double kChessboardMaxTolPx = 0.25;
constexpr double kSectorBasedRmsTolPx = 0.20;
constexpr double kSectorBasedMaxTolPx = 0.50;
constexpr double kCircleRmsTolPx = 0.02;
constexpr double kCircleMaxTolPx = 0.04;
// Calibration from rendered chessboards: rendering/detection bias is not in the model, so
// the bound is on the RMS, not in σ (measured 0.066 px).
constexpr double kRenderedCalibRmsTolPx = 0.10;

// 1280 x 960 pinhole camera without distortion (the renderer inverts it by homography).
Camera render_camera() { return make_pinhole_camera(1280, 960, 1400, 1401, 641.3, 478.9); }

// Radius of the rendered circles, as a fraction of the pitch.
constexpr double kCircleRadiusPitch = 0.3;

// Reflectance of the target plane at (x, y) mm: 1 = white, 0 = black.
double pattern(const Target& t, double x, double y) {
  const double p = t.pitch_mm;
  if (t.type == TargetType::kChessboard) {
    // Squares from -p to cols*p (x) and rows*p (y), white quiet zone of one pitch around.
    if (x < -p || y < -p || x >= t.cols * p || y >= t.rows * p) return 1.0;
    const long ix = static_cast<long>(std::floor(x / p));
    const long iy = static_cast<long>(std::floor(y / p));
    return ((ix + iy) & 1) ? 1.0 : 0.0;
  }
  // The nearest circle centre: rows i = round(y / p) ± 1, then the nearest column.
  const double radius = kCircleRadiusPitch * p;
  const bool asym = t.type == TargetType::kAsymmetricCircles;
  const long i0 = std::lround(y / p);
  for (long i = i0 - 1; i <= i0 + 1; ++i) {
    if (i < 0 || i >= t.rows) continue;
    const double offset = asym ? (i % 2) * p : 0.0;
    const double spacing = asym ? 2 * p : p;
    const long j = std::lround((x - offset) / spacing);
    if (j < 0 || j >= t.cols) continue;
    const double dx = x - (offset + j * spacing), dy = y - i * p;
    if (dx * dx + dy * dy <= radius * radius) return 0.0;
  }
  return 1.0;
}

// Centroid of the image of the disc of `radius` around `centre` (target frame): what a blob
// detector measures. Under perspective it is not the image of the centre; the difference is
// the known eccentricity bias of circle targets (~f·(R/z)²·tan(tilt)), printed below.
Eigen::Vector2d projected_disc_centroid(const Camera& cam, const AngleAxisPose& pose,
                                        const Eigen::Vector3d& centre, double radius) {
  constexpr int kN = 720;
  std::vector<Eigen::Vector2d> poly;
  for (int k = 0; k < kN; ++k) {
    const double a = 2 * M_PI * k / kN;
    poly.push_back(*project(
        cam, pose.isometry() * (centre + radius * Eigen::Vector3d(std::cos(a), std::sin(a), 0))));
  }
  double area = 0;
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (int k = 0; k < kN; ++k) {
    const Eigen::Vector2d& p = poly[k];
    const Eigen::Vector2d& q = poly[(k + 1) % kN];
    const double cross = p.x() * q.y() - q.x() * p.y();
    area += cross;
    c += (p + q) * cross;
  }
  return c / (3 * area);
}

// Renders the target at cam_from_target; outside the board (2 pitches beyond the points) the
// scene is a mid-grey wall.
cv::Mat render(const Camera& cam, const Target& t, const AngleAxisPose& pose, bool light_circles,
               Rng& noise) {
  const Eigen::Matrix3d r = pose.rotation();
  Eigen::Matrix3d k;
  k << cam.params[0], 0, cam.params[2], 0, cam.params[1], cam.params[3], 0, 0, 1;
  Eigen::Matrix3d h;  // pixel = K [r1 r2 t] (x, y, 1)
  h << r.col(0), r.col(1), pose.translation_mm;
  const Eigen::Matrix3d target_from_pixel = (k * h).inverse();
  const auto pts = object_points(t);
  double max_x = 0, max_y = 0;
  for (const auto& p : pts) {
    max_x = std::max(max_x, p.x());
    max_y = std::max(max_y, p.y());
  }
  const double border = 2 * t.pitch_mm;
  cv::Mat image(cam.height, cam.width, CV_32F);
  constexpr int kSub = 4;
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      double sum = 0;
      for (int a = 0; a < kSub; ++a) {
        for (int b = 0; b < kSub; ++b) {
          const Eigen::Vector3d q =
              target_from_pixel *
              Eigen::Vector3d(u - 0.5 + (b + 0.5) / kSub, v - 0.5 + (a + 0.5) / kSub, 1.0);
          const double x = q.x() / q.z(), y = q.y() / q.z();
          double value = 0.5;
          if (x > -border && y > -border && x < max_x + border && y < max_y + border) {
            value = pattern(t, x, y);
            if (light_circles && t.type != TargetType::kChessboard) value = 1 - value;
          }
          sum += value;
        }
      }
      image.at<float>(v, u) = static_cast<float>(30 + 190 * sum / (kSub * kSub));
    }
  }
  cv::GaussianBlur(image, image, cv::Size(0, 0), 0.8);
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) image.at<float>(v, u) += 2.0f * noise.normal();
  cv::Mat out;
  image.convertTo(out, CV_8U);  // rounds and saturates
  return out;
}

// The index permutations that target.h allows: identity and 180° always, ±90° for square
// grids. Returns the smallest (rms, max) error over them.
std::pair<double, double> best_match(const Target& t, const std::vector<Eigen::Vector2d>& found,
                                     const std::vector<Eigen::Vector2d>& truth) {
  const int rows = t.rows, cols = t.cols, n = t.num_points();
  std::vector<std::function<int(int, int)>> maps = {
      [&](int i, int j) { return i * cols + j; },
      [&](int i, int j) { return (rows - 1 - i) * cols + (cols - 1 - j); }};
  if (rows == cols) {
    maps.push_back([&](int i, int j) { return j * cols + (cols - 1 - i); });
    maps.push_back([&](int i, int j) { return (rows - 1 - j) * cols + i; });
  }
  std::pair<double, double> best{1e300, 1e300};
  for (const auto& m : maps) {
    double sq = 0, mx = 0;
    for (int i = 0; i < rows; ++i) {
      for (int j = 0; j < cols; ++j) {
        const double e = (found[m(i, j)] - truth[i * cols + j]).norm();
        sq += e * e;
        mx = std::max(mx, e);
      }
    }
    best = std::min(best, {std::sqrt(sq / n), mx});
  }
  return best;
}

struct RenderCase {
  std::string name;
  Target target;
  bool light = false;
};

class DetectRendered : public ::testing::TestWithParam<RenderCase> {};

TEST_P(DetectRendered, PointsAreProjectedObjectPointsInOrder) {
  const RenderCase& c = GetParam();
  const Camera cam = render_camera();
  Rng rng(test::seed_from_test_name());
  test::ViewGeometry g;
  g.num_views = 3;
  g.max_tilt_rad = 0.6;
  g.margin_px = 80;  // the chessboard's outer squares and quiet zone stay inside
  const auto poses = test::random_poses(cam, c.target, g, rng);
  for (std::size_t v = 0; v < poses.size(); ++v) {
    const cv::Mat image = render(cam, c.target, poses[v], c.light, rng);
    const TargetDetection d = detect_target(image, c.target, c.name + std::to_string(v));
    ASSERT_TRUE(d.found) << d.message;
    EXPECT_EQ(d.image_width, 1280);
    EXPECT_EQ(d.image_height, 960);
    EXPECT_EQ(d.sigma_px, DetectOptions{}.prior_sigma_px);
    // Truth: the image of the corner, or the centroid of the image of the circle.
    std::vector<Eigen::Vector2d> truth;
    double bias = 0;
    for (const auto& p : object_points(c.target)) {
      const Eigen::Vector2d centre = *project(cam, poses[v].isometry() * p);
      if (c.target.type == TargetType::kChessboard) {
        truth.push_back(centre);
        continue;
      }
      truth.push_back(
          projected_disc_centroid(cam, poses[v], p, kCircleRadiusPitch * c.target.pitch_mm));
      bias = std::max(bias, (truth.back() - centre).norm());
    }
    const auto [rms, mx] = best_match(c.target, d.image_points_px, truth);
    std::printf("%s view %zu: rms %.3f px, max %.3f px (circle eccentricity bias up to %.3f px)\n",
                c.name.c_str(), v, rms, mx, bias);
    const bool chess = c.target.type == TargetType::kChessboard;
    EXPECT_LT(rms, chess ? kChessboardRmsTolPx : kCircleRmsTolPx);
    EXPECT_LT(mx, chess ? kChessboardMaxTolPx : kCircleMaxTolPx);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Targets, DetectRendered,
    ::testing::Values(
        RenderCase{"chessboard", test::make_target(TargetType::kChessboard, 6, 9, 20.0)},
        RenderCase{"symmetric_circles",
                   test::make_target(TargetType::kSymmetricCircles, 7, 7, 25.0)},
        RenderCase{"light_symmetric_circles",
                   test::make_target(TargetType::kSymmetricCircles, 5, 8, 25.0), true},
        RenderCase{"asymmetric_circles",
                   test::make_target(TargetType::kAsymmetricCircles, 11, 4, 12.0)}),
    [](const auto& info) { return info.param.name; });

TEST(Detect, SectorBasedChessboardDetector) {
  const Camera cam = render_camera();
  const Target t = test::make_target(TargetType::kChessboard, 6, 9, 20.0);
  Rng rng(test::seed_from_test_name());
  test::ViewGeometry g;
  g.num_views = 1;
  g.max_tilt_rad = 0.6;
  g.margin_px = 80;
  const auto pose = test::random_poses(cam, t, g, rng)[0];
  DetectOptions o;
  o.chessboard_detector = DetectOptions::ChessboardDetector::kSectorBased;
  const TargetDetection d = detect_target(render(cam, t, pose, false, rng), t, "sb.png", o);
  ASSERT_TRUE(d.found) << d.message;
  std::vector<Eigen::Vector2d> truth;
  for (const auto& p : object_points(t)) truth.push_back(*project(cam, pose.isometry() * p));
  const auto [rms, mx] = best_match(t, d.image_points_px, truth);
  std::printf("findChessboardCornersSB: rms %.3f px, max %.3f px\n", rms, mx);
  EXPECT_LT(rms, kSectorBasedRmsTolPx);
  EXPECT_LT(mx, kSectorBasedMaxTolPx);
}

TEST(Detect, PolarityOptionRestrictsTheSearch) {
  const Camera cam = render_camera();
  const Target t = test::make_target(TargetType::kSymmetricCircles, 5, 8, 25.0);
  Rng rng(test::seed_from_test_name());
  test::ViewGeometry g;
  g.num_views = 1;
  const auto pose = test::random_poses(cam, t, g, rng)[0];
  const cv::Mat light = render(cam, t, pose, true, rng);
  DetectOptions o;
  o.circle_polarity = CirclePolarity::kDark;
  EXPECT_FALSE(detect_target(light, t, "light.png", o).found);
  o.circle_polarity = CirclePolarity::kLight;
  EXPECT_TRUE(detect_target(light, t, "light.png", o).found);
}

TEST(Detect, TargetNotFoundNamesTheImage) {
  const Target t = test::make_target(TargetType::kChessboard, 6, 9, 20.0, "cb_6x9");
  const cv::Mat blank(480, 640, CV_8UC1, cv::Scalar(128));
  const TargetDetection d = detect_target(blank, t, "blank.png");
  EXPECT_FALSE(d.found);
  EXPECT_TRUE(d.image_points_px.empty());
  EXPECT_THAT(d.message, HasSubstr("blank.png"));
  EXPECT_THAT(d.message, HasSubstr("'cb_6x9'"));
  EXPECT_THAT(d.message, HasSubstr("not found"));
  const Target c = test::make_target(TargetType::kAsymmetricCircles, 11, 4, 12.0);
  EXPECT_FALSE(detect_target(blank, c, "blank.png").found);
}

TEST(Detect, BadImagesAndOptions) {
  const Target t = test::make_target(TargetType::kChessboard, 6, 9, 20.0);
  EXPECT_THROW((void)detect_target(cv::Mat(), t, "empty.png"), InputError);
  EXPECT_THROW((void)detect_target(cv::Mat(10, 10, CV_16UC1), t, "deep.png"), InputError);
  DetectOptions o;
  o.prior_sigma_px = 0;
  EXPECT_THROW((void)detect_target(cv::Mat(10, 10, CV_8UC1), t, "x.png", o), InputError);
  EXPECT_THROW((void)detect_target_in_file("/nonexistent/calib0.png", t), IoError);
  const std::string garbage = (test::scratch_dir() / "garbage.png").string();
  write_file_atomic(garbage, "this is not an image");
  try {
    (void)detect_target_in_file(garbage, t);
    ADD_FAILURE() << "no IoError for an undecodable file";
  } catch (const IoError& e) {
    EXPECT_THAT(e.what(), HasSubstr(garbage));
    EXPECT_THAT(e.what(), HasSubstr("cannot decode"));
  }
}

// End to end: rendered chessboard views → detection → calibration; the image hashes are
// those of the files.
TEST(Detect, CalibrationFromRenderedFiles) {
  const Camera cam = render_camera();
  const Target t = test::make_target(TargetType::kChessboard, 6, 9, 20.0);
  Rng rng(test::seed_from_test_name());
  test::ViewGeometry g;
  g.num_views = 8;
  g.max_tilt_rad = 0.6;
  g.margin_px = 80;
  const auto poses = test::random_poses(cam, t, g, rng);
  const auto dir = test::scratch_dir();
  std::vector<TargetDetection> detections;
  for (std::size_t v = 0; v < poses.size(); ++v) {
    const std::string path = (dir / ("calib" + std::to_string(v) + ".png")).string();
    ASSERT_TRUE(cv::imwrite(path, render(cam, t, poses[v], false, rng)));
    detections.push_back(detect_target_in_file(path, t));
    ASSERT_TRUE(detections.back().found) << detections.back().message;
    EXPECT_EQ(detections.back().image_sha256, sha256_file_hex(path));
  }
  CentralCalibrationOptions o;
  o.estimate_k3 = false;  // no distortion rendered; keep the problem small
  const CentralCalibrationResult r = calibrate_central(t, detections, o);
  const Eigen::VectorXd s = r.camera_sigma();
  std::printf("rendered: rms %.4f px, fx %.3f ± %.3f (true 1400), cx %.3f ± %.3f (true 641.3)\n",
              r.rms_px, r.camera.params[0], s[0], r.camera.params[2], s[2]);
  // Rendering/detection bias is not in the model, so these bounds are in px and %, not σ:
  // 0.1 % of f and 1 px of principal point are what a careful real calibration achieves.
  EXPECT_LT(r.rms_px, kRenderedCalibRmsTolPx);
  EXPECT_NEAR(r.camera.params[0], 1400, 1.4);
  EXPECT_NEAR(r.camera.params[2], 641.3, 1.0);
  EXPECT_EQ(r.views[3].image_sha256, detections[3].image_sha256);
}

}  // namespace
}  // namespace tracemet
