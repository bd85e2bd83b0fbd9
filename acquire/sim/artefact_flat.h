// Optical flat (artefact.h "flat"): a disc whose top is the paraboloid
//   z = bow_mm * (1 - r² / radius_mm²),  r² = x² + y²,
// i.e. a gentle bow of bow_mm at the centre relative to the rim (0 = ideal plane z = 0).
#pragma once

#include "acquire/sim/artefact.h"

namespace tracemet::sim {

class OpticalFlat final : public Artefact {
 public:
  explicit OpticalFlat(const FlatParams& params);  // InputError for invalid parameters

  [[nodiscard]] std::optional<SurfaceHit> intersect(const Ray& ray_in_artefact) const override;
  [[nodiscard]] Aabb bounds() const override;
  [[nodiscard]] ScanExtent scan_extent() const override;  // the diameter along x
  // {"form": "z = bow_mm * (1 - (x^2 + y^2) / radius_mm^2)", "radius_mm", "bow_mm",
  //  "thickness_mm", "peak_to_valley_mm"}
  [[nodiscard]] Json truth_json() const override;

  // Height of the top surface at (x, y) (valid for r <= radius).
  [[nodiscard]] double top_z(double x, double y) const;

 private:
  FlatParams params_;
  double curvature_ = 0.0;  // bow / R², 1/mm
};

}  // namespace tracemet::sim
