// Point-cloud files (io/cloud_io.h): PLY, PCD (ASCII, binary), XYZ; units; the unit
// plausibility check against a mesh; errors naming the place; every truncation of every binary
// format an error, never a crash.
#include "io/cloud_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
#include <limits>
#include <string>

#include "core/error.h"
#include "core/file_util.h"
#include "io/ply.h"
#include "test_util.h"

namespace tracemet {
namespace {

using test::input_error_message;
using ::testing::AllOf;
using ::testing::HasSubstr;

PointCloud test_cloud() {
  PointCloud c;
  for (int i = 0; i < 17; ++i) c.xyz.emplace_back(0.1 * i - 0.75, 1.0 / (i + 1), 3.0 + 1e-7 * i);
  return c;
}

TEST(CloudIo, EveryFormatRoundTripsThroughAFileBitExactly) {
  const PointCloud cloud = test_cloud();
  const auto dir = test::scratch_dir();
  const std::pair<std::string, std::string> cases[] = {{"c.ply", encode_ply(cloud)},
                                                       {"a.pcd", encode_pcd(cloud, false)},
                                                       {"b.PCD", encode_pcd(cloud, true)},
                                                       {"c.xyz", encode_xyz(cloud)}};
  const char* formats[] = {"binary little-endian PLY", "ASCII PCD", "binary PCD", "XYZ"};
  for (std::size_t k = 0; k < 4; ++k) {
    const std::string path = (dir / cases[k].first).string();
    write_file_atomic(path, cases[k].second);
    CloudSummary summary;
    const PointCloud back = read_cloud(path, {}, &summary);
    ASSERT_EQ(back.size(), cloud.size()) << path;
    for (std::size_t i = 0; i < cloud.size(); ++i) EXPECT_EQ(back.xyz[i], cloud.xyz[i]) << path;
    EXPECT_EQ(summary.format, formats[k]);
    EXPECT_EQ(summary.points, cloud.size());
    EXPECT_TRUE(summary.warnings.empty()) << path;
    EXPECT_EQ(to_json(summary)["status"], "ok");
  }
}

TEST(CloudIo, PcdFieldsInAnyOrderWithOthersSkipped) {
  // rgb and normal fields around x y z, float32 x, double y, int16 z; PCL's "_" padding.
  std::string ascii =
      "# .PCD v0.7 - Point Cloud Data file format\r\nVERSION 0.7\r\n"
      "FIELDS rgb z _ y x normal\r\nSIZE 4 2 1 8 4 4\r\nTYPE U I U F F F\r\nCOUNT 1 1 2 1 1 3\r\n"
      "WIDTH 2\r\nHEIGHT 1\r\nVIEWPOINT 0 0 0 1 0 0 0\r\nPOINTS 2\r\nDATA ascii\r\n"
      "4294967295 -3 0 0 2.5 1.25 0 0 1\r\n0 7 0 0 -1e3 +4 0 1 0\r\n";
  const PointCloud a = parse_cloud(ascii, "a.pcd", CloudFormat::kPcd);
  ASSERT_EQ(a.size(), 2u);
  EXPECT_EQ(a.xyz[0], Eigen::Vector3d(1.25, 2.5, -3));
  EXPECT_EQ(a.xyz[1], Eigen::Vector3d(4, -1000, 7));

  // The same layout in binary: 4 + 2 + 2 + 8 + 4 + 12 = 32 bytes per point.
  std::string binary = ascii.substr(0, ascii.find("DATA")) + "DATA binary\n";
  auto put = [&](const auto v) { binary.append(reinterpret_cast<const char*>(&v), sizeof v); };
  for (int i = 0; i < 2; ++i) {
    put(std::uint32_t{0xffffff});
    put(static_cast<std::int16_t>(-3 + 10 * i));
    put(std::uint16_t{0});
    put(2.5 * (i + 1));
    put(static_cast<float>(1.25 * (i + 1)));
    for (int k = 0; k < 3; ++k) put(0.0f);
  }
  const PointCloud b = parse_cloud(binary, "b.pcd", CloudFormat::kPcd);
  ASSERT_EQ(b.size(), 2u);
  EXPECT_EQ(b.xyz[1], Eigen::Vector3d(2.5, 5.0, 7));
}

TEST(CloudIo, PcdErrorsAndOrganisedNaN) {
  const std::string head =
      "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 2\nPOINTS 4\n";
  CloudSummary summary;
  const PointCloud organised =
      parse_cloud(head + "DATA ascii\n1 2 3\nnan nan nan\n4 5 6\nnan nan nan\n", "o.pcd",
                  CloudFormat::kPcd, {}, &summary);
  EXPECT_EQ(organised.size(), 2u);
  EXPECT_EQ(summary.dropped_points, 2u);
  EXPECT_THAT(summary.warnings.back(), HasSubstr("o.pcd: 2 points without a return (NaN)"));
  // Outside an organised cloud a NaN is an error, as is an infinity anywhere.
  const std::string flat = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\nPOINTS 2\n";
  EXPECT_THAT(input_error_message([&] {
                (void)parse_cloud(flat + "DATA ascii\n1 2 3\n1 nan 3\n", "n.pcd",
                                  CloudFormat::kPcd);
              }),
              HasSubstr("n.pcd: line 9: non-finite coordinate"));
  EXPECT_THAT(input_error_message([&] {
                (void)parse_cloud(head + "DATA ascii\n1 2 3\ninf 0 0\n", "i.pcd",
                                  CloudFormat::kPcd);
              }),
              HasSubstr("i.pcd: line 10: non-finite"));
  EXPECT_THAT(input_error_message([&] {
                (void)parse_cloud(flat + "DATA binary_compressed\n", "z.pcd", CloudFormat::kPcd);
              }),
              HasSubstr("z.pcd: line 7: DATA binary_compressed is not supported"));
  EXPECT_THAT(input_error_message([&] {
                (void)parse_cloud(flat + "DATA ascii\n1 2 3\n", "t.pcd", CloudFormat::kPcd);
              }),
              HasSubstr("t.pcd: line 8: the file ends after 1 of 2 points (truncated?)"));
  EXPECT_THAT(input_error_message([&] {
                (void)parse_cloud(flat + "DATA ascii\n1 2 3 4\n", "c.pcd", CloudFormat::kPcd);
              }),
              HasSubstr("c.pcd: line 8: expected 3 values"));
  EXPECT_THAT(input_error_message([] {
                (void)parse_cloud("FIELDS x y\nSIZE 4 4\nTYPE F F\nWIDTH 1\nDATA ascii\n1 2\n",
                                  "xy.pcd", CloudFormat::kPcd);
              }),
              HasSubstr("xy.pcd: PCD has no field z"));
  EXPECT_THAT(input_error_message([&] {
                (void)parse_cloud(flat + "DATA binary\n" + std::string(20, '\0'), "b.pcd",
                                  CloudFormat::kPcd);
              }),
              AllOf(HasSubstr("b.pcd: byte offset"),
                    HasSubstr("truncated binary PCD (expected 2 points of 12 bytes")));
  EXPECT_THAT(input_error_message([] { (void)parse_cloud("hello\n", "h.pcd", CloudFormat::kPcd); }),
              HasSubstr("h.pcd: line 1: unknown PCD header keyword 'hello'"));
  // A viewpoint that is not the identity is read as stored, with a warning.
  (void)parse_cloud(
      "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nVIEWPOINT 1 0 0 1 0 0 0\n"
      "POINTS 1\nDATA ascii\n1 2 3\n",
      "v.pcd", CloudFormat::kPcd, {}, &summary);
  EXPECT_THAT(summary.warnings.front(), HasSubstr("v.pcd: the VIEWPOINT is not the identity"));
}

TEST(CloudIo, XyzSeparatorsCommentsAndErrors) {
  const std::string text =
      "# exported by a scanner\r\n1 2 3\r\n\r\n4,5,6,0.8,extra\r\n  7;8\t9  # trailing\r\n";
  const PointCloud c = parse_cloud(text, "s.xyz", CloudFormat::kXyz);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c.xyz[1], Eigen::Vector3d(4, 5, 6));
  EXPECT_EQ(c.xyz[2], Eigen::Vector3d(7, 8, 9));
  EXPECT_THAT(
      input_error_message([] { (void)parse_cloud("1 2 3\nX Y Z\n", "h.xyz", CloudFormat::kXyz); }),
      HasSubstr("h.xyz: line 2: 'X' is not a number"));
  EXPECT_THAT(input_error_message([] { (void)parse_cloud("1 2\n", "s.xyz", CloudFormat::kXyz); }),
              HasSubstr("s.xyz: line 1: expected x y z, found 2"));
  EXPECT_THAT(
      input_error_message([] { (void)parse_cloud("1 2 inf\n", "i.xyz", CloudFormat::kXyz); }),
      HasSubstr("i.xyz: line 1: non-finite"));
  EXPECT_THAT(
      input_error_message([] { (void)parse_cloud("# nothing\n", "e.xyz", CloudFormat::kXyz); }),
      HasSubstr("e.xyz: empty cloud"));
}

TEST(CloudIo, PlyCloudsKeepTheirExtrasAndScaleCovariances) {
  PointCloud c = test_cloud();
  for (std::size_t i = 0; i < c.size(); ++i) {
    c.frame.push_back(static_cast<std::int32_t>(i));
    c.u.push_back(1.5f);
    c.v.push_back(2.5f);
    c.sigma_px.push_back(0.1f);
    c.covariance_mm2.push_back({4e-6f, 0, 0, 1e-6f, 0, 9e-6f});
  }
  CloudReadOptions metres;
  metres.units.unit = LengthUnit::kMetre;
  CloudSummary summary;
  const PointCloud back = parse_cloud(encode_ply(c), "c.ply", CloudFormat::kPly, metres, &summary);
  ASSERT_TRUE(back.has_image_extras());
  ASSERT_TRUE(back.has_covariance());
  EXPECT_NEAR((back.xyz[3] - 1000.0 * c.xyz[3]).norm(), 0.0, 1e-12);
  EXPECT_FLOAT_EQ(back.covariance_mm2[0][0], 4.0f);  // 4e-6 m² = 4 mm²
  EXPECT_EQ(back.u[0], 1.5f);                        // pixels do not scale
  // A Stanford-style ASCII PLY with faces and a range_grid reads as a cloud.
  const std::string ascii =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
      "element range_grid 2\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n1 0\n0\n";
  EXPECT_EQ(parse_cloud(ascii, "s.ply", CloudFormat::kPly).size(), 3u);
  EXPECT_THAT(input_error_message([&] {
                (void)parse_cloud(ascii.substr(0, ascii.size() - 2), "t.ply", CloudFormat::kPly);
              }),
              HasSubstr("t.ply: line 17: range_grid 1: file ends before this record"));
}

TEST(CloudIo, UnitsAndImplausibleExtents) {
  PointCloud metres_cloud;
  metres_cloud.xyz = {{0, 0, 0}, {0.16, 0.05, 0.02}};
  CloudSummary summary;
  (void)parse_cloud(encode_xyz(metres_cloud), "m.xyz", CloudFormat::kXyz, {}, &summary);
  ASSERT_EQ(summary.warnings.size(), 1u);
  EXPECT_THAT(summary.warnings[0], HasSubstr("m.xyz: extent 0.16 mm is implausibly small"));
  CloudReadOptions um;
  um.units.unit = LengthUnit::kMicrometre;
  PointCloud micrometres;
  micrometres.xyz = {{0, 0, 0}, {20000, 0, 0}};
  const PointCloud c =
      parse_cloud(encode_pcd(micrometres, true), "u.pcd", CloudFormat::kPcd, um, &summary);
  EXPECT_NEAR(c.xyz[1].x(), 20.0, 1e-12);
  EXPECT_TRUE(summary.warnings.empty());
  // The same data declared in mm is implausibly large.
  (void)parse_cloud(encode_pcd(micrometres, true), "u.pcd", CloudFormat::kPcd, {}, &summary);
  EXPECT_THAT(summary.warnings.at(0), HasSubstr("is the file in micrometres?"));
  EXPECT_EQ(cloud_format_from_path("scan.XYZ"), CloudFormat::kXyz);
  EXPECT_THAT(input_error_message([] { (void)cloud_format_from_path("scan.las"); }),
              HasSubstr("scan.las: unknown point-cloud format '.las'"));
  EXPECT_THROW((void)read_cloud("/nonexistent/c.pcd"), IoError);
}

TEST(CloudIo, EveryTruncationIsAnErrorOrACloudNeverACrash) {
  const PointCloud cloud = test_cloud();
  PointCloud with_extras = cloud;
  with_extras.covariance_mm2.assign(cloud.size(), {1, 0, 0, 1, 0, 1});
  struct Case {
    std::string name;
    CloudFormat format;
    std::string bytes;
    bool binary;
  };
  const Case cases[] = {{"b.ply", CloudFormat::kPly, encode_ply(with_extras), true},
                        {"b.pcd", CloudFormat::kPcd, encode_pcd(cloud, true), true},
                        {"a.pcd", CloudFormat::kPcd, encode_pcd(cloud, false), false},
                        {"c.xyz", CloudFormat::kXyz, encode_xyz(cloud), false}};
  for (const Case& c : cases) {
    int errors = 0;
    for (std::size_t n = 0; n < c.bytes.size(); ++n) {
      try {
        const PointCloud p = parse_cloud(c.bytes.substr(0, n), c.name, c.format);
        EXPECT_FALSE(c.binary) << c.name << " cut at " << n << " read as a cloud";
        EXPECT_LE(p.size(), cloud.size());
      } catch (const InputError& e) {
        ++errors;
        EXPECT_THAT(e.what(), HasSubstr(c.name + ": ")) << "cut at " << n;
      }
    }
    EXPECT_GT(errors, 0) << c.name;
  }
  // Corrupt counts: more points than the data holds, or than the file could hold at all.
  std::string pcd = encode_pcd(cloud, true);
  pcd.replace(pcd.find("POINTS 17"), 9, "POINTS 100");
  EXPECT_THAT(input_error_message([&] { (void)parse_cloud(pcd, "p.pcd", CloudFormat::kPcd); }),
              HasSubstr("truncated binary PCD (expected 100 points"));
  pcd.replace(pcd.find("POINTS 100"), 10, "POINTS 99999999999");
  EXPECT_THAT(input_error_message([&] { (void)parse_cloud(pcd, "p.pcd", CloudFormat::kPcd); }),
              HasSubstr("p.pcd: line 10: POINTS value '99999999999' is not an integer between 0 "
                        "and the file size"));
}

}  // namespace
}  // namespace tracemet
