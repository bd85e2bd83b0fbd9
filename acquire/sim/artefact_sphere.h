// Sphere artefacts (artefact.h): "sphere", a ball of radius_mm centred at (0, 0, centre_z_mm),
// optionally standing on a square base plate whose top is z = 0; "ball_bar", two balls.
#pragma once

#include "acquire/sim/artefact.h"

namespace tracemet::sim {

class SphereArtefact final : public Artefact {
 public:
  explicit SphereArtefact(const SphereParams& params);  // InputError for invalid parameters

  [[nodiscard]] std::optional<SurfaceHit> intersect(const Ray& ray_in_artefact) const override;
  [[nodiscard]] Aabb bounds() const override;
  [[nodiscard]] ScanExtent scan_extent() const override;  // the sphere's diameter along x
  // {"centre_mm": [0, 0, centre_z], "radius_mm", "plate_half_size_mm", "plate_thickness_mm"}
  [[nodiscard]] Json truth_json() const override;

 private:
  SphereParams params_;
};

class BallBarArtefact final : public Artefact {
 public:
  explicit BallBarArtefact(const BallBarParams& params);  // InputError for invalid parameters

  [[nodiscard]] std::optional<SurfaceHit> intersect(const Ray& ray_in_artefact) const override;
  [[nodiscard]] Aabb bounds() const override;
  [[nodiscard]] ScanExtent scan_extent() const override;  // both balls along x
  // {"centre_a_mm", "centre_b_mm", "radius_mm", "centre_distance_mm"}
  [[nodiscard]] Json truth_json() const override;

 private:
  BallBarParams params_;
};

}  // namespace tracemet::sim
