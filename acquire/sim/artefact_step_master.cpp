#include "acquire/sim/artefact_step_master.h"

#include <algorithm>

#include "acquire/sim/box_intersect.h"

namespace tracemet::sim {

StepMaster::StepMaster(const StepMasterParams& params) : params_(params) {
  ArtefactConfig check;
  check.type = ArtefactType::kStepMaster;
  check.step_master = params;
  check.validate("step_master");
  double x = 0.0, h = 0.0;
  for (std::size_t i = 0; i < params.level_lengths_mm.size(); ++i) {
    if (i > 0) h += params.jumps_mm[i - 1];
    levels_.push_back({x, x + params.level_lengths_mm[i], h});
    x += params.level_lengths_mm[i];
  }
  half_width_ = 0.5 * params.width_mm;
}

std::optional<SurfaceHit> StepMaster::intersect(const Ray& ray) const {
  // The block is the union of one box per level; a ray from outside first meets the union
  // where it enters the box with the smallest entry parameter.
  std::optional<BoxEntry> best;
  int best_level = -1;
  for (std::size_t i = 0; i < levels_.size(); ++i) {
    const Level& l = levels_[i];
    const auto e = box_entry(ray, {l.x_min_mm, -half_width_, -params_.depth_mm},
                             {l.x_max_mm, half_width_, l.height_mm});
    if (e && (!best || e->t < best->t)) {
      best = e;
      best_level = static_cast<int>(i);
    }
  }
  if (!best) return std::nullopt;
  SurfaceHit hit;
  hit.t = best->t;
  hit.point = ray.at(best->t);
  hit.normal = best->normal();
  hit.surface_id = 6 * best_level + best->face;
  return hit;
}

Aabb StepMaster::bounds() const {
  double top = 0.0;
  for (const Level& l : levels_) top = std::max(top, l.height_mm);
  return {{levels_.front().x_min_mm, -half_width_, -params_.depth_mm},
          {levels_.back().x_max_mm, half_width_, top}};
}

ScanExtent StepMaster::scan_extent() const {
  return {{levels_.front().x_min_mm, 0.0, levels_.front().height_mm},
          {levels_.back().x_max_mm, 0.0, levels_.back().height_mm}};
}

Json StepMaster::truth_json() const {
  Json levels = Json::array();
  for (std::size_t i = 0; i < levels_.size(); ++i) {
    levels.push_back({{"index", static_cast<int>(i)},
                      {"x_min_mm", levels_[i].x_min_mm},
                      {"x_max_mm", levels_[i].x_max_mm},
                      {"height_mm", levels_[i].height_mm}});
  }
  return {{"levels", levels},
          {"jumps_mm", params_.jumps_mm},
          {"width_mm", params_.width_mm},
          {"depth_mm", params_.depth_mm}};
}

}  // namespace tracemet::sim
