// Artefacts of the virtual scanner: the parts it scans, as exact ray-intersectable solids.
//
// Artefact frame (all artefacts): origin on the base surface, +z the outward surface normal
// of that base (towards the camera), +x along the scan direction (the laser sweeps towards
// +x as the stage reading grows in the shipped configs), +y completes a right-handed frame.
// Units: mm.
//
// Types (JSON "type"; parameters are the other members of the "artefact" object):
//  "step_master"  a staircase block: level i (i = 0..N) is the box
//                 x in [X_i, X_{i+1}], |y| <= width_mm/2, z in [-depth_mm, h_i], with
//                 X_0 = 0, X_{i+1} = X_i + level_lengths_mm[i], h_0 = 0,
//                 h_{i+1} = h_i + jumps_mm[i]. Default jumps 20, 50, 100, 300 µm (seed 000's
//                 step master), levels 0.5 mm long, 10 mm wide.
//  "flat"         an optical flat: a disc of radius_mm and thickness_mm whose top surface is
//                 the paraboloid z = bow_mm * (1 - (x² + y²) / radius_mm²) (bow_mm > 0: convex,
//                 centre bow_mm above the rim; 0: an ideal plane z = 0), side wall r = radius_mm,
//                 bottom z = -thickness_mm.
//  "sphere"       a sphere of radius_mm centred at (0, 0, centre_z_mm), optionally standing on
//                 a square plate |x|, |y| <= plate_half_size_mm, z in [-plate_thickness_mm, 0]
//                 (plate_half_size_mm = 0: no plate).
//  "ball_bar"     two balls of radius_mm centred at centre_a_mm and centre_b_mm (artefact
//                 frame; VDI/VDE 2634-2's sphere-spacing artefact). The bar that holds them is
//                 not modelled: it lies behind the balls, out of the sheet and the view.
//  "mesh"         a triangle mesh from an STL (binary or ASCII) or PLY file (path, relative
//                 paths resolved against the current directory or the config file's directory
//                 by sim_config_from_file), scaled by scale (file units -> mm). Ray casting by
//                 CGAL's AABB tree (artefact_mesh.cpp). Faces are two-sided: the normal of a
//                 hit faces the incoming ray.
//
// Failure modes: make_artefact throws InputError for invalid parameters (naming the field) and
// IoError for an unreadable mesh file. intersect() never throws.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/json_reader.h"
#include "geometry/ray.h"

namespace tracemet::sim {

// tracemet::to_json(Eigen::Vector3d) is not found by ADL; the sim overloads would hide it.
using ::tracemet::to_json;

// The first intersection of a ray with an artefact's surface.
struct SurfaceHit {
  double t = 0.0;                                     // ray parameter, mm (> 0)
  Eigen::Vector3d point = Eigen::Vector3d::Zero();    // artefact frame, mm
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit, outward (facing the ray's side)
  // Identifies the smooth surface patch that was hit (e.g. a box face). The renderer
  // supersamples pixels whose neighbours see a different patch, because an edge lies inside.
  int surface_id = 0;
};

// Axis-aligned box in the artefact frame, mm.
struct Aabb {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Zero();
};

// Points that a scan must sweep the laser over (artefact frame): the automatic scan plan
// starts with the laser plane through `first - margin * x` and ends through `last + margin * x`.
struct ScanExtent {
  Eigen::Vector3d first = Eigen::Vector3d::Zero();
  Eigen::Vector3d last = Eigen::Vector3d::Zero();
};

class Artefact {
 public:
  virtual ~Artefact() = default;
  // The first hit with t > 0 of a ray (artefact frame, unit direction) that starts outside the
  // solid, or nullopt. Exact to rounding for the analytic types.
  [[nodiscard]] virtual std::optional<SurfaceHit> intersect(const Ray& ray_in_artefact) const = 0;
  [[nodiscard]] virtual Aabb bounds() const = 0;
  [[nodiscard]] virtual ScanExtent scan_extent() const = 0;
  // Type-specific ground truth for truth.json (e.g. the step master's levels and jumps).
  [[nodiscard]] virtual Json truth_json() const = 0;
};

enum class ArtefactType { kStepMaster, kFlat, kSphere, kBallBar, kMesh };
[[nodiscard]] std::string to_string(ArtefactType type);

struct StepMasterParams {
  std::vector<double> jumps_mm = {0.020, 0.050, 0.100, 0.300};       // h_{i+1} - h_i, non-zero
  std::vector<double> level_lengths_mm = {0.5, 0.5, 0.5, 0.5, 0.5};  // jumps + 1 entries, > 0
  double width_mm = 10.0;  // extent along y, centred on y = 0
  double depth_mm = 2.0;   // block bottom at z = -depth_mm, below every level
};

struct FlatParams {
  double radius_mm = 10.0;
  double bow_mm = 0.0;        // sag of the paraboloid top at the centre relative to the rim
  double thickness_mm = 5.0;  // > max(0, -bow_mm)
};

struct SphereParams {
  double radius_mm = 2.0;
  double centre_z_mm = 2.0;         // centre height above the base (plate top) z = 0
  double plate_half_size_mm = 5.0;  // 0 = no plate
  double plate_thickness_mm = 2.0;  // > 0 when there is a plate
};

struct BallBarParams {
  double radius_mm = 1.0;
  Eigen::Vector3d centre_a_mm = Eigen::Vector3d(0.0, -3.0, 0.0);
  Eigen::Vector3d centre_b_mm = Eigen::Vector3d(6.0, 3.0, 2.5);
  [[nodiscard]] double centre_distance_mm() const { return (centre_b_mm - centre_a_mm).norm(); }
};

struct MeshParams {
  std::string path;    // STL (binary/ASCII) or PLY
  double scale = 1.0;  // file units -> mm
};

struct ArtefactConfig {
  ArtefactType type = ArtefactType::kStepMaster;
  std::string id = "virtual-step-master";  // goes into scan.json artefact_id
  StepMasterParams step_master;
  FlatParams flat;
  SphereParams sphere;
  BallBarParams ball_bar;
  MeshParams mesh;

  // InputError "<where>.<field>: ..." for an invalid parameter of the selected type.
  void validate(const std::string& where) const;
};

// JSON: {"type": "...", "id": "...", <the selected type's parameters>}. Strict: a parameter of
// another type or an unknown member is an InputError naming it.
[[nodiscard]] Json to_json(const ArtefactConfig& config);
[[nodiscard]] ArtefactConfig artefact_config_from_json(const Json& json, const std::string& where);

// Builds the artefact (validates first). A mesh is loaded from disk here.
[[nodiscard]] std::unique_ptr<Artefact> make_artefact(const ArtefactConfig& config);

}  // namespace tracemet::sim
