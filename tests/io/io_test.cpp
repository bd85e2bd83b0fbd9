#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <limits>

#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "io/image_io.h"
#include "io/ply.h"
#include "io/scan_dir.h"
#include "io/stage_csv.h"
#include "test_util.h"

namespace tracemet {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

std::string expect_input_error(const std::string& text) {
  try {
    (void)parse_stage_csv(text, "stage.csv", 3);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError for:\n" << text;
  return "";
}

TEST(StageCsv, RoundTripIsExact) {
  std::vector<StageSample> s = {{0, 0.1, 0.0}, {1, 0.1 + 1.0 / 3.0, 0.025}, {2, 0.9, 0.05}};
  const auto back = parse_stage_csv(format_stage_csv(s), "stage.csv", 3);
  ASSERT_EQ(back.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(back[i].frame, i);
    EXPECT_EQ(back[i].position_mm, s[i].position_mm);  // %.17g round-trips bit-exactly
    EXPECT_EQ(back[i].time_s, s[i].time_s);
  }
  // Decreasing positions (a stage moving backwards) are valid too.
  EXPECT_NO_THROW((void)parse_stage_csv("frame,position_mm,time_s\n0,3,0\n1,2,1\n2,1,2\n", "s", 3));
}

TEST(StageCsv, BadInputNamesFileAndLine) {
  EXPECT_THAT(expect_input_error("frame,position_mm,time_s\n0,0,0\n1,0.01,0\n"),
              HasSubstr("has 2 rows but the scan has 3 frames"));
  EXPECT_THAT(expect_input_error("frame,position_mm,time_s\n0,0,0\n1,nan,0\n2,0.02,0\n"),
              HasSubstr("stage.csv:3: position_mm"));
  EXPECT_THAT(expect_input_error("frame,position_mm,time_s\n0,0,0\n1,0.02,0\n2,0.01,0\n"),
              HasSubstr("stage.csv:4: position_mm 0.01 breaks the monotonic"));
  EXPECT_THAT(expect_input_error("frame,position_mm,time_s\n0,0,0\n1,0,0\n2,0.01,0\n"),
              HasSubstr("stage.csv:3"));
  EXPECT_THAT(expect_input_error("frame,pos,time\n"),
              HasSubstr("stage.csv:1: expected the header"));
  EXPECT_THAT(expect_input_error("frame,position_mm,time_s\n0,0,0\n2,0.01,0\n"),
              HasSubstr("stage.csv:3: frame 2 out of order"));
  EXPECT_THAT(expect_input_error("frame,position_mm,time_s\n0,0\n"),
              HasSubstr("stage.csv:2: expected 3 fields"));
}

TEST(Png, EightAndSixteenBitRoundTrip) {
  const auto dir = test::scratch_dir();
  for (int depth : {CV_8U, CV_16U}) {
    cv::Mat img(7, 11, CV_MAKETYPE(depth, 1));
    for (int r = 0; r < img.rows; ++r)
      for (int c = 0; c < img.cols; ++c) {
        if (depth == CV_8U)
          img.at<uchar>(r, c) = static_cast<uchar>(r * 31 + c);
        else
          img.at<ushort>(r, c) = static_cast<ushort>(r * 5000 + c);
      }
    const std::string path = (dir / ("img" + std::to_string(depth) + ".png")).string();
    write_file_atomic(path, encode_png(img));
    const cv::Mat back = read_grey_png(path);
    ASSERT_EQ(back.type(), img.type());
    EXPECT_EQ(cv::countNonZero(back != img), 0);
  }
}

TEST(Png, CorruptAndMissingFilesAreNamed) {
  const auto dir = test::scratch_dir();
  const std::string bad = (dir / "bad.png").string();
  cv::Mat img(8, 8, CV_8UC1, cv::Scalar(3));
  std::string bytes = encode_png(img);
  write_file_atomic(bad, bytes.substr(0, bytes.size() / 2));
  try {
    (void)read_grey_png(bad, "frame 4");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("bad.png (frame 4)"));
  }
  write_file_atomic(bad, "not a png at all");
  EXPECT_THROW((void)read_grey_png(bad), InputError);
  EXPECT_THROW((void)read_grey_png((dir / "none.png").string()), IoError);
}

TEST(Ply, BinaryRoundTripWithExtras) {
  PointCloud c;
  for (int i = 0; i < 50; ++i) {
    c.xyz.emplace_back(0.1 * i, -1.0 / (i + 1), 1e-6 * i * i);
    c.frame.push_back(i / 10);
    c.u.push_back(static_cast<float>(i + 0.25));
    c.v.push_back(static_cast<float>(100.5 - i));
    c.sigma_px.push_back(0.01f * static_cast<float>(i));
  }
  const auto path = (test::scratch_dir() / "c.ply").string();
  write_ply(path, c, {"producer test"});
  const PointCloud back = read_ply(path);
  ASSERT_EQ(back.size(), c.size());
  ASSERT_TRUE(back.has_image_extras());
  for (std::size_t i = 0; i < c.size(); ++i) {
    EXPECT_EQ(back.xyz[i], c.xyz[i]);  // doubles are stored, so bit-exact
    EXPECT_EQ(back.frame[i], c.frame[i]);
    EXPECT_EQ(back.u[i], c.u[i]);
    EXPECT_EQ(back.sigma_px[i], c.sigma_px[i]);
  }
}

TEST(Ply, CovarianceTermsRoundTripAndOldFilesStillRead) {
  PointCloud c;
  for (int i = 0; i < 20; ++i) {
    c.xyz.emplace_back(0.1 * i, 0.2, -0.3);
    c.frame.push_back(i);
    c.u.push_back(1.0f * i);
    c.v.push_back(2.0f);
    c.sigma_px.push_back(0.02f);
    Eigen::Matrix3d m;
    m << 1e-7 * (i + 1), 2e-8, -3e-8, 2e-8, 4e-7, 1e-9, -3e-8, 1e-9, 9e-7;
    c.covariance_mm2.push_back(pack_covariance(m));
    c.total_covariance_mm2.push_back(pack_covariance(2 * m));
  }
  const auto dir = test::scratch_dir();
  write_ply((dir / "cov.ply").string(), c);
  const PointCloud back = read_ply((dir / "cov.ply").string());
  ASSERT_TRUE(back.has_covariance());
  ASSERT_TRUE(back.has_total_covariance());
  for (std::size_t i = 0; i < c.size(); ++i) {
    EXPECT_EQ(back.covariance_mm2[i], c.covariance_mm2[i]);  // floats stored: bit-exact
    EXPECT_EQ(back.total_covariance_mm2[i], c.total_covariance_mm2[i]);
    EXPECT_EQ(unpack_covariance(back.covariance_mm2[i])(2, 0), c.covariance_mm2[i][2]);
  }
  // A cloud without them writes the old layout (40 bytes per point) and reads back without.
  PointCloud old = c;
  old.covariance_mm2.clear();
  old.total_covariance_mm2.clear();
  const std::string bytes = encode_ply(old);
  EXPECT_EQ(bytes.find("cxx"), std::string::npos);
  write_file_atomic((dir / "old.ply").string(), bytes);
  const PointCloud old_back = read_ply((dir / "old.ply").string());
  EXPECT_TRUE(old_back.has_image_extras());
  EXPECT_FALSE(old_back.has_covariance());
  // A negative variance names the vertex.
  PointCloud bad = c;
  bad.covariance_mm2[7][3] = -1e-7f;
  write_ply((dir / "bad.ply").string(), bad);
  try {
    (void)read_ply((dir / "bad.ply").string());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("vertex 7"));
    EXPECT_THAT(e.what(), HasSubstr("cyy"));
  }
}

TEST(Ply, AsciiWithCrlfAndExtraElements) {
  const auto path = (test::scratch_dir() / "a.ply").string();
  write_file_atomic(path,
                    "ply\r\nformat ascii 1.0\r\ncomment x\r\nelement vertex 2\r\n"
                    "property float x\r\nproperty float y\r\nproperty float z\r\n"
                    "property float confidence\r\n"
                    "element range_grid 3\r\nproperty list uchar int vertex_indices\r\n"
                    "end_header\r\n1 2 3 0.5\r\n-1 0.5 2 1\r\n1 0\r\n0\r\n1 1\r\n");
  const PointCloud c = read_ply(path);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.xyz[1], Eigen::Vector3d(-1, 0.5, 2));
  EXPECT_FALSE(c.has_image_extras());
}

TEST(Ply, TruncatedBinaryIsAnError) {
  PointCloud c;
  c.xyz.assign(10, Eigen::Vector3d(1, 2, 3));
  std::string bytes = encode_ply(c);
  const auto path = (test::scratch_dir() / "t.ply").string();
  write_file_atomic(path, bytes.substr(0, bytes.size() - 5));
  try {
    (void)read_ply(path);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("truncated"));
  }
}

// The positions-only reader agrees with the full reader bit for bit (binary with covariances,
// ASCII fallback) and keeps its errors.
TEST(Ply, PositionsOnlyReaderMatchesTheFullReader) {
  PointCloud c;
  for (int i = 0; i < 30; ++i) {
    c.xyz.emplace_back(0.1 * i, -1.0 / (i + 1), 1e-6 * i * i);
    c.frame.push_back(i);
    c.u.push_back(1.0f * i);
    c.v.push_back(2.0f);
    c.sigma_px.push_back(0.02f);
    c.covariance_mm2.push_back(pack_covariance(1e-7 * Eigen::Matrix3d::Identity()));
  }
  const auto dir = test::scratch_dir();
  const std::string bytes = encode_ply(c);
  EXPECT_EQ(parse_ply_positions(bytes, "c.ply"), c.xyz);
  const std::string ascii =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
      "property float z\nend_header\n1 2 3\n-1 0.5 2\n";
  EXPECT_EQ(parse_ply_positions(ascii, "a.ply"), parse_ply_cloud(ascii, "a.ply").xyz);
  try {
    (void)parse_ply_positions(bytes.substr(0, bytes.size() - 5), "t.ply");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("truncated"));
  }
  PointCloud bad = c;
  bad.xyz[4].y() = std::numeric_limits<double>::quiet_NaN();
  try {
    (void)parse_ply_positions(encode_ply(bad), "n.ply");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("vertex 4"));
  }
}

ScanManifest small_manifest() {
  ScanManifest m;
  m.created_by = "io_test";
  m.bit_depth = 8;
  m.roi = {10, 20, 16, 8};
  m.noise = {1.5, 0.02};
  return m;
}

fs::path write_small_scan(const fs::path& dir) {
  ScanWriter w(dir, small_manifest());
  std::vector<StageSample> stage;
  for (int i = 0; i < 3; ++i) {
    w.add_frame(cv::Mat(8, 16, CV_8UC1, cv::Scalar(10 * i)));
    stage.push_back({i, 0.01 * i, 0.1 * i});
  }
  w.add_file("truth.json", "{}\n");
  w.commit(stage);
  return dir;
}

TEST(ScanDirectory, WriteThenReadVerifiesHashes) {
  const auto dir = write_small_scan(test::scratch_dir() / "scan");
  ScanDirectory scan(dir);
  EXPECT_EQ(scan.frame_count(), 3);
  EXPECT_EQ(scan.manifest().roi.y, 20);
  EXPECT_EQ(scan.scan_id().size(), 64u);
  EXPECT_EQ(scan.load_frame(2).at<uchar>(0, 0), 20);
  // Writing to an existing directory is refused and leaves it intact.
  EXPECT_THROW(write_small_scan(dir), IoError);
  EXPECT_NO_THROW(ScanDirectory again(dir));
}

TEST(ScanDirectory, ModifiedOrMissingFrameIsNamed) {
  const auto dir = write_small_scan(test::scratch_dir() / "scan");
  const auto frame1 = dir / "frames" / "000001.png";
  const std::string original = read_file(frame1.string());
  write_file_atomic(frame1.string(), original.substr(0, original.size() - 10));
  try {
    ScanDirectory scan(dir);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("000001.png: SHA-256 does not match"));
  }
  fs::remove(frame1);
  try {
    ScanDirectory scan(dir);
    FAIL();
  } catch (const IoError& e) {
    EXPECT_THAT(e.what(), HasSubstr("000001.png: file listed in scan.json is missing"));
  }
}

TEST(ScanDirectory, ManifestUnknownFieldIsNamed) {
  Json j = to_json(small_manifest());
  j["frame_count"] = 1;
  j["sensor"]["exposure"] = 3;
  try {
    (void)manifest_from_json(j, "scan.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("scan.json: sensor: unknown field(s) 'exposure'"));
  }
}

}  // namespace
}  // namespace tracemet
