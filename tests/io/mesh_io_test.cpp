// Mesh files (io/mesh_io.h): round trips of every format, the format details users trip over
// (binary STL beginning with "solid", CRLF, OBJ negative indices and quads), units, and errors
// that name the file and the place, including every truncation of every binary format.
#include "io/mesh_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
#include <limits>
#include <string>

#include "core/error.h"
#include "core/file_util.h"
#include "geometry/mesh_shapes.h"
#include "test_util.h"

namespace tracemet {
namespace {

using test::input_error_message;
using ::testing::AllOf;
using ::testing::HasSubstr;

// A box with vertices that are not exact in float: binary STL then rounds them.
TriangleMesh test_box() { return make_box_mesh({-1.1, -2.0, 0.3}, {1.7, 0.9, 2.45}); }

// Same triangles (vertex positions per corner) within `tol_mm`.
void expect_same_triangles(const TriangleMesh& a, const TriangleMesh& b, double tol_mm,
                           const std::string& what) {
  ASSERT_EQ(a.faces.size(), b.faces.size()) << what;
  for (std::size_t f = 0; f < a.faces.size(); ++f)
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR((a.vertices[a.faces[f][k]] - b.vertices[b.faces[f][k]]).norm(), 0.0, tol_mm)
          << what << " face " << f;
}

// float32 rounding of coordinates ~2 mm: 2 * 2^-24 * 2.45 ~ 3e-7 mm.
constexpr double kFloatTolMm = 5e-7;

TEST(MeshIo, EveryFormatRoundTripsThroughAFile) {
  const TriangleMesh box = test_box();
  const auto dir = test::scratch_dir();
  struct Case {
    std::string file;
    std::string bytes;
    double tol_mm;  // 0: doubles with 17 digits round-trip exactly
    std::string format;
  };
  const Case cases[] = {{"b.stl", encode_stl(box, true), kFloatTolMm, "binary STL"},
                        {"a.STL", encode_stl(box, false), 0.0, "ASCII STL"},
                        {"a.ply", encode_ply_mesh(box, false), 0.0, "ASCII PLY"},
                        {"b.Ply", encode_ply_mesh(box, true), 0.0, "binary little-endian PLY"},
                        {"m.obj", encode_obj(box), 0.0, "OBJ"},
                        {"m.off", encode_off(box), 0.0, "OFF"}};
  for (const Case& c : cases) {
    const std::string path = (dir / c.file).string();
    write_file_atomic(path, c.bytes);
    MeshSummary summary;
    const TriangleMesh back = read_mesh(path, {}, &summary);
    expect_same_triangles(box, back, c.tol_mm, c.file);
    EXPECT_EQ(summary.status, "ok");
    EXPECT_EQ(summary.format, c.format) << c.file;
    EXPECT_EQ(summary.source, path);
    // STL's per-facet copies are merged back to the box's 8 corners.
    EXPECT_EQ(back.vertices.size(), 8u) << c.file;
    EXPECT_TRUE(summary.topology.closed()) << c.file;
    EXPECT_TRUE(summary.warnings.empty()) << c.file << ": " << summary.warnings.front();
    EXPECT_EQ(to_json(summary)["topology"]["boundary_edges"], 0);
  }
}

TEST(MeshIo, BinaryStlIsRecognisedBySizeEvenWhenItBeginsWithSolid) {
  std::string stl = encode_stl(test_box(), true);
  stl.replace(0, 12, "solid binary");  // many exporters write this into the binary header
  MeshSummary summary;
  const TriangleMesh m = parse_mesh(stl, "solid.stl", MeshFormat::kStl, {}, &summary);
  EXPECT_EQ(summary.format, "binary STL");
  EXPECT_EQ(m.faces.size(), 12u);
  // ASCII STL that does not start with "solid" is neither.
  EXPECT_THAT(input_error_message(
                  [] { (void)parse_mesh("facet normal 0 0 1\n", "x.stl", MeshFormat::kStl); }),
              HasSubstr("x.stl: not an STL file"));
}

TEST(MeshIo, StlNormalsAgainstTheWindingAreReported) {
  std::string stl = encode_stl(test_box(), true);
  // Negate the stored normal of facets 0 and 5 (bytes 84 + 50 f .. + 12).
  for (int f : {0, 5})
    for (int k = 0; k < 3; ++k) {
      const std::size_t at = 84 + 50 * f + 4 * k + 3;  // sign bit of the float
      stl[at] = static_cast<char>(stl[at] ^ 0x80);
    }
  MeshSummary summary;
  (void)parse_mesh(stl, "n.stl", MeshFormat::kStl, {}, &summary);
  EXPECT_EQ(summary.facet_normals_against_winding, 2u);
  ASSERT_EQ(summary.warnings.size(), 1u);
  EXPECT_THAT(summary.warnings[0], HasSubstr("n.stl: inconsistent normals: 2 of 12 facet normals"));
}

TEST(MeshIo, BinaryStlErrorsAndTrailingBytes) {
  const std::string stl = encode_stl(test_box(), true);  // 84 + 12 * 50 = 684 bytes
  ASSERT_EQ(stl.size(), 684u);
  EXPECT_THAT(
      input_error_message([&] { (void)parse_mesh(stl.substr(0, 650), "t.stl", MeshFormat::kStl); }),
      AllOf(HasSubstr("t.stl: byte offset 634: truncated binary STL"),
            HasSubstr("expected 12 triangles, 684 bytes; the file has 650 bytes, 11 "
                      "complete triangles")));
  MeshSummary summary;
  (void)parse_mesh(stl + "junk", "long.stl", MeshFormat::kStl, {}, &summary);
  ASSERT_EQ(summary.warnings.size(), 1u);
  EXPECT_THAT(summary.warnings[0], HasSubstr("long.stl: byte offset 684: 4 bytes after"));
  // A count of 2^32 - 1 triangles must not allocate: it cannot fit the file.
  std::string huge = stl;
  for (int i = 80; i < 84; ++i) huge[i] = '\xff';
  EXPECT_THAT(input_error_message([&] { (void)parse_mesh(huge, "h.stl", MeshFormat::kStl); }),
              HasSubstr("expected 4294967295 triangles"));
  // A NaN vertex names the triangle.
  std::string nan = stl;
  const float q = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(&nan[84 + 50 * 3 + 12 + 4], &q, 4);
  EXPECT_THAT(input_error_message([&] { (void)parse_mesh(nan, "nan.stl", MeshFormat::kStl); }),
              HasSubstr("nan.stl: byte offset 234: triangle 3 has a non-finite"));
  // Zero triangles: an empty mesh is an error.
  EXPECT_THAT(input_error_message([&] {
                (void)parse_mesh(stl.substr(0, 80) + std::string(4, '\0'), "e.stl",
                                 MeshFormat::kStl);
              }),
              HasSubstr("e.stl: empty mesh"));
}

TEST(MeshIo, AsciiStlErrorsNameTheLine) {
  const std::string good = encode_stl(test_box(), false);
  std::string bad = good;
  bad.replace(bad.find("vertex ") + 7, 1, "x");  // first coordinate of line 4
  EXPECT_THAT(input_error_message([&] { (void)parse_mesh(bad, "a.stl", MeshFormat::kStl); }),
              HasSubstr("a.stl: line 4: 'x"));
  // Cut inside a facet: an error naming where the facet began; after a facet: a warning.
  const std::size_t third_facet =
      good.find("facet", good.find("endfacet", good.find("endfacet") + 8) + 8);
  EXPECT_THAT(input_error_message([&] {
                (void)parse_mesh(good.substr(0, third_facet + 40), "c.stl", MeshFormat::kStl);
              }),
              HasSubstr("the file ends inside the facet that starts on line 16"));
  MeshSummary summary;
  const TriangleMesh two =
      parse_mesh(good.substr(0, third_facet), "w.stl", MeshFormat::kStl, {}, &summary);
  EXPECT_EQ(two.faces.size(), 2u);
  EXPECT_THAT(summary.warnings[0], HasSubstr("w.stl: ASCII STL without 'endsolid'"));
}

TEST(MeshIo, CrlfAsciiFormatsReadLikeLf) {
  const TriangleMesh box = test_box();
  const std::pair<MeshFormat, std::string> texts[] = {
      {MeshFormat::kStl, encode_stl(box, false)},
      {MeshFormat::kPly, encode_ply_mesh(box, false)},
      {MeshFormat::kObj, encode_obj(box)},
      {MeshFormat::kOff, encode_off(box)}};
  for (const auto& [format, text] : texts) {
    std::string crlf;
    for (char c : text) {
      if (c == '\n') crlf += '\r';
      crlf += c;
    }
    expect_same_triangles(box, parse_mesh(crlf, "crlf", format), 0.0, text.substr(0, 5));
  }
}

TEST(MeshIo, PlyVariants) {
  // Big-endian binary, float vertices with extra properties, a quad fan-triangulated, an
  // element after the faces.
  std::string ply =
      "ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty float x\n"
      "property float y\nproperty float z\nproperty uchar red\nelement face 1\n"
      "property list uchar int vertex_index\nelement extra 1\nproperty short s\nend_header\n";
  auto put_be = [&](const void* p, int n) {
    for (int i = n - 1; i >= 0; --i) ply.push_back(static_cast<const char*>(p)[i]);
  };
  const float corners[4][3] = {{0, 0, 0}, {2, 0, 0}, {2, 3, 0}, {0, 3, 0}};
  for (const auto& c : corners) {
    for (float x : c) put_be(&x, 4);
    ply.push_back('\x7f');
  }
  ply.push_back(4);
  for (std::int32_t k : {0, 1, 2, 3}) put_be(&k, 4);
  ply += std::string("\x00\x07", 2);
  MeshSummary summary;
  const TriangleMesh m = parse_mesh(ply, "be.ply", MeshFormat::kPly, {}, &summary);
  EXPECT_EQ(summary.format, "binary big-endian PLY");
  ASSERT_EQ(m.faces.size(), 2u);
  EXPECT_EQ(m.faces[1], (std::array<int, 3>{0, 2, 3}));
  EXPECT_EQ(m.vertices[2], Eigen::Vector3d(2, 3, 0));
  EXPECT_EQ(summary.topology.boundary_edges, 4u);  // one open quad

  // A PLY without faces is a cloud: an error naming it as a mesh.
  EXPECT_THAT(input_error_message([] {
                (void)parse_mesh(
                    "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                    "property float y\nproperty float z\nend_header\n1 2 3\n",
                    "cloud.ply", MeshFormat::kPly);
              }),
              HasSubstr("cloud.ply: PLY has no face element: it is a point cloud"));
  // Index out of range and too many values on a line, with the line number.
  const std::string head =
      "ply\r\nformat ascii 1.0\r\nelement vertex 3\r\nproperty double x\r\nproperty double y\r\n"
      "property double z\r\nelement face 1\r\nproperty list uchar int vertex_indices\r\n"
      "end_header\r\n0 0 0\r\n1 0 0\r\n0 1 0\r\n";
  EXPECT_THAT(input_error_message(
                  [&] { (void)parse_mesh(head + "3 0 1 3\r\n", "i.ply", MeshFormat::kPly); }),
              HasSubstr("i.ply: line 13: face 0: vertex index 3 is out of range (3 vertices)"));
  EXPECT_THAT(input_error_message(
                  [&] { (void)parse_mesh(head + "3 0 1 2 7\r\n", "v.ply", MeshFormat::kPly); }),
              HasSubstr("v.ply: line 13: face 0: the line has more values"));
  EXPECT_EQ(parse_mesh(head + "3 0 1 2\r\n", "ok.ply", MeshFormat::kPly).faces.size(), 1u);
}

TEST(MeshIo, ObjNegativeIndicesQuadsAndIgnoredStatements) {
  const std::string obj =
      "# a unit square as a quad, then a triangle with relative indices\n"
      "mtllib x.mtl\no square\nv 0 0 0\nv 1 0 0\nv 1 1 0 1.0\nv 0 1 0 0.5 0.5 0.5\n"
      "vt 0 0\nvn 0 0 1\ng top\nusemtl red\ns off\n"
      "f 1/1/1 2/1/1 3//1 4\n"
      "v 0 0 1\n"
      "f -5 -4 \\\n -1\n"
      "l 1 2\n";
  MeshSummary summary;
  const TriangleMesh m = parse_mesh(obj, "m.obj", MeshFormat::kObj, {}, &summary);
  ASSERT_EQ(m.vertices.size(), 5u);
  ASSERT_EQ(m.faces.size(), 3u);
  EXPECT_EQ(m.faces[0], (std::array<int, 3>{0, 1, 2}));
  EXPECT_EQ(m.faces[1], (std::array<int, 3>{0, 2, 3}));
  EXPECT_EQ(m.faces[2], (std::array<int, 3>{0, 1, 4}));
  EXPECT_THAT(input_error_message([] {
                (void)parse_mesh("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n", "z.obj", MeshFormat::kObj);
              }),
              HasSubstr("z.obj: line 4: face vertex index 0"));
  EXPECT_THAT(input_error_message(
                  [] { (void)parse_mesh("v 0 0 0\nf -1 -2 -3\n", "n.obj", MeshFormat::kObj); }),
              HasSubstr("n.obj: line 2: face vertex -2 reaches before the first vertex"));
  EXPECT_THAT(input_error_message([] {
                (void)parse_mesh("f 1 2 3\nv 0 0 0\nv 1 0 0\n", "f.obj", MeshFormat::kObj);
              }),
              HasSubstr("f.obj: line 1: face vertex 3 is out of range (the file defines 2"));
  EXPECT_THAT(input_error_message([] { (void)parse_mesh("v 0 0\n", "v.obj", MeshFormat::kObj); }),
              HasSubstr("v.obj: line 1: 'v' needs x y z"));
  EXPECT_THAT(
      input_error_message([] { (void)parse_mesh("v 0 0 nan\n", "nan.obj", MeshFormat::kObj); }),
      HasSubstr("nan.obj: line 1: non-finite"));
  EXPECT_THAT(input_error_message(
                  [] { (void)parse_mesh("# nothing\nv 0 0 0\n", "e.obj", MeshFormat::kObj); }),
              HasSubstr("e.obj: empty mesh"));
}

TEST(MeshIo, OffVariantsAndErrors) {
  const std::string coff =
      "COFF 4 2 0  # counts on the header line\n0 0 0 255 0 0 255\n1 0 0 255 0 0 255\n"
      "# comment\n\n1 1 0 0 0 0 0\n0 1 0 0 0 0 0\n3 0 1 2 1 0 0\n4 0 1 2 3\n";
  const TriangleMesh m = parse_mesh(coff, "c.off", MeshFormat::kOff);
  EXPECT_EQ(m.vertices.size(), 4u);
  EXPECT_EQ(m.faces.size(), 3u);  // a triangle and a fanned quad
  EXPECT_THAT(input_error_message([] {
                (void)parse_mesh("OFF\n3 1 0\n0 0 0\n1 0 0\n", "t.off", MeshFormat::kOff);
              }),
              HasSubstr("t.off: line 4: the file ends after 2 of 3 vertices (truncated?)"));
  EXPECT_THAT(input_error_message([] {
                (void)parse_mesh("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n", "i.off",
                                 MeshFormat::kOff);
              }),
              HasSubstr("i.off: line 6: vertex index '5' is out of range"));
  EXPECT_THAT(
      input_error_message([] { (void)parse_mesh("OFF BINARY\n", "b.off", MeshFormat::kOff); }),
      HasSubstr("binary OFF is not supported"));
  EXPECT_THAT(input_error_message([] { (void)parse_mesh("ply\n", "p.off", MeshFormat::kOff); }),
              HasSubstr("p.off: line 1: not an OFF file"));
}

TEST(MeshIo, UnitsAreConvertedAndImplausibleExtentsWarned) {
  const TriangleMesh box = make_box_mesh({0, 0, 0}, {0.1, 0.05, 0.02});  // a 100 mm part in m
  const std::string obj = encode_obj(box);
  MeshSummary summary;
  const TriangleMesh in_mm = parse_mesh(obj, "m.obj", MeshFormat::kObj, {}, &summary);
  EXPECT_EQ(in_mm.vertices[7], box.vertices[7]);
  ASSERT_EQ(summary.warnings.size(), 1u);
  EXPECT_THAT(summary.warnings[0],
              HasSubstr("m.obj: extent 0.1 mm is implausibly small for a scanned part: is the "
                        "file in metres or inches?"));
  MeshReadOptions metres;
  metres.units.unit = LengthUnit::kMetre;
  const TriangleMesh converted = parse_mesh(obj, "m.obj", MeshFormat::kObj, metres, &summary);
  EXPECT_NEAR((converted.vertices[7] - Eigen::Vector3d(100, 50, 20)).norm(), 0.0, 1e-12);
  EXPECT_TRUE(summary.warnings.empty());
  EXPECT_EQ(to_json(summary)["units"], "m");
  EXPECT_NEAR(summary.extent_mm.x(), 100.0, 1e-12);
  MeshReadOptions inch;
  inch.units.unit = LengthUnit::kInch;
  EXPECT_NEAR(
      parse_mesh(encode_off(make_box_mesh({0, 0, 0}, {2, 1, 1})), "i.off", MeshFormat::kOff, inch)
          .vertices[7]
          .x(),
      50.8, 1e-12);
  MeshReadOptions micrometres;
  micrometres.units.unit = LengthUnit::kMicrometre;
  EXPECT_NEAR(parse_mesh(encode_off(make_box_mesh({0, 0, 0}, {2000, 1, 1})), "u.off",
                         MeshFormat::kOff, micrometres)
                  .vertices[7]
                  .x(),
              2.0, 1e-12);
  MeshReadOptions bad;
  bad.units.plausible_min_extent_mm = 0.0;
  EXPECT_THAT(input_error_message([&] { (void)parse_mesh(obj, "m.obj", MeshFormat::kObj, bad); }),
              HasSubstr("mesh read options: plausible_min_extent_mm"));
}

TEST(MeshIo, DispatchByExtensionAndMissingFiles) {
  EXPECT_EQ(mesh_format_from_path("/a/b/PART.STL"), MeshFormat::kStl);
  EXPECT_EQ(mesh_format_from_path("x.Obj"), MeshFormat::kObj);
  EXPECT_EQ(mesh_format_from_path("x.off"), MeshFormat::kOff);
  EXPECT_EQ(mesh_format_from_path("x.ply"), MeshFormat::kPly);
  EXPECT_THAT(
      input_error_message([] { (void)mesh_format_from_path("model.dae"); }),
      HasSubstr("model.dae: unknown mesh format '.dae' (expected .stl, .ply, .obj or .off)"));
  EXPECT_THROW((void)read_mesh("/nonexistent/x.stl"), IoError);
}

// Every prefix of every binary encoding is an InputError (never a crash, never a mesh); every
// prefix of a text encoding is an InputError or a mesh (a cut between records can be valid).
TEST(MeshIo, EveryTruncationIsAnErrorOrAMeshNeverACrash) {
  const TriangleMesh box = test_box();
  struct Case {
    std::string name;
    MeshFormat format;
    std::string bytes;
    bool binary;
  };
  const Case cases[] = {{"b.stl", MeshFormat::kStl, encode_stl(box, true), true},
                        {"b.ply", MeshFormat::kPly, encode_ply_mesh(box, true), true},
                        {"a.stl", MeshFormat::kStl, encode_stl(box, false), false},
                        {"a.ply", MeshFormat::kPly, encode_ply_mesh(box, false), false},
                        {"m.obj", MeshFormat::kObj, encode_obj(box), false},
                        {"m.off", MeshFormat::kOff, encode_off(box), false}};
  for (const Case& c : cases) {
    int errors = 0;
    for (std::size_t n = 0; n < c.bytes.size(); ++n) {
      try {
        const TriangleMesh m = parse_mesh(c.bytes.substr(0, n), c.name, c.format);
        EXPECT_FALSE(c.binary) << c.name << " cut at " << n << " read as a mesh";
        EXPECT_LE(m.faces.size(), box.faces.size());
      } catch (const InputError& e) {
        ++errors;
        EXPECT_THAT(e.what(), HasSubstr(c.name + ": ")) << "cut at " << n;
      }
    }
    EXPECT_GT(errors, 0) << c.name;
  }
  // Corrupt counts in the headers must not allocate what the file cannot hold.
  std::string ply = encode_ply_mesh(box, true);
  ply.replace(ply.find("element face 12"), 15, "element face 99999999999");
  EXPECT_THAT(input_error_message([&] { (void)parse_mesh(ply, "c.ply", MeshFormat::kPly); }),
              HasSubstr("element face declares 99999999999 records but the file is too short"));
  EXPECT_THAT(input_error_message(
                  [] { (void)parse_mesh("OFF\n999999999999 1 0\n", "c.off", MeshFormat::kOff); }),
              HasSubstr("c.off: line 2: the file ends after 0 of 999999999999 vertices"));
}

}  // namespace
}  // namespace tracemet
