// Simulated calibration image sets (acquire/sim/calibration_views.h): OpenCV finds the target
// in every rendered view of each camera model at the true projections of the object points,
// the laser stripe lies on the true sheet ∩ plate line, stage series move the target by
// reading·n_d, the output is deterministic and atomic, configs are strict, and a pinhole
// camera calibrated from a rendered set agrees with the truth.
#include "acquire/sim/calibration_views.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "acquire/sim/calib_pattern.h"
#include "acquire/sim/calib_renderer.h"
#include "calib/detect.h"
#include "calib/intrinsics.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/sha256.h"
#include "test_util.h"
#include "triangulate/sensor.h"

namespace tracemet::sim {
namespace {

using ::testing::HasSubstr;

// --- Tolerances ------------------------------------------------------------------------------
// Chessboard corners (cornerSubPix) against the projected corners: the brief's bound, which is
// also what a good real calibration reaches (issue 3: 0.099 px with cv::calibrateCamera on the
// real set). Measured over 12 views per model: RMS 0.030-0.066 px, max 0.15 px (telecentric,
// pinhole and Scheimpflug alike). The limit is OpenCV's saddle refinement on noisy 8-bit edges,
// not the renderer: the noise-free stripe below is exact to 0.003 px.
constexpr double kChessboardRmsTolPx = 0.10;
constexpr double kChessboardMaxTolPx = 0.25;
// Circles (blob centroids) against the centroid of the imaged disc, which is what a blob
// detector measures: measured RMS 0.005-0.014 px, max 0.027 px over 24 views; bound ~2x.
constexpr double kCircleCentroidRmsTolPx = 0.025;
// Circles against the projected centre. Telecentric images are affine, so the disc centroid is
// the image of the centre (eccentricity < 0.001 px with the preset's tiny k1): measured RMS
// 0.0065-0.011 px. Under perspective the centroid is off by the eccentricity bias
// ~ f·(r/z)²·sin θ·cos θ (f = 7246 px, 0.3 mm radius at ~60 mm: 0.18 px · sin θ cos θ): measured
// up to 0.113 px at 39° tilt, RMS over a view 0.05-0.095 px. Bounds ~1.35x the largest measured.
constexpr double kTelecentricCircleRmsTolPx = 0.025;
constexpr double kPerspectiveCircleBiasMaxTolPx = 0.15;
constexpr double kPerspectiveCircleRmsTolPx = 0.13;
// Noise-free laser stripe: column centroid against the analytic projection of sheet ∩ plate.
// The brief asks < 0.05 px; measured max 0.0023 px (pinhole at 33° tilt: the perspective
// asymmetry of the profile), < 0.0005 px otherwise, so 0.01 px keeps the test sharp.
constexpr double kStripeNoiseFreeMaxTolPx = 0.01;
// The same on the noisy 8-bit laser image (stripe reflected by the print, faint pattern under
// it, ±3 px window), white columns only: measured RMS 0.040-0.062 px; bound ~1.6x.
constexpr double kStripeNoisyRmsTolPx = 0.10;
// Stage motion in truth.json: translations differ by reading·n_d to rounding.
constexpr double kMotionTruthTolMm = 1e-12;
// End-to-end pinhole calibration: |fx - truth| <= 4 σ (issue 3 acceptance).
constexpr double kCalibSigmas = 4.0;

// --- Helpers ---------------------------------------------------------------------------------

struct Match {
  double rms = 1e300;
  double max = 1e300;
};

// OpenCV may number from another corner when the grid allows it (calib/target.h): identity
// and 180° always, ±90° for square grids. The smallest error over those numberings.
Match best_match(const Target& t, const std::vector<Eigen::Vector2d>& found,
                 const std::vector<Eigen::Vector2d>& truth) {
  const int rows = t.rows, cols = t.cols, n = t.num_points();
  std::vector<std::function<int(int, int)>> maps = {
      [&](int i, int j) { return i * cols + j; },
      [&](int i, int j) { return (rows - 1 - i) * cols + (cols - 1 - j); }};
  if (rows == cols) {
    maps.push_back([&](int i, int j) { return j * cols + (cols - 1 - i); });
    maps.push_back([&](int i, int j) { return (rows - 1 - j) * cols + i; });
  }
  Match best;
  for (const auto& m : maps) {
    double sq = 0, mx = 0;
    for (int i = 0; i < rows; ++i) {
      for (int j = 0; j < cols; ++j) {
        const double e = (found[m(i, j)] - truth[i * cols + j]).norm();
        sq += e * e;
        mx = std::max(mx, e);
      }
    }
    if (std::sqrt(sq / n) < best.rms) best = {std::sqrt(sq / n), mx};
  }
  return best;
}

// Centroid of the image of the disc of `radius` about `centre` (target frame), ROI pixels: what
// a blob detector measures.
Eigen::Vector2d imaged_disc_centroid(const SimConfig& s, const Roi& roi,
                                     const Eigen::Isometry3d& cam_from_target,
                                     const Eigen::Vector3d& centre, double radius) {
  constexpr int kN = 720;
  std::vector<Eigen::Vector2d> poly;
  for (int k = 0; k < kN; ++k) {
    const double a = 2 * M_PI * k / kN;
    poly.push_back(
        *project(s.camera, cam_from_target *
                               (centre + radius * Eigen::Vector3d(std::cos(a), std::sin(a), 0))) -
        Eigen::Vector2d(roi.x, roi.y));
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

// A sensor preset with the calibration preset that belongs to it.
struct SensorAndSet {
  SimConfig sensor;
  CalibrationSetConfig set;
};
SensorAndSet sensor_and_set(const std::string& calib_preset) {
  SensorAndSet s;
  s.set = preset_calibration_set_config(calib_preset);
  s.sensor = preset_sim_config(s.set.sensor_preset);
  return s;
}

Target make_target(TargetType type, int rows, int cols, double pitch, const std::string& id) {
  Target t;
  t.id = id;
  t.type = type;
  t.rows = rows;
  t.cols = cols;
  t.pitch_mm = pitch;
  t.u_pitch_mm = 0.0;
  t.issuer = "tests/sim";
  t.date = "2025-01-01";
  return t;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// --- Pattern ---------------------------------------------------------------------------------

TEST(CalibPattern, UniformNeverHidesAnEdge) {
  Rng rng(test::seed_from_test_name());
  for (const Target& t : {make_target(TargetType::kChessboard, 5, 6, 1.5, "cb"),
                          make_target(TargetType::kSymmetricCircles, 4, 5, 1.0, "sc"),
                          make_target(TargetType::kAsymmetricCircles, 5, 3, 1.0, "ac")}) {
    const TargetPattern pattern(t, CalibPatternOptions{});
    const auto plate = pattern.plate_corners();
    int uniform = 0, total = 0;
    for (int k = 0; k < 4000; ++k) {
      const double x = plate[0].x() - 1 + (plate[2].x() - plate[0].x() + 2) * rng.uniform();
      const double y = plate[0].y() - 1 + (plate[2].y() - plate[0].y() + 2) * rng.uniform();
      const double w = 0.3 * t.pitch_mm * rng.uniform(), h = 0.3 * t.pitch_mm * rng.uniform();
      if (!pattern.uniform(x, y, x + w, y + h)) continue;
      ++uniform;
      const double r0 = pattern.reflectance(x, y);
      for (int a = 0; a <= 8; ++a)
        for (int b = 0; b <= 8; ++b) {
          ++total;
          ASSERT_EQ(pattern.reflectance(x + w * a / 8.0, y + h * b / 8.0), r0)
              << to_string(t.type) << " box at " << x << ", " << y;
        }
    }
    EXPECT_GT(uniform, 1000) << "the test must exercise the uniform branch";
  }
  // The chessboard's inner corners are the object points: the four squares around one alternate.
  const Target cb = make_target(TargetType::kChessboard, 5, 6, 1.5, "cb");
  const TargetPattern p(cb, CalibPatternOptions{});
  for (const auto& o : object_points(cb)) {
    const double e = 1e-3;
    EXPECT_EQ(p.reflectance(o.x() + e, o.y() + e), p.reflectance(o.x() - e, o.y() - e));
    EXPECT_NE(p.reflectance(o.x() + e, o.y() + e), p.reflectance(o.x() - e, o.y() + e));
  }
}

// --- Detection per camera model and target type ----------------------------------------------

struct DetectCase {
  std::string name;
  std::string calib_preset;
  std::function<void(CalibrationSetConfig&)> modify;  // may be empty
};

class RenderedViews : public ::testing::TestWithParam<DetectCase> {};

TEST_P(RenderedViews, OpenCvFindsTheTargetAtTheTrueProjections) {
  const DetectCase& c = GetParam();
  SensorAndSet s = sensor_and_set(c.calib_preset);
  if (c.modify) c.modify(s.set);
  s.set.view_count = 3;
  const auto poses = calibration_set_poses(s.sensor, s.set, test::seed_from_test_name());
  const Roi roi = calibration_roi(s.sensor, s.set);
  const CalibrationRenderer renderer(s.sensor, s.set.target, s.set.render, roi);
  const Target& t = s.set.target;
  const bool chess = t.type == TargetType::kChessboard;
  const auto objects = object_points(t);
  for (std::size_t v = 0; v < poses.views.size(); ++v) {
    const Eigen::Isometry3d& pose = poses.views[v].cam_from_target;
    Rng rng(test::seed_from_test_name() + v);
    const auto t0 = std::chrono::steady_clock::now();
    const RenderedCalibImage img = renderer.render(pose, CalibImageKind::kTarget, rng);
    const double render_s = seconds_since(t0);
    EXPECT_EQ(img.saturated_pixels, 0);
    const TargetDetection d = detect_target(img.image, t, c.name + "_" + std::to_string(v));
    ASSERT_TRUE(d.found) << d.message;
    const auto truth = true_image_points(s.sensor, roi, t, pose);
    const Match centre = best_match(t, d.image_points_px, truth);
    if (chess) {
      std::printf(
          "%s view %zu (tilt %.1f deg, fill %.2f, render %.2f s): rms %.4f px, max %.4f px\n",
          c.name.c_str(), v, poses.views[v].tilt_rad * 180 / M_PI, poses.views[v].fill, render_s,
          centre.rms, centre.max);
      EXPECT_LT(centre.rms, kChessboardRmsTolPx);
      EXPECT_LT(centre.max, kChessboardMaxTolPx);
      continue;
    }
    std::vector<Eigen::Vector2d> centroids;
    double bias_max = 0;
    for (std::size_t k = 0; k < objects.size(); ++k) {
      centroids.push_back(imaged_disc_centroid(s.sensor, roi, pose, objects[k],
                                               renderer.pattern().circle_radius_mm()));
      bias_max = std::max(bias_max, (centroids.back() - truth[k]).norm());
    }
    const Match centroid = best_match(t, d.image_points_px, centroids);
    std::printf(
        "%s view %zu (tilt %.1f deg, render %.2f s): vs centre rms %.4f max %.4f px; vs disc "
        "centroid rms %.4f max %.4f px; eccentricity bias up to %.4f px\n",
        c.name.c_str(), v, poses.views[v].tilt_rad * 180 / M_PI, render_s, centre.rms, centre.max,
        centroid.rms, centroid.max, bias_max);
    EXPECT_LT(centroid.rms, kCircleCentroidRmsTolPx);
    if (s.sensor.camera.is_telecentric()) {
      EXPECT_LT(centre.rms, kTelecentricCircleRmsTolPx);
    } else {
      EXPECT_LT(bias_max, kPerspectiveCircleBiasMaxTolPx);
      EXPECT_LT(centre.rms, kPerspectiveCircleRmsTolPx);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    Models, RenderedViews,
    ::testing::Values(DetectCase{"telecentric_circles", "calib_telecentric", {}},
                      DetectCase{"telecentric_chessboard", "calib_telecentric",
                                 [](CalibrationSetConfig& c) {
                                   c.target =
                                       make_target(TargetType::kChessboard, 6, 7, 1.0, "cb_1mm");
                                   c.render.pattern = CalibPatternOptions{};
                                 }},
                      DetectCase{"pinhole_chessboard", "calib_pinhole", {}},
                      DetectCase{"pinhole_asymmetric_circles", "calib_pinhole",
                                 [](CalibrationSetConfig& c) {
                                   c.target = make_target(TargetType::kAsymmetricCircles, 9, 4, 1.2,
                                                          "ac_1p2mm");
                                   c.render.pattern = CalibPatternOptions{};
                                 }},
                      DetectCase{"scheimpflug_chessboard", "calib_scheimpflug", {}}),
    [](const auto& info) { return info.param.name; });

// --- Laser stripe ----------------------------------------------------------------------------

// v of the projection of the line p0 + t·dir at column u (sensor pixels), by Newton on t.
std::optional<double> line_v_at_u(const Camera& cam, const Eigen::Vector3d& p0,
                                  const Eigen::Vector3d& dir, double u, Eigen::Vector3d* point) {
  double t = 0;
  for (int it = 0; it < 50; ++it) {
    Eigen::Matrix<double, 2, 3> j;
    const auto uv = project(cam, p0 + t * dir, &j);
    if (!uv) return std::nullopt;
    const double f = uv->x() - u;
    if (std::abs(f) < 1e-10) {
      *point = p0 + t * dir;
      return uv->y();
    }
    t -= f / j.row(0).dot(dir);
  }
  return std::nullopt;
}

struct StripeErrors {
  double rms = 0, max = 0;
  int columns = 0;
};

// Column centroids (window ±half_window px about the brightest pixel) of the stripe in
// `image` (double, minus `background(col, row)`) against the analytic line, over the columns
// whose stripe point q (target frame) passes `usable(q)`.
StripeErrors stripe_errors(const cv::Mat& image, const SimConfig& s, const Roi& roi,
                           const Eigen::Isometry3d& pose, int half_window,
                           const std::function<bool(const Eigen::Vector3d&)>& usable,
                           const std::function<double(int, int)>& background) {
  // Truth: sheet ∩ plate, computed here independently of the library.
  const Eigen::Vector3d n_l = s.laser.plane.normal, n_t = pose.linear().col(2);
  const Eigen::Vector3d dir = n_l.cross(n_t).normalized();
  Eigen::Matrix<double, 2, 3> a;
  a << n_l.transpose(), n_t.transpose();
  const Eigen::Vector2d b(-s.laser.plane.d, n_t.dot(pose.translation()));
  const Eigen::Vector3d p0 = a.transpose() * (a * a.transpose()).inverse() * b;
  const int kHalf = half_window;
  double sq = 0;
  StripeErrors e;
  for (int col = 0; col < image.cols; ++col) {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    const auto v = line_v_at_u(s.camera, p0, dir, roi.x + col, &p);
    if (!v) continue;
    const Eigen::Vector3d q = pose.inverse() * p;
    if (!usable(q)) continue;
    const int vr = static_cast<int>(std::lround(*v - roi.y));
    if (vr - 2 * kHalf < 0 || vr + 2 * kHalf >= image.rows) continue;
    int peak = vr;
    for (int r = vr - kHalf; r <= vr + kHalf; ++r)
      if (image.at<double>(r, col) > image.at<double>(peak, col)) peak = r;
    double sw = 0, swv = 0;
    for (int r = peak - kHalf; r <= peak + kHalf; ++r) {
      const double w = image.at<double>(r, col) - background(col, r);
      sw += w;
      swv += w * r;
    }
    const double err = swv / sw - (*v - roi.y);
    sq += err * err;
    e.max = std::max(e.max, std::abs(err));
    ++e.columns;
  }
  e.rms = e.columns ? std::sqrt(sq / e.columns) : 0;
  return e;
}

// Centroid half window on noisy images: ±3 px covers the stripe (σ ≈ 1 px: 5 µm on the plate
// ≈ 0.6 px, widened by the 0.7 px blur) and keeps the background noise in the window small
// (a ±8 px window adds ~0.07 px).
constexpr int kNoisyHalfWindowPx = 3;

class LaserStripe : public ::testing::TestWithParam<std::string> {};

TEST_P(LaserStripe, LiesOnTheTrueSheetPlateLine) {
  SensorAndSet s = sensor_and_set(GetParam());
  s.set.view_count = 2;
  const auto poses = calibration_set_poses(s.sensor, s.set, test::seed_from_test_name());
  const Roi roi = calibration_roi(s.sensor, s.set);
  // Noise-free analytic case: white plate under the laser, room light off.
  CalibRenderOptions exact = s.set.render;
  exact.laser_modulated_by_pattern = false;
  exact.laser_pattern_visibility = 0;
  const CalibrationRenderer analytic(s.sensor, s.set.target, exact, roi);
  const CalibrationRenderer real(s.sensor, s.set.target, s.set.render, roi);
  const double ambient = s.sensor.photometry.ambient_electrons;
  for (std::size_t v = 0; v < poses.views.size(); ++v) {
    const Eigen::Isometry3d& pose = poses.views[v].cam_from_target;
    const auto t0 = std::chrono::steady_clock::now();
    const cv::Mat mean = analytic.mean_electrons(pose, CalibImageKind::kLaser);
    const double render_s = seconds_since(t0);
    // Every column whose stripe point is on the plate, 0.1 mm (> 5 stripe σ) from its border.
    const auto plate = analytic.pattern().plate_corners();
    constexpr double kClearMm = 0.1;
    const StripeErrors exact_err = stripe_errors(
        mean, s.sensor, roi, pose, 8,
        [&](const Eigen::Vector3d& q) {
          return q.x() > plate[0].x() + kClearMm && q.x() < plate[2].x() - kClearMm &&
                 q.y() > plate[0].y() + kClearMm && q.y() < plate[2].y() - kClearMm;
        },
        [&](int, int) { return ambient; });
    // The noisy 8-bit image with the print under the stripe: white columns clear of every edge
    // by 0.15 mm (the stripe and the faint print around it are then uniform); the background is
    // the mean image of the room light (known to the test, not to a calibration).
    Rng rng(test::seed_from_test_name() + v);
    const RenderedCalibImage img = real.render(pose, CalibImageKind::kLaser, rng);
    cv::Mat dn;
    img.image.convertTo(dn, CV_64F, 1.0 / s.sensor.photometry.dn_per_electron);
    const cv::Mat room = real.mean_electrons(pose, CalibImageKind::kTarget);
    const double vis = s.set.render.laser_pattern_visibility;
    const TargetPattern& pattern = real.pattern();
    const double white = pattern.options().white_reflectance;
    const StripeErrors noisy_err = stripe_errors(
        dn, s.sensor, roi, pose, kNoisyHalfWindowPx,
        [&](const Eigen::Vector3d& q) {
          constexpr double c = 0.15;
          return pattern.uniform(q.x() - c, q.y() - c, q.x() + c, q.y() + c) &&
                 pattern.reflectance(q.x(), q.y()) == white;
        },
        [&](int c, int r) { return ambient + vis * (room.at<double>(r, c) - ambient); });
    std::printf(
        "%s view %zu (tilt %.1f deg, laser mean %.2f s): noise-free stripe error rms %.5f max "
        "%.5f px over %d columns; noisy 8-bit rms %.4f max %.4f px over %d columns\n",
        GetParam().c_str(), v, poses.views[v].tilt_rad * 180 / M_PI, render_s, exact_err.rms,
        exact_err.max, exact_err.columns, noisy_err.rms, noisy_err.max, noisy_err.columns);
    EXPECT_GT(exact_err.columns, 500);
    EXPECT_LT(exact_err.max, kStripeNoiseFreeMaxTolPx);
    EXPECT_GT(noisy_err.columns, 100);
    EXPECT_LT(noisy_err.rms, kStripeNoisyRmsTolPx);
  }
}

INSTANTIATE_TEST_SUITE_P(Models, LaserStripe,
                         ::testing::Values("calib_telecentric", "calib_pinhole",
                                           "calib_scheimpflug"),
                         [](const auto& info) { return info.param; });

// --- Calibration set directories -------------------------------------------------------------

Eigen::Isometry3d pose_of(const Json& j) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) t.linear()(i, k) = j.at("rotation")[i][k].get<double>();
  for (int i = 0; i < 3; ++i) t.translation()[i] = j.at("translation_mm")[i].get<double>();
  return t;
}

std::vector<Eigen::Vector2d> points_of(const Json& j) {
  std::vector<Eigen::Vector2d> out;
  for (const auto& p : j) out.emplace_back(p[0].get<double>(), p[1].get<double>());
  return out;
}

// Every file's hash in the manifest is the hash of the file; returns the manifest.
Json checked_manifest(const std::filesystem::path& dir) {
  const Json m = read_json_file((dir / "calibset.json").string());
  EXPECT_EQ(m.at("schema"), "tracemet.calibration_set/1");
  for (const auto& img : m.at("images"))
    EXPECT_EQ(img.at("sha256").get<std::string>(),
              sha256_file_hex((dir / img.at("file").get<std::string>()).string()))
        << img.at("file");
  return m;
}

TEST(CalibrationSet, StageSeriesMovesTheTargetByTheReadingAlongTheStageDirection) {
  SensorAndSet s = sensor_and_set("calib_pinhole");
  s.set.view_count = 1;
  s.set.laser_images = false;
  s.set.motion_series = 1;
  s.set.motion_readings_mm = {0.0, 1.5};
  const auto out = test::scratch_dir() / "set";
  const CalibrationSetSummary sum =
      simulate_calibration_set(s.sensor, s.set, test::seed_from_test_name(), out);
  EXPECT_TRUE(sum.completed);
  EXPECT_EQ(sum.target_images, 1);
  EXPECT_EQ(sum.laser_images, 0);
  EXPECT_EQ(sum.motion_images, 2);
  EXPECT_TRUE(sum.warnings.empty()) << sum.warnings.front();
  const Json m = checked_manifest(out);
  EXPECT_EQ(m.at("camera_model"), "pinhole");
  EXPECT_EQ(m.at("target_id"), s.set.target.id);
  EXPECT_EQ(target_from_json(m.at("target"), "calibset.json: target").pitch_mm,
            s.set.target.pitch_mm);
  ASSERT_EQ(m.at("motion_series").size(), 1u);
  EXPECT_EQ(m.at("motion_series")[0].at("readings_mm"), Json::array({0.0, 1.5}));
  EXPECT_EQ(m.at("motion_series")[0].at("files"),
            Json::array({"images/motion_00_0.png", "images/motion_00_1.png"}));
  int motion_entries = 0;
  for (const auto& img : m.at("images")) {
    if (img.at("kind") != "motion") continue;
    ++motion_entries;
    EXPECT_EQ(img.at("stage_reading_mm").get<double>(),
              s.set.motion_readings_mm[img.at("index").get<int>()]);
  }
  EXPECT_EQ(motion_entries, 2);

  const Json truth = read_json_file((out / "truth.json").string());
  EXPECT_EQ(truth.at("schema"), "tracemet.calibration_set_truth/1");
  const SheetOfLightSensor true_sensor = sensor_from_json(truth.at("calibration"), "truth");
  EXPECT_EQ(true_sensor.stage_direction_in_cam, s.sensor.stage.direction);
  const Json& series = truth.at("motion_series")[0];
  const Eigen::Isometry3d base = pose_of(series.at("cam_from_target"));
  std::vector<std::vector<Eigen::Vector2d>> detected;
  for (std::size_t k = 0; k < 2; ++k) {
    const Json& p = series.at("poses")[k];
    const Eigen::Isometry3d pose = pose_of(p.at("cam_from_target"));
    const double reading = p.at("stage_reading_mm").get<double>();
    // The part moves by +reading·n_d (sim_config.h), the rotation does not change.
    EXPECT_LT((pose.translation() - base.translation() - reading * s.sensor.stage.direction).norm(),
              kMotionTruthTolMm);
    EXPECT_LT((pose.linear() - base.linear()).norm(), kMotionTruthTolMm);
    const TargetDetection d = detect_target_in_file(
        (out / m.at("motion_series")[0].at("files")[k].get<std::string>()).string(), s.set.target);
    ASSERT_TRUE(d.found) << d.message;
    const Match match =
        best_match(s.set.target, d.image_points_px, points_of(p.at("image_points_px")));
    std::printf("motion capture %zu at %.1f mm: rms %.4f px, max %.4f px\n", k, reading, match.rms,
                match.max);
    EXPECT_LT(match.rms, kChessboardRmsTolPx);
    detected.push_back(d.image_points_px);
  }
  // The image moved by roughly reading · |n_d ⟂ view| · f / z (~ 150 px here): the series is
  // not two copies of one image.
  EXPECT_GT((detected[1][0] - detected[0][0]).norm(), 50.0);
}

// A small telecentric set (ROI 640 x 512, a 4x5 grid of 0.2 mm discs) for the byte-level
// tests. (OpenCV's findCirclesGrid does not find 3x4 grids without CALIB_CB_CLUSTERING.)
SensorAndSet small_set() {
  SensorAndSet s = sensor_and_set("calib_telecentric");
  s.set.roi = Roi{908, 773, 640, 512};
  s.set.target = make_target(TargetType::kSymmetricCircles, 4, 5, 0.4, "sc_4x5_0p4mm");
  s.set.render.pattern = CalibPatternOptions{};
  s.set.view_count = 2;
  s.set.motion_series = 1;
  s.set.motion_readings_mm = {0.0, 0.5};
  return s;
}

std::map<std::string, std::string> files_of(const std::filesystem::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    if (e.is_regular_file())
      out[std::filesystem::relative(e.path(), dir).string()] = read_file(e.path().string());
  return out;
}

TEST(CalibrationSet, SameSeedSameBytesOtherSeedOtherImages) {
  const SensorAndSet s = small_set();
  const auto dir = test::scratch_dir();
  const std::uint64_t seed = test::seed_from_test_name();
  const auto sa = simulate_calibration_set(s.sensor, s.set, seed, dir / "a");
  (void)simulate_calibration_set(s.sensor, s.set, seed, dir / "b");
  (void)simulate_calibration_set(s.sensor, s.set, seed + 1, dir / "c");
  const auto a = files_of(dir / "a"), b = files_of(dir / "b"), c = files_of(dir / "c");
  EXPECT_EQ(a.size(), 2u + 2 + 2 + 2);  // 2 views, 2 laser, 2 motion, manifest + truth
  EXPECT_EQ(a, b);
  for (const std::string f : {"images/view_00.png", "images/view_00_laser.png",
                              "images/motion_00_1.png", "calibset.json"}) {
    ASSERT_TRUE(a.count(f)) << f;
    EXPECT_NE(a.at(f), c.at(f)) << f;
  }
  EXPECT_EQ(sa.set_id, sha256_hex(a.at("calibset.json")));
  // Every image is found (the small set is a usable set, not just bytes).
  const Json m = checked_manifest(dir / "a");
  for (const auto& img : m.at("images")) {
    if (img.at("kind") == "laser") continue;
    const TargetDetection d = detect_target_in_file(
        (dir / "a" / img.at("file").get<std::string>()).string(), s.set.target);
    EXPECT_TRUE(d.found) << d.message;
  }
  EXPECT_EQ(m.at("roi"), Json({{"x", 908}, {"y", 773}, {"width", 640}, {"height", 512}}));
}

TEST(CalibrationSet, NoiseSettingsNeverMoveThePoses) {
  SensorAndSet s = small_set();
  const std::uint64_t seed = test::seed_from_test_name();
  const CalibrationPoses p1 = calibration_set_poses(s.sensor, s.set, seed);
  s.sensor.photometry.read_noise_electrons *= 3;
  s.sensor.photometry.shot_noise = false;
  s.set.render.blur_sigma_px = 1.5;
  const CalibrationPoses p2 = calibration_set_poses(s.sensor, s.set, seed);
  ASSERT_EQ(p1.views.size(), p2.views.size());
  for (std::size_t i = 0; i < p1.views.size(); ++i)
    EXPECT_TRUE(p1.views[i].cam_from_target.isApprox(p2.views[i].cam_from_target, 0.0));
  // More views leave the first ones and the motion series where they were (own streams).
  s.set.view_count = 3;
  const CalibrationPoses p3 = calibration_set_poses(s.sensor, s.set, seed);
  EXPECT_TRUE(p1.views[1].cam_from_target.isApprox(p3.views[1].cam_from_target, 0.0));
  EXPECT_TRUE(p1.motion[0].cam_from_target.isApprox(p3.motion[0].cam_from_target, 0.0));
  const CalibrationPoses other = calibration_set_poses(s.sensor, s.set, seed + 1);
  EXPECT_FALSE(p1.views[0].cam_from_target.isApprox(other.views[0].cam_from_target));
  // The random poses honour the generator's ranges.
  for (const PoseDraw& d : p3.views) {
    EXPECT_GE(d.tilt_rad, s.set.pose_generator.min_tilt_rad);
    EXPECT_LE(d.tilt_rad, s.set.pose_generator.max_tilt_rad);
    EXPECT_GE(d.fill, s.set.pose_generator.min_fill);
  }
}

TEST(CalibrationSet, ExistingOutputIsRefusedAndFailuresLeaveNothing) {
  const SensorAndSet s = small_set();
  const auto dir = test::scratch_dir();
  const auto out = dir / "set";
  std::filesystem::create_directories(out);
  write_file_atomic((out / "keep.txt").string(), "raw data");
  try {
    (void)simulate_calibration_set(s.sensor, s.set, 1, out);
    ADD_FAILURE() << "an existing directory was not refused";
  } catch (const IoError& e) {
    EXPECT_THAT(e.what(), HasSubstr("already exists"));
  }
  EXPECT_EQ(read_file((out / "keep.txt").string()), "raw data");
  EXPECT_EQ(files_of(out).size(), 1u);
  // A pose that leaves the image fails before anything is written: no directory, no staging
  // leftovers next to it.
  SensorAndSet bad = s;
  Eigen::Isometry3d far_off = Eigen::Isometry3d::Identity();
  far_off.translation() = Eigen::Vector3d(50.0, 0.0, 0.0);
  bad.set.view_poses = {far_off};
  try {
    (void)simulate_calibration_set(bad.sensor, bad.set, 1, dir / "bad");
    ADD_FAILURE() << "no InputError for a pose outside the image";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("views.poses[0]"));
    EXPECT_THAT(e.what(), HasSubstr("leaves the image"));
  }
  std::vector<std::string> entries;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    entries.push_back(e.path().filename().string());
  EXPECT_THAT(entries, ::testing::ElementsAre("set"));
}

TEST(CalibrationSet, ExplicitPosesAreRenderedAsGiven) {
  SensorAndSet s = small_set();
  const CalibrationPoses drawn =
      calibration_set_poses(s.sensor, s.set, test::seed_from_test_name());
  s.set.view_poses = {drawn.views[1].cam_from_target};
  s.set.motion_poses = {drawn.motion[0].cam_from_target};
  // Through JSON, as a user would write them.
  const CalibrationSetConfig back = calibration_set_config_from_json(to_json(s.set), "poses.json");
  ASSERT_EQ(back.view_poses.size(), 1u);
  const auto out = test::scratch_dir() / "set";
  const auto sum = simulate_calibration_set(s.sensor, back, 7, out);
  EXPECT_EQ(sum.target_images, 1);
  EXPECT_EQ(sum.motion_images, 2);
  const Json truth = read_json_file((out / "truth.json").string());
  EXPECT_TRUE(pose_of(truth.at("views")[0].at("cam_from_target"))
                  .isApprox(drawn.views[1].cam_from_target, 1e-15));
}

// --- Config ----------------------------------------------------------------------------------

std::filesystem::path config_dir() {
  return std::filesystem::path(TRACEMET_SOURCE_DIR) / "acquire" / "sim" / "configs";
}

template <typename Fn>
void expect_input_error(Fn fn, std::initializer_list<const char*> parts) {
  try {
    fn();
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    for (const char* p : parts) EXPECT_THAT(e.what(), HasSubstr(p));
  }
}

TEST(CalibrationSetConfig, PresetsValidateRoundTripAndEqualTheShippedFiles) {
  for (const std::string& name : calibration_preset_names()) {
    const CalibrationSetConfig c = preset_calibration_set_config(name);
    EXPECT_NO_THROW(c.validate(name));
    EXPECT_NO_THROW((void)preset_sim_config(c.sensor_preset)) << name;
    const Json j = to_json(c);
    EXPECT_EQ(dump_json(to_json(calibration_set_config_from_json(j, name))), dump_json(j));
    const auto path = config_dir() / (name + ".json");
    ASSERT_TRUE(std::filesystem::exists(path)) << path;
    EXPECT_EQ(read_file(path.string()), dump_json(j))
        << path << " is stale: rebuild it with tracemet_sim_write_calib_configs";
    EXPECT_NO_THROW((void)calibration_set_config_from_file(path.string()));
    // The certificate users pass to `tracemet calibrate --target` is the preset's target.
    const auto certificate = std::filesystem::path(TRACEMET_SOURCE_DIR) / "artefacts" /
                             "targets" / (c.target.id + ".json");
    ASSERT_TRUE(std::filesystem::exists(certificate)) << certificate;
    EXPECT_EQ(dump_json(to_json(read_target_certificate(certificate.string()))),
              dump_json(to_json(c.target)))
        << certificate << " differs from preset " << name << "'s target";
  }
  expect_input_error([] { (void)preset_calibration_set_config("calib_fisheye"); },
                     {"calib_fisheye"});
}

TEST(CalibrationSetConfig, ErrorsNameTheField) {
  const Json base = to_json(preset_calibration_set_config("calib_pinhole"));
  auto with = [&](const std::function<void(Json&)>& edit) {
    Json j = base;
    edit(j);
    return [j] { (void)calibration_set_config_from_json(j, "set.json"); };
  };
  expect_input_error(with([](Json& j) { j["viewz"] = 3; }), {"set.json", "viewz"});
  expect_input_error(with([](Json& j) { j["pattern"]["margn_mm"] = 1; }),
                     {"set.json: pattern", "margn_mm"});
  expect_input_error(with([](Json& j) { j["views"]["count"] = 0; }), {"set.json: views.count"});
  expect_input_error(with([](Json& j) { j["views"]["poses"] = Json::array(); }),
                     {"set.json: views.count", "either count"});
  expect_input_error(with([](Json& j) { j["motion"]["readings_mm"] = {1.0}; }),
                     {"set.json: motion.readings_mm", "2..100"});
  expect_input_error(with([](Json& j) {
                       j["motion"]["readings_mm"] = {1.0, 1.0};
                     }),
                     {"motion.readings_mm", "distinct"});
  expect_input_error(with([](Json& j) { j["pattern"]["circle_diameter_mm"] = 0.5; }),
                     {"set.json: pattern.circle_diameter_mm", "chessboard"});
  expect_input_error(with([](Json& j) {
                       j["pose_generator"]["depth_range_mm"] = {70, 50};
                     }),
                     {"set.json: pose_generator.depth_range_mm"});
  expect_input_error(with([](Json& j) {
                       j["illumination"]["direction"] = {0, 0, 2};
                     }),
                     {"set.json: illumination.direction", "unit"});
  expect_input_error(with([](Json& j) { j["sampling"]["subsamples"] = 0; }),
                     {"set.json: sampling.subsamples"});
  expect_input_error(with([](Json& j) { j["optics"]["blur_sigma_px"] = -1; }),
                     {"set.json: optics.blur_sigma_px"});
  expect_input_error(with([](Json& j) { j["laser_images"]["pattern_visibility"] = 2; }),
                     {"set.json: laser_images.pattern_visibility"});
  expect_input_error(with([](Json& j) { j["pattern"]["black_reflectance"] = 0.95; }),
                     {"set.json: pattern.black_reflectance"});
  expect_input_error(with([](Json& j) { j["target"].erase("pitch_mm"); }),
                     {"set.json: target", "pitch_mm"});
  expect_input_error(with([](Json& j) {
                       j["views"] = {{"poses",
                                      {{{"rotation", {{1, 0, 0}, {0, 1, 0}, {0, 0, 2}}},
                                        {"translation_mm", {0, 0, 60}}}}}};
                     }),
                     {"set.json: views.poses[0]", "rigid"});
  // Checks against the sensor.
  SensorAndSet s = sensor_and_set("calib_pinhole");
  s.set.roi = Roi{2000, 0, 1000, 100};
  expect_input_error([&] { (void)calibration_set_poses(s.sensor, s.set, 1); }, {"roi", "2456"});
  s = sensor_and_set("calib_pinhole");
  s.set.pose_generator.depth_min_mm = -5.0;  // behind a pinhole camera
  expect_input_error([&] { (void)calibration_set_poses(s.sensor, s.set, 1); },
                     {"pose_generator.depth_range_mm", "min > 0"});
  s = sensor_and_set("calib_pinhole");
  s.set.target.pitch_mm = 5.0;  // a 45 x 40 mm plate in a 20 x 17 mm field
  expect_input_error([&] { (void)calibration_set_poses(s.sensor, s.set, 1); },
                     {"pose_generator", "no acceptable target pose"});
}

// --- End to end ------------------------------------------------------------------------------

TEST(CalibrationSet, PinholeCameraCalibratedFromARenderedSetMatchesTheTruth) {
  SensorAndSet s = sensor_and_set("calib_pinhole");
  s.set.view_count = 10;
  s.set.laser_images = false;
  s.set.motion_series = 0;
  const auto out = test::scratch_dir() / "set";
  const auto t0 = std::chrono::steady_clock::now();
  const CalibrationSetSummary sum =
      simulate_calibration_set(s.sensor, s.set, test::seed_from_test_name(), out);
  std::printf("10-view set: %.2f s (%.2f s per view), %.1f MB\n", seconds_since(t0),
              seconds_since(t0) / 10, sum.bytes_written / 1e6);
  const Json m = checked_manifest(out);
  std::vector<TargetDetection> detections;
  for (const auto& img : m.at("images")) {
    detections.push_back(
        detect_target_in_file((out / img.at("file").get<std::string>()).string(), s.set.target));
    ASSERT_TRUE(detections.back().found) << detections.back().message;
    EXPECT_EQ(detections.back().image_sha256, img.at("sha256").get<std::string>());
  }
  CentralCalibrationOptions o;
  o.estimate_k3 = false;  // f = 7246 px: k3 is not observable and would only inflate σ
  const CentralCalibrationResult r = calibrate_central(s.set.target, detections, o);
  const Eigen::VectorXd sigma = r.camera_sigma();
  const Eigen::VectorXd& truth = s.sensor.camera.params;
  std::printf("calibration rms %.4f px, sigma_px %.4f\n", r.rms_px, r.sigma_px);
  for (int i : {0, 1, 2, 3, 4}) {
    std::printf("  %s: %.4f ± %.4f (truth %.4f, %.2f σ)\n",
                param_names(CameraModel::kPinhole)[i].c_str(), r.camera.params[i], sigma[i],
                truth[i], (r.camera.params[i] - truth[i]) / sigma[i]);
  }
  EXPECT_LT(r.rms_px, kChessboardRmsTolPx);
  EXPECT_LE(std::abs(r.camera.params[0] - truth[0]), kCalibSigmas * sigma[0]);
  EXPECT_LE(std::abs(r.camera.params[1] - truth[1]), kCalibSigmas * sigma[1]);
}

}  // namespace
}  // namespace tracemet::sim
