// io/calibration_set.h: a manifest set is read with every image checked against its SHA-256, a
// plain directory becomes target views, and each malformed manifest is an InputError naming
// the file and field.
#include "io/calibration_set.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "core/error.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "core/sha256.h"
#include "test_util.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// Stand-in image bytes: the reader hashes files, it does not decode them.
void write_image(const fs::path& dir, const std::string& file, const std::string& bytes) {
  fs::create_directories((dir / file).parent_path());
  write_file_atomic((dir / file).string(), bytes);
}

Json image_entry(const fs::path& dir, const std::string& file, Json fields) {
  fields["file"] = file;
  fields["sha256"] = sha256_hex(read_file((dir / file).string()));
  return fields;
}

// A manifest with two target views, the laser image of view 1 and a two-capture stage series.
Json small_manifest(const fs::path& dir) {
  write_image(dir, "images/view_00.png", "target 0");
  write_image(dir, "images/view_01.png", "target 1");
  write_image(dir, "images/view_01_laser.png", "laser 1");
  write_image(dir, "images/motion_00_0.png", "motion 0");
  write_image(dir, "images/motion_00_1.png", "motion 1");
  Json images = Json::array();
  images.push_back(image_entry(dir, "images/view_00.png", {{"kind", "target"}, {"view", 0}}));
  images.push_back(image_entry(dir, "images/view_01.png", {{"kind", "target"}, {"view", 1}}));
  images.push_back(image_entry(dir, "images/view_01_laser.png", {{"kind", "laser"}, {"view", 1}}));
  images.push_back(
      image_entry(dir, "images/motion_00_0.png",
                  {{"kind", "motion"}, {"series", 0}, {"index", 0}, {"stage_reading_mm", 0.0}}));
  images.push_back(
      image_entry(dir, "images/motion_00_1.png",
                  {{"kind", "motion"}, {"series", 0}, {"index", 1}, {"stage_reading_mm", 1.5}}));
  return Json{{"schema", "tracemet.calibration_set/1"},
              {"created_by", "test"},
              {"sensor_name", "test sensor"},
              {"camera_model", "pinhole"},
              {"image_width", 2456},
              {"image_height", 2058},
              {"roi", {{"x", 100}, {"y", 50}, {"width", 640}, {"height", 480}}},
              {"bit_depth", 12},
              {"noise", {{"read_noise_dn", 2.5}, {"dn_per_electron", 0.25}}},
              {"target_id", "sim_chessboard_6x7_1p5mm"},
              {"images", images}};
}

std::string input_error_of(const fs::path& dir, const Json& manifest) {
  write_file_atomic((dir / "calibset.json").string(), dump_json(manifest));
  try {
    (void)read_calibration_set(dir.string());
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError for " << dump_json(manifest);
  return {};
}

TEST(CalibrationSetReader, ManifestSetIsReadWithKindsViewsAndSensor) {
  const fs::path dir = test::scratch_dir();
  write_file_atomic((dir / "calibset.json").string(), dump_json(small_manifest(dir)));
  const CalibrationSet set = read_calibration_set(dir.string());
  EXPECT_TRUE(set.has_manifest);
  EXPECT_EQ(set.camera_model, "pinhole");
  EXPECT_EQ(set.image_width, 2456);
  EXPECT_EQ(set.roi.x, 100);
  EXPECT_EQ(set.roi.height, 480);
  EXPECT_EQ(set.bit_depth, 12);
  EXPECT_DOUBLE_EQ(set.noise.read_noise_dn, 2.5);
  EXPECT_EQ(set.target_id, "sim_chessboard_6x7_1p5mm");
  ASSERT_EQ(set.of_kind("target").size(), 2u);
  ASSERT_EQ(set.of_kind("laser").size(), 1u);
  EXPECT_EQ(set.of_kind("laser")[0]->view, 1);
  ASSERT_EQ(set.of_kind("motion").size(), 2u);
  EXPECT_DOUBLE_EQ(set.of_kind("motion")[1]->stage_reading_mm, 1.5);
  EXPECT_EQ(set.path_of(*set.of_kind("target")[0]), (dir / "images/view_00.png").string());
}

TEST(CalibrationSetReader, PlainDirectoryGivesTargetViewsInNameOrder) {
  const fs::path dir = test::scratch_dir();
  write_image(dir, "b.JPG", "second");
  write_image(dir, "a.png", "first");
  write_image(dir, "notes.txt", "not an image");
  const CalibrationSet set = read_calibration_set(dir.string());
  EXPECT_FALSE(set.has_manifest);
  ASSERT_EQ(set.images.size(), 2u);
  EXPECT_EQ(set.images[0].file, "a.png");
  EXPECT_EQ(set.images[1].file, "b.JPG");
  EXPECT_EQ(set.images[1].view, 1);
  EXPECT_EQ(set.images[0].kind, "target");
  EXPECT_EQ(set.images[0].sha256, sha256_hex("first"));
}

TEST(CalibrationSetReader, BadSetsNameTheFileAndField) {
  const fs::path dir = test::scratch_dir();
  const Json good = small_manifest(dir);
  {
    Json m = good;
    m["images"][2]["view"] = 5;  // a laser view without a target view
    EXPECT_THAT(input_error_of(dir, m), HasSubstr("laser image of view 5"));
  }
  {
    Json m = good;
    m["images"][1]["view"] = 0;
    EXPECT_THAT(input_error_of(dir, m), HasSubstr("a second target image of view 0"));
  }
  {
    Json m = good;
    m["images"][4]["stage_reading_mm"] = 0.0;
    EXPECT_THAT(input_error_of(dir, m), HasSubstr("fewer than two distinct stage readings"));
  }
  {
    Json m = good;
    m["images"][0]["kind"] = "flat";
    EXPECT_THAT(input_error_of(dir, m), HasSubstr("kind 'flat'"));
  }
  {
    Json m = good;
    m["images"][0]["file"] = "../outside.png";
    EXPECT_THAT(input_error_of(dir, m), HasSubstr("relative path inside the set"));
  }
  {
    Json m = good;
    m["roi"]["width"] = 2400;
    EXPECT_THAT(input_error_of(dir, m), HasSubstr("roi: leaves the 2456 x 2058 sensor"));
  }
  {
    Json m = good;
    m["extra"] = 1;
    EXPECT_THAT(input_error_of(dir, m), HasSubstr("extra"));
  }
  {
    Json m = good;
    fs::remove(dir / "images/motion_00_1.png");
    EXPECT_THAT(input_error_of(dir, m), HasSubstr("images/motion_00_1.png, which is missing"));
    write_image(dir, "images/motion_00_1.png", "motion 1");
  }
  {
    // Raw data must not change between capture and calibration.
    write_image(dir, "images/view_01.png", "target 1, edited");
    EXPECT_THAT(input_error_of(dir, good), HasSubstr("view_01.png: SHA-256"));
  }
}

TEST(CalibrationSetReader, MissingDirectoryOrEmptyPlainDirectory) {
  const fs::path dir = test::scratch_dir();
  EXPECT_THROW((void)read_calibration_set((dir / "absent").string()), IoError);
  try {
    (void)read_calibration_set(dir.string());
    ADD_FAILURE() << "an empty directory was accepted";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("no calibset.json and no image files"));
  }
}

}  // namespace
}  // namespace tracemet
