// Tests of calib/target.h: the certificate reader (strict, errors naming file and field), the
// shipped certificate, and the object-point layout of each target type.
#include "calib/target.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "core/error.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "test_util.h"

namespace tracemet {
namespace {

using ::testing::HasSubstr;

const char* kValid = R"({
  "schema": "tracemet.target_certificate/1",
  "id": "cb_8x11_10mm",
  "type": "chessboard",
  "rows": 8,
  "cols": 11,
  "pitch_mm": 10.0,
  "u_pitch_mm": 0.002,
  "issuer": "Example Metrology Lab",
  "date": "2024-03-01",
  "certificate_number": "EML-2024-0042"
})";

std::string write_scratch(const std::string& name, const std::string& text) {
  const std::string path = (test::scratch_dir() / name).string();
  write_file_atomic(path, text);
  return path;
}

std::string input_error(const std::string& path) {
  try {
    (void)read_target_certificate(path);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError for " << path;
  return "";
}

TEST(TargetCertificate, ReadsAllMembers) {
  const Target t = read_target_certificate(write_scratch("cb.json", kValid));
  EXPECT_EQ(t.id, "cb_8x11_10mm");
  EXPECT_EQ(t.type, TargetType::kChessboard);
  EXPECT_EQ(t.rows, 8);
  EXPECT_EQ(t.cols, 11);
  EXPECT_EQ(t.pitch_mm, 10.0);
  EXPECT_EQ(t.u_pitch_mm, 0.002);
  EXPECT_EQ(t.issuer, "Example Metrology Lab");
  EXPECT_EQ(t.certificate_number, "EML-2024-0042");
  EXPECT_EQ(t.note, "");
  // to_json writes what the reader reads.
  const Target back = target_from_json(to_json(t), "round trip");
  EXPECT_EQ(back.id, t.id);
  EXPECT_EQ(back.rows, t.rows);
  EXPECT_EQ(back.pitch_mm, t.pitch_mm);
  EXPECT_EQ(back.certificate_number, t.certificate_number);
}

TEST(TargetCertificate, MissingPitchNamesFileAndField) {
  Json j = parse_json(kValid, "kValid");
  j.erase("pitch_mm");
  const std::string path = write_scratch("no_pitch.json", dump_json(j));
  const std::string msg = input_error(path);
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("pitch_mm"));
  EXPECT_THAT(msg, HasSubstr("missing"));
}

TEST(TargetCertificate, TypoInFieldIsAnError) {
  Json j = parse_json(kValid, "kValid");
  j["pich_mm"] = 10.0;
  const std::string msg = input_error(write_scratch("typo.json", dump_json(j)));
  EXPECT_THAT(msg, HasSubstr("pich_mm"));
}

TEST(TargetCertificate, InvalidValuesAreErrors) {
  const auto with = [](const char* key, const Json& value) {
    Json j = parse_json(kValid, "kValid");
    j[key] = value;
    return j;
  };
  const auto message = [](const Json& j) {
    try {
      (void)target_from_json(j, "cert.json");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_THAT(message(with("pitch_mm", -1.0)), HasSubstr("pitch_mm must be finite and > 0"));
  EXPECT_THAT(message(with("u_pitch_mm", -0.1)), HasSubstr("u_pitch_mm must be"));
  EXPECT_THAT(message(with("rows", 1)), HasSubstr("rows must be >= 2"));
  EXPECT_THAT(message(with("type", "charuco")), HasSubstr("unknown target type 'charuco'"));
  EXPECT_THAT(message(with("schema", "other/1")), HasSubstr("unsupported schema"));
  EXPECT_THAT(message(with("pitch_mm", "10")), HasSubstr("pitch_mm"));
}

TEST(TargetCertificate, ShippedLinelightCertificate) {
  const std::string path =
      std::string(TRACEMET_SOURCE_DIR) + "/artefacts/targets/linelight_circles_7x7_37p5mm.json";
  const Target t = read_target_certificate(path);
  EXPECT_EQ(t.id, "linelight_circles_7x7_37p5mm");
  EXPECT_EQ(t.type, TargetType::kSymmetricCircles);
  EXPECT_EQ(t.rows, 7);
  EXPECT_EQ(t.cols, 7);
  EXPECT_EQ(t.pitch_mm, 37.5);  // shared/data/README.md
  EXPECT_GT(t.u_pitch_mm, 0.0);
  EXPECT_THAT(t.note, HasSubstr("NOT a certificate"));
}

TEST(TargetObjectPoints, LayoutPerType) {
  Target t;
  t.id = "t";
  t.rows = 3;
  t.cols = 4;
  t.pitch_mm = 2.5;
  for (TargetType type : {TargetType::kChessboard, TargetType::kSymmetricCircles}) {
    t.type = type;
    const auto p = object_points(t);
    ASSERT_EQ(p.size(), 12u);
    EXPECT_EQ(p[0], Eigen::Vector3d(0, 0, 0));
    EXPECT_EQ(p[1], Eigen::Vector3d(2.5, 0, 0));  // along the row first
    EXPECT_EQ(p[4], Eigen::Vector3d(0, 2.5, 0));  // k = i * cols + j
    EXPECT_EQ(p[11], Eigen::Vector3d(7.5, 5.0, 0));
  }
  t.type = TargetType::kAsymmetricCircles;
  const auto p = object_points(t);
  ASSERT_EQ(p.size(), 12u);
  EXPECT_EQ(p[1], Eigen::Vector3d(5.0, 0, 0));      // 2 pitches between neighbours of a row
  EXPECT_EQ(p[4], Eigen::Vector3d(2.5, 2.5, 0));    // odd rows shifted by one pitch
  EXPECT_EQ(p[11], Eigen::Vector3d(15.0, 5.0, 0));  // i = 2 (even row), j = 3
}

}  // namespace
}  // namespace tracemet
