#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "core/error.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "core/random.h"
#include "core/sha256.h"
#include "test_util.h"

namespace tracemet {
namespace {

using ::testing::HasSubstr;

// Golden digests: FIPS 180-2, Appendix B (examples B.1, B.2, B.3).
TEST(Sha256, FipsExampleVectors) {
  EXPECT_EQ(sha256_hex("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(sha256_hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

TEST(Sha256, IncrementalEqualsOneShot) {
  std::string data;
  for (int i = 0; i < 1000; ++i) data.push_back(static_cast<char>(i * 7));
  Sha256 h;
  for (std::size_t i = 0; i < data.size(); i += 37) h.update(data.substr(i, 37));
  EXPECT_EQ(h.hex_digest(), sha256_hex(data));
}

TEST(JsonReader, ParseErrorNamesLineAndColumn) {
  try {
    (void)parse_json("{\n  \"a\": 1,\n  \"b\": ]\n}", "cfg.json");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("cfg.json:3:"));
  }
}

TEST(JsonReader, UnknownFieldIsNamed) {
  const Json j = parse_json(R"({"pitch_mm": 0.01, "pich_mm": 0.02})", "x");
  JsonObjectReader r(j, "config.json: stage");
  EXPECT_DOUBLE_EQ(r.number("pitch_mm"), 0.01);
  try {
    r.finish();
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("config.json: stage: unknown field(s) 'pich_mm'"));
  }
}

TEST(JsonReader, TypeAndUnitVectorErrors) {
  const Json j = parse_json(R"({"n": [0, 0, 2], "s": "x", "k": 1.5})", "x");
  JsonObjectReader r(j, "f.json");
  EXPECT_THROW((void)r.number("s"), InputError);
  EXPECT_THROW((void)r.integer("k"), InputError);
  try {
    (void)r.unit_vector3("n");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("f.json: n: must be a unit vector"));
  }
  try {
    (void)r.number("missing");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("f.json: missing: required field is missing"));
  }
}

TEST(Rng, SameSeedSameSequenceAndNormalMoments) {
  Rng a(42), b(42), c(43);
  bool differs = false;
  for (int i = 0; i < 100; ++i) {
    const double x = a.normal();
    EXPECT_EQ(x, b.normal());
    differs |= (x != c.normal());
  }
  EXPECT_TRUE(differs);
  // Moments of 200k deviates: standard errors are 1/sqrt(n) = 0.0022 (mean) and
  // sqrt(2/n) = 0.0032 (variance); 5 standard errors as tolerance.
  Rng r(test::seed_from_test_name());
  const int n = 200000;
  double sum = 0, sum_sq = 0;
  for (int i = 0; i < n; ++i) {
    const double x = r.normal();
    sum += x;
    sum_sq += x * x;
  }
  const double mean = sum / n, var = sum_sq / n - mean * mean;
  EXPECT_NEAR(mean, 0.0, 5 * 0.0022);
  EXPECT_NEAR(var, 1.0, 5 * 0.0032);
}

TEST(FileUtil, StagedDirectoryLeavesNothingOnFailure) {
  const auto dir = test::scratch_dir();
  const auto target = dir / "out";
  {
    StagedDirectory staged(target);
    write_file_atomic((staged.path() / "a.txt").string(), "partial");
    // No commit: simulates an exception escaping.
  }
  EXPECT_FALSE(std::filesystem::exists(target));
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    ADD_FAILURE() << "left behind: " << entry.path();
  {
    StagedDirectory staged(target);
    write_file_atomic((staged.path() / "a.txt").string(), "done");
    staged.commit();
  }
  EXPECT_EQ(read_file((target / "a.txt").string()), "done");
  EXPECT_THROW(StagedDirectory again(target), IoError);  // never overwrites
}

TEST(FileUtil, MissingFileIsIoError) {
  try {
    (void)read_file("/nonexistent/file.json");
    FAIL();
  } catch (const IoError& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/file.json"));
    EXPECT_EQ(e.exit_code(), ExitCode::kIo);
  }
}

}  // namespace
}  // namespace tracemet
