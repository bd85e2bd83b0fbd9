#include "acquire/sim/sim_config.h"

#include <cmath>
#include <filesystem>
#include <sstream>

#include "core/error.h"

namespace tracemet::sim {

double signal_independent_noise_dn(const PhotometryConfig& p) {
  if (!p.noise) return 0.0;
  const double g = p.dn_per_electron;
  const double read = p.read_noise_electrons * g;
  const double background_shot = p.shot_noise ? g * g * p.ambient_electrons : 0.0;
  constexpr double kQuantisationVarDn2 = 1.0 / 12.0;  // rounding to whole DN
  return std::sqrt(read * read + background_shot + kQuantisationVarDn2);
}
namespace {

constexpr const char* kSchema = "tracemet.sim_config/1";
constexpr double kUnitTol = 1e-6;      // same as JsonObjectReader::unit_vector3's default
constexpr double kRotationTol = 1e-9;  // |RᵀR - I|: write rotations with >= 12 digits

std::string at(const std::string& where, const std::string& key) { return where + ": " + key; }

void require_unit(const Eigen::Vector3d& v, const std::string& where, const std::string& key) {
  if (!v.allFinite() || std::abs(v.norm() - 1.0) > kUnitTol) {
    std::ostringstream os;
    os.precision(12);
    os << "must be a unit vector (|v| = " << v.norm() << ", allowed deviation " << kUnitTol << ")";
    throw InputError(at(where, key) + ": " + os.str());
  }
}

Eigen::Matrix3d rotation_from_json(const Json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3)
    throw InputError(where + ": expected 3 rows of 3 numbers (row-major rotation)");
  Eigen::Matrix3d r;
  for (int i = 0; i < 3; ++i) {
    if (!j[i].is_array() || j[i].size() != 3)
      throw InputError(where + "[" + std::to_string(i) + "]: expected a row of 3 numbers");
    for (int k = 0; k < 3; ++k) {
      if (!j[i][k].is_number())
        throw InputError(where + "[" + std::to_string(i) + "][" + std::to_string(k) +
                         "]: expected a number");
      r(i, k) = j[i][k].get<double>();
    }
  }
  return r;
}

}  // namespace

SeedGeometry seed000_geometry() {
  SeedGeometry g;
  // Seed 000 Table 1 (rounded to 5 digits there, hence normalised here).
  g.laser_normal = Eigen::Vector3d(-0.00982, -0.86241, 0.50612).normalized();
  g.stage_direction = Eigen::Vector3d(-0.02641, -0.86659, 0.49832).normalized();
  // Part surface parallel to the stage motion (so a level keeps its height during the scan)
  // and facing the camera: -z_cam with its n_d component removed, ~30° from the optical axis.
  const Eigen::Vector3d minus_z = -Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d z_art =
      (minus_z - minus_z.dot(g.stage_direction) * g.stage_direction).normalized();
  // The laser sweeps towards +x_art as the reading grows: the part moves by +d n_d.
  const Eigen::Vector3d x_art = -g.stage_direction;
  const Eigen::Vector3d y_art = z_art.cross(x_art);
  g.cam_R_artefact.col(0) = x_art;
  g.cam_R_artefact.col(1) = y_art;
  g.cam_R_artefact.col(2) = z_art;
  // The light travels in the sheet towards the part, as close to its normal as the sheet allows.
  g.laser_direction = (-z_art - (-z_art).dot(g.laser_normal) * g.laser_normal).normalized();
  return g;
}

void SimConfig::validate(const std::string& where) const {
  camera.validate(at(where, "camera"));
  require(roi.width > 0 && roi.height > 0, at(where, "roi"), "width and height must be > 0");
  require(roi.x >= 0 && roi.y >= 0 && roi.x + roi.width <= camera.width &&
              roi.y + roi.height <= camera.height,
          at(where, "roi"),
          "must lie inside the " + std::to_string(camera.width) + "x" +
              std::to_string(camera.height) + " sensor");
  require(bit_depth == 8 || bit_depth == 12 || bit_depth == 16, at(where, "bit_depth"),
          "must be 8, 12 or 16, got " + std::to_string(bit_depth));

  const PhotometryConfig& p = photometry;
  auto nonneg = [&](double v, const std::string& key) {
    require(std::isfinite(v) && v >= 0.0, at(where, "photometry." + key),
            "must be finite and >= 0");
  };
  nonneg(p.peak_electrons, "peak_electrons");
  nonneg(p.ambient_electrons, "ambient_electrons");
  nonneg(p.read_noise_electrons, "read_noise_electrons");
  nonneg(p.black_level_dn, "black_level_dn");
  require(std::isfinite(p.full_well_electrons) && p.full_well_electrons > 0.0,
          at(where, "photometry.full_well_electrons"), "must be > 0");
  require(std::isfinite(p.dn_per_electron) && p.dn_per_electron > 0.0,
          at(where, "photometry.dn_per_electron"), "must be > 0");

  require_unit(laser.plane.normal, where, "laser.plane.normal");
  require(std::isfinite(laser.plane.d), at(where, "laser.plane.d_mm"), "must be finite");
  require_unit(laser.direction, where, "laser.direction");
  require(std::abs(laser.plane.normal.dot(laser.direction)) < kUnitTol,
          at(where, "laser.direction"), "must lie in the laser plane (normal·direction = 0)");
  require(std::isfinite(laser.line_width_mm) && laser.line_width_mm > 0.0,
          at(where, "laser.line_width_mm"), "must be > 0");

  require_unit(stage.direction, where, "stage.direction");
  require(std::abs(stage.direction.dot(laser.plane.normal)) >= 0.05, at(where, "stage.direction"),
          "is (nearly) parallel to the laser plane: the stage would not move the part across "
          "the sheet");
  require(std::isfinite(stage.pitch_mm) && stage.pitch_mm != 0.0, at(where, "stage.pitch_mm"),
          "must be finite and non-zero");
  require(stage.frames >= 0 && stage.frames <= 100000, at(where, "stage.frames"),
          "must be in 0..100000 (0 = automatic)");
  require(std::isfinite(stage.start_mm), at(where, "stage.start_mm"), "must be finite");
  require(std::isfinite(stage.auto_margin_mm), at(where, "stage.auto_margin_mm"), "must be finite");
  require(std::isfinite(stage.frame_interval_s) && stage.frame_interval_s >= 0.0,
          at(where, "stage.frame_interval_s"), "must be >= 0");
  require(std::isfinite(stage.position_noise_mm) && stage.position_noise_mm >= 0.0,
          at(where, "stage.position_noise_mm"), "must be finite and >= 0 (1 sigma, mm)");

  const Eigen::Matrix3d r = cam_from_artefact.linear();
  require(r.allFinite() &&
              (r.transpose() * r - Eigen::Matrix3d::Identity()).norm() < kRotationTol &&
              r.determinant() > 0.0,
          at(where, "cam_from_artefact.rotation"),
          "must be a rotation (orthonormal within 1e-9, determinant +1)");
  require(cam_from_artefact.translation().allFinite(),
          at(where, "cam_from_artefact.translation_mm"), "must be finite");

  require(sampling.subsamples_u >= 1 && sampling.subsamples_u <= 64,
          at(where, "sampling.subsamples_u"), "must be in 1..64");
  require(sampling.subsamples_v >= 1 && sampling.subsamples_v <= 64,
          at(where, "sampling.subsamples_v"), "must be in 1..64");
  require(std::isfinite(sampling.band_widths) && sampling.band_widths >= 2.0 &&
              sampling.band_widths <= 20.0,
          at(where, "sampling.band_widths"), "must be in 2..20");
  require(environment.is_object(), at(where, "environment"), "must be a JSON object");
  artefact.validate(at(where, "artefact"));
}

// ---------------------------------------------------------------------------------------------
// JSON

Json to_json(const Eigen::Isometry3d& t) {
  const Eigen::Matrix3d r = t.linear();
  Json rows = Json::array();
  for (int i = 0; i < 3; ++i) rows.push_back({r(i, 0), r(i, 1), r(i, 2)});
  return {{"rotation", rows}, {"translation_mm", to_json(Eigen::Vector3d(t.translation()))}};
}

Json to_json(const Roi& roi) {
  return {{"x", roi.x}, {"y", roi.y}, {"width", roi.width}, {"height", roi.height}};
}

Json to_json(const SimConfig& c) {
  const PhotometryConfig& p = c.photometry;
  Json stage = {{"direction", to_json(c.stage.direction)},
                {"pitch_mm", c.stage.pitch_mm},
                {"frames", c.stage.frames},
                {"frame_interval_s", c.stage.frame_interval_s}};
  if (c.stage.frames > 0) {
    stage["start_mm"] = c.stage.start_mm;
  } else {
    stage["auto_margin_mm"] = c.stage.auto_margin_mm;
  }
  // Optional member: absent when 0, so configs without stage noise stay byte-identical.
  if (c.stage.position_noise_mm != 0.0) stage["position_noise_mm"] = c.stage.position_noise_mm;
  return {{"schema", kSchema},
          {"sensor_name", c.sensor_name},
          {"camera", to_json(c.camera)},
          {"roi", to_json(c.roi)},
          {"bit_depth", c.bit_depth},
          {"photometry",
           {{"peak_electrons", p.peak_electrons},
            {"ambient_electrons", p.ambient_electrons},
            {"full_well_electrons", p.full_well_electrons},
            {"dn_per_electron", p.dn_per_electron},
            {"read_noise_electrons", p.read_noise_electrons},
            {"black_level_dn", p.black_level_dn},
            {"shot_noise", p.shot_noise},
            {"noise", p.noise}}},
          {"laser",
           {{"plane", {{"normal", to_json(c.laser.plane.normal)}, {"d_mm", c.laser.plane.d}}},
            {"direction", to_json(c.laser.direction)},
            {"line_width_mm", c.laser.line_width_mm}}},
          {"stage", stage},
          {"artefact", to_json(c.artefact)},
          {"cam_from_artefact", to_json(c.cam_from_artefact)},
          {"sampling",
           {{"subsamples_u", c.sampling.subsamples_u},
            {"subsamples_v", c.sampling.subsamples_v},
            {"band_widths", c.sampling.band_widths}}},
          {"environment", c.environment}};
}

SimConfig sim_config_from_json(const Json& json, const std::string& where) {
  JsonObjectReader r(json, where);
  SimConfig c;
  const std::string schema = r.string("schema");
  if (schema != kSchema)
    throw InputError(r.where("schema") + ": expected \"" + kSchema + "\", got \"" + schema + "\"");
  c.sensor_name = r.string("sensor_name");
  c.camera = camera_from_json(r.raw("camera"), r.where("camera"));
  {
    JsonObjectReader o = r.object("roi");
    c.roi.x = static_cast<int>(o.integer("x"));
    c.roi.y = static_cast<int>(o.integer("y"));
    c.roi.width = static_cast<int>(o.integer("width"));
    c.roi.height = static_cast<int>(o.integer("height"));
    o.finish();
  }
  c.bit_depth = static_cast<int>(r.integer("bit_depth"));
  {
    JsonObjectReader o = r.object("photometry");
    PhotometryConfig& p = c.photometry;
    p.peak_electrons = o.number("peak_electrons");
    p.ambient_electrons = o.number("ambient_electrons");
    p.full_well_electrons = o.number("full_well_electrons");
    p.dn_per_electron = o.number("dn_per_electron");
    p.read_noise_electrons = o.number("read_noise_electrons");
    p.black_level_dn = o.number("black_level_dn");
    p.shot_noise = o.boolean("shot_noise");
    p.noise = o.boolean("noise");
    o.finish();
  }
  {
    JsonObjectReader o = r.object("laser");
    {
      JsonObjectReader pl = o.object("plane");
      c.laser.plane.normal = pl.unit_vector3("normal", kUnitTol);
      c.laser.plane.d = pl.number("d_mm");
      pl.finish();
    }
    c.laser.direction = o.unit_vector3("direction", kUnitTol);
    c.laser.line_width_mm = o.number("line_width_mm");
    o.finish();
  }
  {
    JsonObjectReader o = r.object("stage");
    c.stage.direction = o.unit_vector3("direction", kUnitTol);
    c.stage.pitch_mm = o.number("pitch_mm");
    c.stage.frames = static_cast<int>(o.integer("frames"));
    c.stage.frame_interval_s = o.number("frame_interval_s");
    c.stage.position_noise_mm = o.number_or("position_noise_mm", 0.0);
    if (c.stage.frames > 0) {
      c.stage.start_mm = o.number("start_mm");
      if (o.has("auto_margin_mm"))
        throw InputError(o.where("auto_margin_mm") +
                         ": only used by the automatic plan (frames = 0); remove it");
    } else {
      if (o.has("start_mm"))
        throw InputError(o.where("start_mm") +
                         ": frames = 0 derives the start automatically; remove it or give frames");
      c.stage.auto_margin_mm = o.number("auto_margin_mm");
    }
    o.finish();
  }
  c.artefact = artefact_config_from_json(r.raw("artefact"), r.where("artefact"));
  {
    JsonObjectReader o = r.object("cam_from_artefact");
    Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
    t.linear() = rotation_from_json(o.raw("rotation"), o.where("rotation"));
    t.translation() = o.vector3("translation_mm");
    o.finish();
    c.cam_from_artefact = t;
  }
  {
    JsonObjectReader o = r.object("sampling");
    c.sampling.subsamples_u = static_cast<int>(o.integer("subsamples_u"));
    c.sampling.subsamples_v = static_cast<int>(o.integer("subsamples_v"));
    c.sampling.band_widths = o.number("band_widths");
    o.finish();
  }
  c.environment = r.raw("environment");
  r.finish();
  c.validate(where);
  return c;
}

SimConfig sim_config_from_file(const std::string& path) {
  SimConfig c = sim_config_from_json(read_json_file(path), path);
  if (c.artefact.type == ArtefactType::kMesh) {
    const std::filesystem::path mesh(c.artefact.mesh.path);
    if (mesh.is_relative())
      c.artefact.mesh.path = (std::filesystem::path(path).parent_path() / mesh).string();
  }
  return c;
}

// ---------------------------------------------------------------------------------------------
// Scan plan

double reading_through(const SimConfig& c, const Eigen::Vector3d& p_in_artefact) {
  // n·(cam_from_artefact·p + d·n_d) + d_plane = 0.
  const Eigen::Vector3d p_cam = c.cam_from_artefact * p_in_artefact;
  const double denom = c.laser.plane.normal.dot(c.stage.direction);
  return -(c.laser.plane.normal.dot(p_cam) + c.laser.plane.d) / denom;
}

ScanPlan plan_scan(const SimConfig& c, const Artefact& artefact) {
  ScanPlan plan;
  plan.pitch_mm = c.stage.pitch_mm;
  if (c.stage.frames > 0) {
    plan.start_mm = c.stage.start_mm;
    plan.frames = c.stage.frames;
    return plan;
  }
  const ScanExtent e = artefact.scan_extent();
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX();
  const double da = reading_through(c, e.first - c.stage.auto_margin_mm * x);
  const double db = reading_through(c, e.last + c.stage.auto_margin_mm * x);
  const double lo = std::min(da, db), hi = std::max(da, db);
  const double step = std::abs(c.stage.pitch_mm);
  // A negative margin larger than half the extent reverses the range: nothing to scan.
  const double natural = reading_through(c, e.last) - reading_through(c, e.first);
  if (!(hi > lo) || (db - da) * natural <= 0.0)
    throw InputError(
        "stage.auto_margin_mm: the automatic scan range is empty (the negative "
        "margin is larger than half the artefact)");
  const double frames = std::floor((hi - lo) / step + 1e-9) + 1.0;
  if (frames > 100000)
    throw InputError("stage.pitch_mm: the automatic plan would need " +
                     std::to_string(static_cast<long long>(frames)) +
                     " frames (> 100000); use a coarser pitch");
  plan.frames = static_cast<int>(frames);
  // Whole micrometres keep the readings readable; the range still covers [lo, hi] within 1 µm.
  plan.start_mm =
      c.stage.pitch_mm > 0 ? std::floor(lo * 1000.0) / 1000.0 : std::ceil(hi * 1000.0) / 1000.0;
  return plan;
}

// ---------------------------------------------------------------------------------------------
// Presets

namespace {

SimConfig telecentric_base() {
  const SeedGeometry g = seed000_geometry();
  SimConfig c;
  c.sensor_name = "tracemet virtual telecentric sheet-of-light sensor (seed 000 system)";
  // IGVB2520M (2456x2058, 3.45 µm) behind a 0.4269x telecentric lens; a small radial
  // distortion so that back-projection runs its Newton iteration.
  c.camera = make_telecentric_camera(2456, 2058, 0.4269 / 0.00345, 1227.5, 1028.5, -5e-6);
  // 1024 columns around the image centre, 160 rows around the stripe of mid-height.
  c.roi = Roi{716, 949, 1024, 160};
  c.bit_depth = 8;
  c.laser.plane.normal = g.laser_normal;
  c.laser.plane.d = 0.0;  // through the camera origin (seed 000 eq 15)
  c.laser.direction = g.laser_direction;
  c.laser.line_width_mm = 0.020;
  c.stage.direction = g.stage_direction;
  c.stage.pitch_mm = 0.01;
  c.stage.frame_interval_s = 0.01;
  c.environment = {{"temperature_c", 20.0}, {"note", "virtual scanner: ideal, noise-modelled"}};
  return c;
}

// Places the step master so that the sheet at reading 0 passes through the start of level 0 at
// mid-height of the staircase, on the point `anchor_in_cam`.
void place_step_master(SimConfig& c, const Eigen::Vector3d& anchor_in_cam) {
  const SeedGeometry g = seed000_geometry();
  c.artefact = ArtefactConfig{};
  c.artefact.type = ArtefactType::kStepMaster;
  c.artefact.id = "virtual-step-master-20-50-100-300um";
  double top = 0.0;
  for (double j : c.artefact.step_master.jumps_mm) top += j;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = g.cam_R_artefact;
  t.translation() = anchor_in_cam - g.cam_R_artefact * Eigen::Vector3d(0.0, 0.0, 0.5 * top);
  c.cam_from_artefact = t;
  // 0.1 mm into level 0 up to 0.1 mm before the end of the top level, 10 µm pitch.
  c.stage.frames = 231;
  c.stage.start_mm = 0.1;
}

// The telecentric sensor on an artefact of `type` in the seed 000 orientation, the artefact's
// origin on the camera origin (a flat's centre, at its rim plane); the caller sets its
// parameters and may move it.
SimConfig telecentric_with_artefact(ArtefactType type, const std::string& id) {
  SimConfig c = telecentric_base();
  c.artefact = ArtefactConfig{};
  c.artefact.type = type;
  c.artefact.id = id;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = seed000_geometry().cam_R_artefact;
  c.cam_from_artefact = t;
  return c;
}

SimConfig pinhole_base(bool tilted) {
  SimConfig c = telecentric_base();
  const SeedGeometry g = seed000_geometry();
  // 25 mm lens on 3.45 µm pixels: f = 7246 px; at ~60 mm the pixel footprint is 8.3 µm, close
  // to the telecentric 8.1 µm. Mild barrel distortion.
  constexpr double kF = 25.0 / 0.00345;
  if (tilted) {
    c.sensor_name = "tracemet virtual Scheimpflug sheet-of-light sensor";
    c.camera = make_scheimpflug_camera(2456, 2058, kF, kF, 1227.5, 1028.5, 0.05, 0.0, -0.08);
  } else {
    c.sensor_name = "tracemet virtual pinhole sheet-of-light sensor";
    c.camera = make_pinhole_camera(2456, 2058, kF, kF, 1227.5, 1028.5, -0.08);
  }
  // The sheet passes through the optical axis at the working distance, not through the
  // projection centre (d != 0).
  const Eigen::Vector3d anchor(0.0, 0.0, 60.0);
  c.laser.plane.normal = g.laser_normal;
  c.laser.plane.d = -g.laser_normal.dot(anchor);
  place_step_master(c, anchor);
  return c;
}

}  // namespace

SimConfig default_sim_config() {
  SimConfig c = telecentric_base();
  place_step_master(c, Eigen::Vector3d::Zero());
  return c;
}

const std::vector<std::string>& preset_names() {
  static const std::vector<std::string> names = {
      "default_step_master",   "default_ball_bar",    "default_flat",           "default_sphere",
      "flat_noise_free_16bit", "pinhole_step_master", "scheimpflug_step_master"};
  return names;
}

SimConfig preset_sim_config(const std::string& name) {
  if (name == "default_step_master") return default_sim_config();
  if (name == "default_ball_bar") {
    // The same sensor on a ball bar inclined in all three axes, so that a length error from the
    // lateral scale (u), the depth scale (v) or the stage direction (a shear along the scan)
    // shows in the centre distance (VDI/VDE 2634-2 sphere spacing). A taller ROI than the step
    // master's covers the bar's 4.5 mm of depth (62.6 rows per mm of height).
    SimConfig c = telecentric_with_artefact(ArtefactType::kBallBar, "virtual-ball-bar-8.85mm");
    c.artefact.ball_bar = BallBarParams{};  // r = 1 mm at (0, -3, 0) and (6, 3, 2.5) mm
    const Eigen::Vector3d middle =
        0.5 * (c.artefact.ball_bar.centre_a_mm + c.artefact.ball_bar.centre_b_mm);
    // The bar's middle on the camera origin.
    c.cam_from_artefact.translation() = -(c.cam_from_artefact.linear() * middle);
    c.roi = Roi{716, 860, 1024, 320};
    c.stage.pitch_mm = 0.02;  // 20 µm: ~50 profiles across each ball
    c.stage.frames = 0;       // automatic: both balls plus the margin
    c.stage.auto_margin_mm = 0.1;
    return c;
  }
  if (name == "default_flat") {
    // The same sensor, with its noise, on a 10 mm optical flat with a gentle bow (0.5 µm at the
    // centre against the rim; over the central 5 mm 0.125 µm, certificate
    // sim_optical_flat_r5mm_bow0p5um.json) for the VDI/VDE 2634-2 flatness measurement error F.
    // A 768-column ROI (6.2 mm of line) and 105 profiles at 50 µm (5.2 mm of travel) cover the
    // central 5 mm disc with ~49000 points and stay on the top (corner radius 4.1 mm < 5 mm).
    SimConfig c =
        telecentric_with_artefact(ArtefactType::kFlat, "virtual-optical-flat-r5mm-bow0.5um");
    c.artefact.flat = FlatParams{5.0, 0.0005, 3.0};
    c.roi = Roi{844, 949, 768, 160};
    c.stage.pitch_mm = 0.05;
    c.stage.frames = 105;
    c.stage.start_mm = -2.6;
    return c;
  }
  if (name == "default_sphere") {
    // The same sensor on a 3 mm reference sphere (no base plate: a sphere on a thin stem) for the
    // VDI/VDE 2634-2 probing errors (certificate sim_sphere_3mm.json). Its centre on the camera
    // origin; the lit cap spans ~370 columns and ~90 rows (62.6 rows per mm of height), so a
    // 512x160 ROI holds it with a margin; 161 frames at 20 µm (~150 through the sphere), ~32000
    // points.
    SimConfig c = telecentric_with_artefact(ArtefactType::kSphere, "virtual-sphere-3mm");
    c.artefact.sphere = SphereParams{1.5, 0.0, 0.0, 2.0};
    c.cam_from_artefact.translation() = Eigen::Vector3d::Zero();
    c.roi = Roi{976, 900, 512, 160};
    c.stage.pitch_mm = 0.02;
    c.stage.frames = 0;  // automatic: the sphere plus the margin
    c.stage.auto_margin_mm = 0.1;
    return c;
  }
  if (name == "pinhole_step_master") return pinhole_base(false);
  if (name == "scheimpflug_step_master") return pinhole_base(true);
  if (name == "flat_noise_free_16bit") {
    SimConfig c =
        telecentric_with_artefact(ArtefactType::kFlat, "virtual-optical-flat-r10mm-bow0.5um");
    c.bit_depth = 16;
    // Noise-free ground truth for accuracy tests: no ambient light, no shot or read noise;
    // 10000 e- peak at 4 DN/e- = 40000 DN, full well 16000 e- = 64000 DN < 65535.
    c.photometry.peak_electrons = 10000.0;
    c.photometry.ambient_electrons = 0.0;
    c.photometry.full_well_electrons = 16000.0;
    c.photometry.dn_per_electron = 4.0;
    c.photometry.read_noise_electrons = 0.0;
    c.photometry.shot_noise = false;
    c.photometry.noise = false;
    c.artefact.flat = FlatParams{10.0, 0.0005, 5.0};
    // A 4 mm band through the centre at 20 µm pitch.
    c.stage.pitch_mm = 0.02;
    c.stage.frames = 201;
    c.stage.start_mm = -2.0;
    return c;
  }
  throw InputError("unknown simulator preset '" + name +
                   "' (known: default_step_master, default_ball_bar, default_flat, "
                   "default_sphere, flat_noise_free_16bit, pinhole_step_master, scheimpflug_step_master)");
}

}  // namespace tracemet::sim
