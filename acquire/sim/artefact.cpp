#include "acquire/sim/artefact.h"

#include <cmath>

#include "acquire/sim/artefact_flat.h"
#include "acquire/sim/artefact_mesh.h"
#include "acquire/sim/artefact_sphere.h"
#include "acquire/sim/artefact_step_master.h"
#include "core/error.h"

namespace tracemet::sim {
namespace {

std::string field(const std::string& where, const std::string& key) { return where + "." + key; }

}  // namespace

std::string to_string(ArtefactType type) {
  switch (type) {
    case ArtefactType::kStepMaster:
      return "step_master";
    case ArtefactType::kFlat:
      return "flat";
    case ArtefactType::kSphere:
      return "sphere";
    case ArtefactType::kBallBar:
      return "ball_bar";
    case ArtefactType::kMesh:
      return "mesh";
  }
  return "unknown";
}

void ArtefactConfig::validate(const std::string& where) const {
  auto pos = [&](double v, const std::string& key) {
    require(std::isfinite(v) && v > 0.0, field(where, key), "must be a positive number of mm");
  };
  switch (type) {
    case ArtefactType::kStepMaster: {
      const auto& p = step_master;
      require(!p.jumps_mm.empty(), field(where, "jumps_mm"), "needs at least one step");
      require(p.level_lengths_mm.size() == p.jumps_mm.size() + 1, field(where, "level_lengths_mm"),
              "needs one entry per level (" + std::to_string(p.jumps_mm.size() + 1) + " for " +
                  std::to_string(p.jumps_mm.size()) + " jumps), got " +
                  std::to_string(p.level_lengths_mm.size()));
      double h = 0.0, lowest = 0.0;
      for (std::size_t i = 0; i < p.jumps_mm.size(); ++i) {
        require(std::isfinite(p.jumps_mm[i]) && p.jumps_mm[i] != 0.0,
                field(where, "jumps_mm") + "[" + std::to_string(i) + "]",
                "must be a finite non-zero height in mm");
        h += p.jumps_mm[i];
        lowest = std::min(lowest, h);
      }
      for (std::size_t i = 0; i < p.level_lengths_mm.size(); ++i)
        pos(p.level_lengths_mm[i], "level_lengths_mm[" + std::to_string(i) + "]");
      pos(p.width_mm, "width_mm");
      pos(p.depth_mm, "depth_mm");
      require(-p.depth_mm < lowest, field(where, "depth_mm"),
              "the block bottom must lie below the lowest level");
      break;
    }
    case ArtefactType::kFlat:
      pos(flat.radius_mm, "radius_mm");
      pos(flat.thickness_mm, "thickness_mm");
      require(std::isfinite(flat.bow_mm) && std::abs(flat.bow_mm) < flat.radius_mm,
              field(where, "bow_mm"), "must be finite and smaller than the radius");
      require(flat.thickness_mm > -std::min(0.0, flat.bow_mm), field(where, "thickness_mm"),
              "must exceed the depth of a concave bow");
      break;
    case ArtefactType::kSphere:
      pos(sphere.radius_mm, "radius_mm");
      require(std::isfinite(sphere.centre_z_mm), field(where, "centre_z_mm"), "must be finite");
      require(std::isfinite(sphere.plate_half_size_mm) && sphere.plate_half_size_mm >= 0.0,
              field(where, "plate_half_size_mm"), "must be >= 0 (0 = no plate)");
      if (sphere.plate_half_size_mm > 0.0) pos(sphere.plate_thickness_mm, "plate_thickness_mm");
      break;
    case ArtefactType::kBallBar:
      pos(ball_bar.radius_mm, "radius_mm");
      require(ball_bar.centre_a_mm.allFinite(), field(where, "centre_a_mm"), "must be finite");
      require(ball_bar.centre_b_mm.allFinite(), field(where, "centre_b_mm"), "must be finite");
      require(ball_bar.centre_distance_mm() > 2.0 * ball_bar.radius_mm, field(where, "centre_b_mm"),
              "the balls overlap: the centre distance must exceed the diameter");
      break;
    case ArtefactType::kMesh:
      require(!mesh.path.empty(), field(where, "path"), "must name an STL or PLY file");
      require(std::isfinite(mesh.scale) && mesh.scale > 0.0, field(where, "scale"),
              "must be a positive factor (file units to mm)");
      break;
  }
}

Json to_json(const ArtefactConfig& c) {
  Json j = {{"type", to_string(c.type)}, {"id", c.id}};
  switch (c.type) {
    case ArtefactType::kStepMaster:
      j["jumps_mm"] = c.step_master.jumps_mm;
      j["level_lengths_mm"] = c.step_master.level_lengths_mm;
      j["width_mm"] = c.step_master.width_mm;
      j["depth_mm"] = c.step_master.depth_mm;
      break;
    case ArtefactType::kFlat:
      j["radius_mm"] = c.flat.radius_mm;
      j["bow_mm"] = c.flat.bow_mm;
      j["thickness_mm"] = c.flat.thickness_mm;
      break;
    case ArtefactType::kSphere:
      j["radius_mm"] = c.sphere.radius_mm;
      j["centre_z_mm"] = c.sphere.centre_z_mm;
      j["plate_half_size_mm"] = c.sphere.plate_half_size_mm;
      j["plate_thickness_mm"] = c.sphere.plate_thickness_mm;
      break;
    case ArtefactType::kBallBar:
      j["radius_mm"] = c.ball_bar.radius_mm;
      j["centre_a_mm"] = to_json(c.ball_bar.centre_a_mm);
      j["centre_b_mm"] = to_json(c.ball_bar.centre_b_mm);
      break;
    case ArtefactType::kMesh:
      j["path"] = c.mesh.path;
      j["scale"] = c.mesh.scale;
      break;
  }
  return j;
}

ArtefactConfig artefact_config_from_json(const Json& json, const std::string& where) {
  JsonObjectReader r(json, where);
  ArtefactConfig c;
  const std::string type = r.string("type");
  if (type == "step_master") {
    c.type = ArtefactType::kStepMaster;
  } else if (type == "flat") {
    c.type = ArtefactType::kFlat;
  } else if (type == "sphere") {
    c.type = ArtefactType::kSphere;
  } else if (type == "ball_bar") {
    c.type = ArtefactType::kBallBar;
  } else if (type == "mesh") {
    c.type = ArtefactType::kMesh;
  } else {
    throw InputError(r.where("type") + ": unknown artefact type '" + type +
                     "' (known: step_master, flat, sphere, ball_bar, mesh)");
  }
  c.id = r.string("id");
  switch (c.type) {
    case ArtefactType::kStepMaster:
      c.step_master.jumps_mm = r.numbers("jumps_mm");
      c.step_master.level_lengths_mm = r.numbers("level_lengths_mm");
      c.step_master.width_mm = r.number("width_mm");
      c.step_master.depth_mm = r.number("depth_mm");
      break;
    case ArtefactType::kFlat:
      c.flat.radius_mm = r.number("radius_mm");
      c.flat.bow_mm = r.number("bow_mm");
      c.flat.thickness_mm = r.number("thickness_mm");
      break;
    case ArtefactType::kSphere:
      c.sphere.radius_mm = r.number("radius_mm");
      c.sphere.centre_z_mm = r.number("centre_z_mm");
      c.sphere.plate_half_size_mm = r.number("plate_half_size_mm");
      c.sphere.plate_thickness_mm = r.number("plate_thickness_mm");
      break;
    case ArtefactType::kBallBar:
      c.ball_bar.radius_mm = r.number("radius_mm");
      c.ball_bar.centre_a_mm = r.vector3("centre_a_mm");
      c.ball_bar.centre_b_mm = r.vector3("centre_b_mm");
      break;
    case ArtefactType::kMesh:
      c.mesh.path = r.string("path");
      c.mesh.scale = r.number_or("scale", 1.0);
      break;
  }
  r.finish();
  c.validate(r.where());
  return c;
}

std::unique_ptr<Artefact> make_artefact(const ArtefactConfig& config) {
  config.validate("artefact");
  switch (config.type) {
    case ArtefactType::kStepMaster:
      return std::make_unique<StepMaster>(config.step_master);
    case ArtefactType::kFlat:
      return std::make_unique<OpticalFlat>(config.flat);
    case ArtefactType::kSphere:
      return std::make_unique<SphereArtefact>(config.sphere);
    case ArtefactType::kBallBar:
      return std::make_unique<BallBarArtefact>(config.ball_bar);
    case ArtefactType::kMesh:
      return load_mesh_artefact(config.mesh);
  }
  throw Error("internal: unknown artefact type");
}

}  // namespace tracemet::sim
