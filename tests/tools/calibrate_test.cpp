// End to end through the tracemet program: for each camera model, simulate a calibration set,
// `tracemet calibrate all` it, and check (a) every estimated parameter against the set's
// truth.json within 4 of its own reported σ, and (b) that the default step master scanned by the
// same sensor and reconstructed with the estimated calibration (instead of the truth) still
// gives every step height within 1.0 µm of the truth (issue 3 acceptance). Bad input to
// `tracemet calibrate` is an error naming the cause, with no calibration file written.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include <Eigen/Eigenvalues>
#include <opencv2/core.hpp>

#include "core/file_util.h"
#include "io/image_io.h"
#include "core/json_reader.h"
#include "test_util.h"
#include "tools/cli_run.h"
#include "triangulate/sensor.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using test::RunResult;

// Issue 3 acceptance: every parameter within 4 of its reported σ of the truth.
constexpr double kCalibSigmas = 4.0;
// Issue 3 acceptance (as issue 2 with the true calibration): every step within 1.0 µm.
constexpr double kStepTolUm = 1.0;

fs::path certificate(const std::string& id) {
  return fs::path(TRACEMET_SOURCE_DIR) / "artefacts" / "targets" / (id + ".json");
}

RunResult run(const std::string& args, const fs::path& scratch) {
  return test::run_tracemet(args, scratch);
}

double parameter(const SheetOfLightSensor& s, const std::string& name) {
  const std::vector<std::string> names = sensor_parameter_names(s.camera.model);
  const auto i = static_cast<int>(std::find(names.begin(), names.end(), name) - names.begin());
  const int plane = laser_plane_parameter_index(s.camera.model);
  const int stage = stage_parameter_index(s.camera.model);
  if (i < plane) return s.camera.params[static_cast<std::size_t>(i)];
  if (i < plane + 3) return s.laser_plane_in_cam.normal[i - plane];
  if (i == plane + 3) return s.laser_plane_in_cam.d;
  return s.stage_direction_in_cam[i - stage];
}

struct ModelCase {
  const char* calib_preset;
  const char* scan_preset;
  const char* target_id;
  const char* extra_args;  // the stage's depth sign for the telecentric sensor
};

class CalibrateAll : public ::testing::TestWithParam<ModelCase> {};

TEST_P(CalibrateAll, ParametersWithinFourSigmaAndStepsWithinOneMicrometre) {
  const ModelCase& c = GetParam();
  const fs::path dir = test::scratch_dir();
  const std::string seed = std::to_string(test::seed_from_test_name() % 100000);
  RunResult r = run(std::string("simulate --calib-preset ") + c.calib_preset + " --out " +
                        (dir / "set").string() + " --seed " + seed,
                    dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run("calibrate all --images " + (dir / "set").string() + " --target " +
              certificate(c.target_id).string() + " --out " + (dir / "calib.json").string() +
              " " + c.extra_args,
          dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::printf("%s", r.out.c_str());

  const SheetOfLightSensor est = read_sensor_calibration((dir / "calib.json").string());
  const SheetOfLightSensor truth = read_sensor_calibration((dir / "set" / "truth.json").string());
  ASSERT_EQ(est.camera.model, truth.camera.model);
  ASSERT_GT(est.covariance.size(), 0);
  const std::vector<std::string> names = sensor_parameter_names(est.camera.model);
  int checked = 0;
  for (std::size_t i = 0; i < names.size(); ++i) {
    const double sigma = std::sqrt(est.covariance(static_cast<int>(i), static_cast<int>(i)));
    const double err = parameter(est, names[i]) - parameter(truth, names[i]);
    if (sigma == 0) {  // held by the model (telecentric distortion centre, plane depth gauge)
      std::printf("  %-18s %+.4e (held, not estimated)\n", names[i].c_str(), err);
      continue;
    }
    ++checked;
    std::printf("  %-18s err %+.4e  sigma %.4e  %+.2f sigma\n", names[i].c_str(), err, sigma,
                err / sigma);
    EXPECT_LE(std::abs(err), kCalibSigmas * sigma) << names[i];
  }
  EXPECT_GE(checked, 9);

  // The joint covariance is a covariance: positive semi-definite (judged on the correlation
  // scale, where the parts' units do not matter; rank-deficient: the unit vectors and the held
  // parameters), with the camera-plane and camera-stage cross blocks filled (both depend on
  // the camera, calibrate_set.cpp).
  constexpr double kPsdTolerance = 1e-9;  // smallest eigenvalue / largest, correlation scale
  {
    const Eigen::VectorXd var = est.covariance.diagonal();
    Eigen::VectorXd inv_sd = Eigen::VectorXd::Zero(var.size());
    for (int i = 0; i < var.size(); ++i) inv_sd[i] = var[i] > 0 ? 1 / std::sqrt(var[i]) : 0.0;
    const Eigen::MatrixXd corr = inv_sd.asDiagonal() * est.covariance * inv_sd.asDiagonal();
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(corr);
    std::printf("  joint correlation eigenvalues: min %.3e max %.3e\n",
                eig.eigenvalues().minCoeff(), eig.eigenvalues().maxCoeff());
    EXPECT_GE(eig.eigenvalues().minCoeff(), -kPsdTolerance * eig.eigenvalues().maxCoeff());
    const int n_cam = laser_plane_parameter_index(est.camera.model);
    EXPECT_GT(est.covariance.block(n_cam, 0, 4, n_cam).cwiseAbs().maxCoeff(), 0.0);
    EXPECT_GT(est.covariance.block(n_cam + 4, 0, 3, n_cam).cwiseAbs().maxCoeff(), 0.0);
  }

  r = run(std::string("simulate --preset ") + c.scan_preset + " --out " +
              (dir / "scan").string() + " --seed " + seed,
          dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run("reconstruct " + (dir / "scan").string() + " --calib " + (dir / "calib.json").string() +
              " --out " + (dir / "cloud.ply").string(),
          dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run("steps " + (dir / "cloud.ply").string() + " --truth " +
              (dir / "scan" / "truth.json").string() + " --out " + (dir / "steps.json").string(),
          dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::printf("%s", r.out.c_str());
  const Json steps = read_json_file((dir / "steps.json").string());
  const Json& deviations = steps.at("truth").at("deviations");
  ASSERT_FALSE(deviations.empty());
  for (const Json& d : deviations)
    EXPECT_LE(std::abs(d.at("error_mm").get<double>()) * 1e3, kStepTolUm) << dump_json(d);
}

INSTANTIATE_TEST_SUITE_P(
    Models, CalibrateAll,
    ::testing::Values(
        ModelCase{"calib_telecentric", "default_step_master", "sim_circles_7x9_1mm",
                  "--stage-depth-sign +1"},
        ModelCase{"calib_pinhole", "pinhole_step_master", "sim_chessboard_6x7_1p5mm", ""},
        ModelCase{"calib_scheimpflug", "scheimpflug_step_master", "sim_chessboard_6x7_1p5mm",
                  ""}),
    [](const auto& info) { return std::string(info.param.calib_preset).substr(6); });

// A small pinhole set (4 views, laser images, one stage series) to damage.
class CalibrateBadInput : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = test::binary_dir() / "test-scratch" / "CalibrateBadInput.suite";
    fs::remove_all(root_);
    fs::create_directories(root_);
    RunResult r = run("simulate --calib-preset calib_pinhole --print-config", root_);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    Json config = parse_json(r.out, "calib_pinhole");
    config["views"] = {{"count", 4}};
    config["motion"]["series"] = 1;
    write_file_atomic((root_ / "small.json").string(), dump_json(config));
    r = run("simulate --calib-config " + (root_ / "small.json").string() + " --out " +
                (root_ / "set").string() + " --seed 11",
            root_);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static fs::path set() { return root_ / "set"; }
  static std::string target() { return certificate("sim_chessboard_6x7_1p5mm").string(); }
  RunResult calibrate(const std::string& what, const fs::path& images, const fs::path& out,
                      const std::string& target_path) {
    return run("calibrate " + what + " --images " + images.string() + " --target " + target_path +
                   " --out " + out.string(),
               out.parent_path());
  }
  static fs::path root_;
};
fs::path CalibrateBadInput::root_;

TEST_F(CalibrateBadInput, TheSmallSetCalibratesAndModifiedImagesAreRefused) {
  const fs::path dir = test::scratch_dir();
  RunResult r = calibrate("camera", set(), dir / "camera.json", target());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(schema_of(read_json_file((dir / "camera.json").string())),
            "tracemet.camera_calibration/1");
  // Raw data must not change after capture: an edited image is named, nothing is written.
  fs::copy(set(), dir / "set", fs::copy_options::recursive);
  const fs::path image = dir / "set" / "images" / "view_02.png";
  write_file_atomic(image.string(), read_file(image.string()) + "x");
  r = calibrate("all", dir / "set", dir / "calib.json", target());
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_THAT(r.err, HasSubstr("view_02.png: SHA-256"));
  EXPECT_FALSE(fs::exists(dir / "calib.json"));
}

TEST_F(CalibrateBadInput, WrongCertificateTooFewViewsAndTargetNotFound) {
  const fs::path dir = test::scratch_dir();
  // The certificate the set was not taken with.
  RunResult r = calibrate("camera", set(), dir / "a.json", certificate("sim_circles_7x9_1mm").string());
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_THAT(r.err, HasSubstr("taken with target 'sim_chessboard_6x7_1p5mm'"));
  EXPECT_FALSE(fs::exists(dir / "a.json"));
  // A plain directory with two of the target images: too few views (the pinhole needs 4).
  fs::create_directories(dir / "two");
  for (const char* f : {"view_00.png", "view_01.png"})
    fs::copy_file(set() / "images" / f, dir / "two" / f);
  r = run("calibrate camera --model pinhole --images " + (dir / "two").string() + " --target " +
              target() + " --out " + (dir / "b.json").string(),
          dir);
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_THAT(r.err, HasSubstr("error: "));
  EXPECT_FALSE(fs::exists(dir / "b.json"));
  // A plain directory needs the model.
  r = calibrate("camera", dir / "two", dir / "c.json", target());
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_THAT(r.err, HasSubstr("give it (pinhole, scheimpflug or telecentric)"));
  // An image without the target among enough good ones: skipped with a warning naming it.
  fs::create_directories(dir / "five");
  for (const char* f : {"view_00.png", "view_01.png", "view_02.png", "view_03.png"})
    fs::copy_file(set() / "images" / f, dir / "five" / f);
  // A dark frame of the same size (a laser image would not do: the board shows through it).
  const cv::Mat first = read_grey_png((set() / "images" / "view_00.png").string());
  write_file_atomic((dir / "five" / "view_04.png").string(),
                    encode_png(cv::Mat(first.size(), first.type(), cv::Scalar(0))));
  r = run("calibrate camera --model pinhole --images " + (dir / "five").string() + " --target " +
              target() + " --out " + (dir / "d.json").string(),
          dir);
  // Four views remain: the minimum, so it calibrates and names the skipped image.
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("view_04.png"));
}

TEST_F(CalibrateBadInput, UsageErrorsWriteNothing) {
  const fs::path dir = test::scratch_dir();
  RunResult r = run("calibrate lasers --images " + set().string() + " --target " + target() +
                        " --out " + (dir / "a.json").string(),
                    dir);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("'lasers' is not camera, laser, motion or all"));
  r = run("calibrate all --images " + set().string() + " --out " + (dir / "a.json").string(), dir);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--target"));
  // The output may not land inside the raw data.
  r = calibrate("all", set(), set() / "calib.json", target());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_FALSE(fs::exists(set() / "calib.json"));
  r = run("calibrate all --images " + set().string() + " --target " + target() + " --out " +
              (dir / "a.json").string() + " --stage-depth-sign 2",
          dir);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--stage-depth-sign"));
  EXPECT_FALSE(fs::exists(dir / "a.json"));
}

}  // namespace
}  // namespace tracemet
