// Analytic step master (artefact.h "step_master"): a staircase of boxes whose top faces are
// the levels. Ground truth: level x-ranges and heights, and the jump heights between levels.
#pragma once

#include <vector>

#include "acquire/sim/artefact.h"

namespace tracemet::sim {

class StepMaster final : public Artefact {
 public:
  struct Level {
    double x_min_mm = 0.0;
    double x_max_mm = 0.0;
    double height_mm = 0.0;  // z of the top face
  };

  // InputError for invalid parameters (see StepMasterParams).
  explicit StepMaster(const StepMasterParams& params);

  [[nodiscard]] std::optional<SurfaceHit> intersect(const Ray& ray_in_artefact) const override;
  [[nodiscard]] Aabb bounds() const override;
  // From the start of level 0 to the end of the last level; the
  // shipped configs keep the scan inside by a negative auto margin (the outer levels are the
  // margins).
  [[nodiscard]] ScanExtent scan_extent() const override;
  // {"levels": [{"index", "x_min_mm", "x_max_mm", "height_mm"}...], "jumps_mm": [...],
  //  "width_mm", "depth_mm"}
  [[nodiscard]] Json truth_json() const override;

  [[nodiscard]] const std::vector<Level>& levels() const { return levels_; }
  [[nodiscard]] const StepMasterParams& params() const { return params_; }

 private:
  StepMasterParams params_;
  std::vector<Level> levels_;
  double half_width_ = 0.0;
};

}  // namespace tracemet::sim
