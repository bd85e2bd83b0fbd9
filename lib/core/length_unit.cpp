#include "core/length_unit.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>

#include "core/error.h"

namespace tracemet {
namespace {

std::string format_length(double mm) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", mm);
  return buf;
}

bool usable(double extent_mm) { return std::isfinite(extent_mm) && extent_mm > 0.0; }

// Whether `ratio` is about `factor`: [0.7, 2] x factor (partial scans make ratios larger).
bool near_factor(double ratio, double factor) {
  return ratio >= 0.7 * factor && ratio <= 2.0 * factor;
}

}  // namespace

double mm_per_unit(LengthUnit unit) {
  switch (unit) {
    case LengthUnit::kMillimetre:
      return 1.0;
    case LengthUnit::kMetre:
      return 1000.0;
    case LengthUnit::kMicrometre:
      return 0.001;
    case LengthUnit::kInch:
      return 25.4;
  }
  return 1.0;
}

std::string unit_name(LengthUnit unit) {
  switch (unit) {
    case LengthUnit::kMillimetre:
      return "mm";
    case LengthUnit::kMetre:
      return "m";
    case LengthUnit::kMicrometre:
      return "um";
    case LengthUnit::kInch:
      return "inch";
  }
  return "mm";
}

LengthUnit parse_length_unit(const std::string& text, const std::string& context) {
  std::string t = text;
  std::transform(t.begin(), t.end(), t.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (t == "mm") return LengthUnit::kMillimetre;
  if (t == "m") return LengthUnit::kMetre;
  if (t == "um" || t == "\xc2\xb5m" || t == "micron") return LengthUnit::kMicrometre;
  if (t == "inch" || t == "in") return LengthUnit::kInch;
  throw InputError(context + ": unknown length unit '" + text + "' (mm, m, um or inch)");
}

std::optional<std::string> extent_plausibility_warning(double extent_mm, const std::string& what,
                                                       LengthUnit declared, double min_extent_mm,
                                                       double max_extent_mm) {
  if (!usable(extent_mm)) return std::nullopt;
  const bool small = extent_mm < min_extent_mm;
  if (!small && extent_mm <= max_extent_mm) return std::nullopt;
  std::string w = what + ": extent " + format_length(extent_mm) + " mm is implausibly " +
                  (small ? "small" : "large") + " for a scanned part: ";
  if (declared != LengthUnit::kMillimetre)
    return w + "check the declared unit (" + unit_name(declared) + ")";
  // Name each unit that would bring the extent into range.
  const char* guess = !small                              ? "micrometres"
                      : extent_mm * 25.4 >= min_extent_mm ? "metres or inches"
                                                          : "metres";
  return w + "is the file in " + guess + "? (it was read as mm; declare its units)";
}

void DeclaredUnits::validate(const std::string& context) const {
  require(plausible_min_extent_mm > 0.0 && plausible_min_extent_mm < plausible_max_extent_mm,
          context, "plausible_min_extent_mm must be > 0 and below plausible_max_extent_mm");
}

std::optional<std::string> DeclaredUnits::extent_warning(double extent_mm,
                                                         const std::string& what) const {
  return extent_plausibility_warning(extent_mm, what, unit, plausible_min_extent_mm,
                                     plausible_max_extent_mm);
}

std::optional<std::string> scale_mismatch_warning(double cloud_extent_mm, double mesh_extent_mm) {
  if (!usable(cloud_extent_mm) || !usable(mesh_extent_mm)) return std::nullopt;
  const double mesh_over_cloud = mesh_extent_mm / cloud_extent_mm;
  const std::string figures = " (cloud " + format_length(cloud_extent_mm) + " mm, mesh " +
                              format_length(mesh_extent_mm) + " mm, ratio " +
                              format_length(std::max(mesh_over_cloud, 1.0 / mesh_over_cloud)) +
                              "); declare the units of both files";
  const std::string cloud = "cloud extent " + format_length(cloud_extent_mm);
  if (near_factor(mesh_over_cloud, 1000.0))
    return cloud + " looks like metres against a mesh in mm" + figures;
  if (near_factor(mesh_over_cloud, 25.4))
    return cloud + " looks like inches against a mesh in mm" + figures;
  if (near_factor(1.0 / mesh_over_cloud, 1000.0))
    return cloud +
           " is ~1000 times the mesh's: the cloud looks like micrometres or the mesh like "
           "metres" +
           figures;
  if (near_factor(1.0 / mesh_over_cloud, 25.4))
    return cloud + " is ~25 times the mesh's: the mesh looks like inches against a cloud in mm" +
           figures;
  return std::nullopt;
}

}  // namespace tracemet
