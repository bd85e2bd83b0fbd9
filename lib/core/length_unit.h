// Length units of input files and the plausibility checks that catch a wrong declaration.
//
// tracemet works in millimetres (docs/conventions.md). A mesh or cloud file carries no unit, so
// the reader is told one (mm by default) and converts to mm. A wrong declaration is the most
// common silent error of CAD comparison (a cloud in metres against a mesh in mm gives
// deviations of the whole part), hence the two warnings below: an extent implausible for a
// laser-triangulation scanner, and two data sets whose extents differ by a unit factor.
#pragma once

#include <optional>
#include <string>

namespace tracemet {

enum class LengthUnit { kMillimetre, kMetre, kMicrometre, kInch };

// Millimetres per unit: 1, 1000, 0.001, 25.4 (exact, by definition of the inch).
[[nodiscard]] double mm_per_unit(LengthUnit unit);
// "mm", "m", "um", "inch".
[[nodiscard]] std::string unit_name(LengthUnit unit);
// Accepts "mm", "m", "um" (also "µm", "micron"), "inch" (also "in"), case-insensitive.
// InputError "<context>: unknown length unit '<text>' (mm, m, um or inch)" otherwise.
[[nodiscard]] LengthUnit parse_length_unit(const std::string& text, const std::string& context);

// A warning when the largest bounding-box side `extent_mm` (after conversion from the
// `declared` unit) of data read from `what` (a file name) lies outside [min_extent_mm,
// max_extent_mm]. For data declared in mm it names the units that would make it plausible,
// e.g. "bun.ply: extent 0.155 mm is implausibly small for a scanned part: is the file in metres
// or inches? (it was read as mm; declare its units)". nullopt when plausible or when extent_mm
// is not positive and finite.
[[nodiscard]] std::optional<std::string> extent_plausibility_warning(double extent_mm,
                                                                     const std::string& what,
                                                                     LengthUnit declared,
                                                                     double min_extent_mm,
                                                                     double max_extent_mm);

// The unit a file's coordinates are declared in and the extent that is plausible for a scanned
// part: the unit part of the mesh and cloud readers' options (io/mesh_io.h, io/cloud_io.h).
struct DeclaredUnits {
  LengthUnit unit = LengthUnit::kMillimetre;  // of the file's coordinates; converted to mm
  // A largest bounding-box side outside [min, max] mm (after conversion) is warned about as a
  // probable unit mistake. > 0, min < max.
  double plausible_min_extent_mm = 1.0;
  double plausible_max_extent_mm = 10000.0;
  // InputError "<context>: plausible_min_extent_mm ..." when the range is invalid.
  void validate(const std::string& context) const;
  // extent_plausibility_warning with this declaration.
  [[nodiscard]] std::optional<std::string> extent_warning(double extent_mm,
                                                          const std::string& what) const;
};

// A warning when a cloud and the mesh it is compared with (largest bounding-box sides, both
// already in mm) differ by about a unit factor: mesh/cloud or cloud/mesh within [0.7 k, 2 k] for
// k = 1000 (metres or micrometres read as mm) or k = 25.4 (inches). The window is wider above k
// because a partial scan is smaller than the part. E.g. "cloud extent 0.16 looks like metres
// against a mesh in mm (cloud 0.16 mm, mesh 160 mm, ratio 1000)". nullopt otherwise, or when an
// extent is not positive and finite.
[[nodiscard]] std::optional<std::string> scale_mismatch_warning(double cloud_extent_mm,
                                                                double mesh_extent_mm);

}  // namespace tracemet
