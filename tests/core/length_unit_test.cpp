// core/length_unit.h: unit factors and names, and the two plausibility warnings.
#include "core/length_unit.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/error.h"

namespace tracemet {
namespace {

using ::testing::HasSubstr;

TEST(LengthUnit, FactorsNamesAndParsing) {
  EXPECT_EQ(mm_per_unit(LengthUnit::kMillimetre), 1.0);
  EXPECT_EQ(mm_per_unit(LengthUnit::kMetre), 1000.0);
  EXPECT_EQ(mm_per_unit(LengthUnit::kMicrometre), 0.001);
  EXPECT_EQ(mm_per_unit(LengthUnit::kInch), 25.4);  // exact by definition
  for (LengthUnit u :
       {LengthUnit::kMillimetre, LengthUnit::kMetre, LengthUnit::kMicrometre, LengthUnit::kInch})
    EXPECT_EQ(parse_length_unit(unit_name(u), "t"), u);
  EXPECT_EQ(parse_length_unit("M", "t"), LengthUnit::kMetre);
  EXPECT_EQ(parse_length_unit("\xc2\xb5m", "t"), LengthUnit::kMicrometre);
  EXPECT_EQ(parse_length_unit("in", "t"), LengthUnit::kInch);
  try {
    (void)parse_length_unit("cm", "--units");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("--units: unknown length unit 'cm' (mm, m, um or inch)"));
  }
}

TEST(LengthUnit, ExtentPlausibility) {
  EXPECT_FALSE(extent_plausibility_warning(150.0, "f", LengthUnit::kMillimetre, 1.0, 1e4));
  EXPECT_FALSE(extent_plausibility_warning(0.0, "f", LengthUnit::kMillimetre, 1.0, 1e4));
  EXPECT_THAT(*extent_plausibility_warning(0.155, "bun.ply", LengthUnit::kMillimetre, 1.0, 1e4),
              HasSubstr("bun.ply: extent 0.155 mm is implausibly small for a scanned part: is "
                        "the file in metres or inches?"));
  EXPECT_THAT(*extent_plausibility_warning(0.01, "f", LengthUnit::kMillimetre, 1.0, 1e4),
              HasSubstr("is the file in metres?"));
  EXPECT_THAT(*extent_plausibility_warning(2e5, "f", LengthUnit::kMillimetre, 1.0, 1e4),
              HasSubstr("implausibly large for a scanned part: is the file in micrometres?"));
  EXPECT_THAT(*extent_plausibility_warning(2e5, "f", LengthUnit::kMetre, 1.0, 1e4),
              HasSubstr("check the declared unit (m)"));
}

TEST(LengthUnit, ScaleMismatchBetweenCloudAndMesh) {
  EXPECT_THAT(*scale_mismatch_warning(0.16, 160.0),
              HasSubstr("cloud extent 0.16 looks like metres against a mesh in mm"));
  // A partial scan of the part in metres: a larger ratio, still caught.
  EXPECT_TRUE(scale_mismatch_warning(0.08, 160.0));
  EXPECT_THAT(*scale_mismatch_warning(4.0, 101.6), HasSubstr("looks like inches"));
  EXPECT_THAT(*scale_mismatch_warning(160000.0, 160.0), HasSubstr("~1000 times the mesh's"));
  EXPECT_THAT(*scale_mismatch_warning(160.0, 160.0 / 25.4),
              HasSubstr("the mesh looks like inches"));
  // Same units, a partial scan or a scan of a feature: no warning.
  EXPECT_FALSE(scale_mismatch_warning(150.0, 160.0));
  EXPECT_FALSE(scale_mismatch_warning(40.0, 160.0));
  EXPECT_FALSE(scale_mismatch_warning(1.0, 160.0));
  EXPECT_FALSE(scale_mismatch_warning(0.0, 160.0));
}

}  // namespace
}  // namespace tracemet
