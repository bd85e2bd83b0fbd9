// Simulator configuration: JSON round trip, shipped config files, strict errors naming the
// field, and the seed 000 geometry of the default.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "acquire/sim/artefact.h"
#include "acquire/sim/sim_config.h"
#include "core/error.h"
#include "core/file_util.h"
#include "test_util.h"

namespace tracemet::sim {
namespace {

using ::testing::HasSubstr;

std::filesystem::path config_dir() {
  return std::filesystem::path(TRACEMET_SOURCE_DIR) / "acquire" / "sim" / "configs";
}

// Expects `fn` to throw InputError whose message contains every string of `parts`.
template <typename Fn>
void expect_input_error(Fn fn, std::initializer_list<const char*> parts) {
  try {
    fn();
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    for (const char* p : parts) EXPECT_THAT(e.what(), HasSubstr(p));
  }
}

TEST(SimConfig, EveryPresetValidatesAndRoundTripsExactly) {
  for (const std::string& name : preset_names()) {
    const SimConfig c = preset_sim_config(name);
    EXPECT_NO_THROW(c.validate(name));
    const Json j = to_json(c);
    const SimConfig back = sim_config_from_json(j, name);
    // Doubles are written in shortest round-trip form, so the round trip is exact.
    EXPECT_EQ(dump_json(to_json(back)), dump_json(j)) << name;
  }
  expect_input_error([] { (void)preset_sim_config("nope"); }, {"nope"});
}

TEST(SimConfig, ShippedConfigFilesEqualThePresets) {
  for (const std::string& name : preset_names()) {
    const auto path = config_dir() / (name + ".json");
    ASSERT_TRUE(std::filesystem::exists(path)) << path;
    EXPECT_EQ(read_file(path.string()), dump_json(to_json(preset_sim_config(name))))
        << path << " is stale: rebuild it with tracemet_sim_write_configs";
    EXPECT_NO_THROW((void)sim_config_from_file(path.string()));
  }
  EXPECT_EQ(read_file((config_dir() / "default_step_master.json").string()),
            dump_json(to_json(default_sim_config())));
}

TEST(SimConfig, UnknownFieldsAreErrorsNamingThem) {
  Json j = to_json(default_sim_config());
  j["pich_mm"] = 0.01;
  expect_input_error([&] { (void)sim_config_from_json(j, "cfg.json"); }, {"cfg.json", "pich_mm"});
  j = to_json(default_sim_config());
  j["laser"]["plane"]["nrmal"] = Json::array({0, 0, 1});
  expect_input_error([&] { (void)sim_config_from_json(j, "cfg.json"); }, {"laser.plane", "nrmal"});
  j = to_json(default_sim_config());
  j["photometry"]["gain"] = 2.0;
  expect_input_error([&] { (void)sim_config_from_json(j, "cfg.json"); }, {"photometry", "gain"});
  j = to_json(default_sim_config());
  j["artefact"]["bow_mm"] = 0.001;  // a flat's field on a step master
  expect_input_error([&] { (void)sim_config_from_json(j, "cfg.json"); }, {"artefact", "bow_mm"});
}

TEST(SimConfig, NonUnitVectorsAreErrorsNamingTheField) {
  Json j = to_json(default_sim_config());
  // Seed 000 Table 1 as printed (5 digits, |n| = 0.99999...): must be normalised first.
  j["laser"]["plane"]["normal"] = Json::array({-0.00982, -0.86241, 0.50612 * 1.01});
  expect_input_error([&] { (void)sim_config_from_json(j, "cfg.json"); },
                     {"cfg.json: laser.plane.normal", "unit"});
  j = to_json(default_sim_config());
  j["stage"]["direction"] = Json::array({0, 0, 2});
  expect_input_error([&] { (void)sim_config_from_json(j, "cfg.json"); }, {"stage.direction"});
  SimConfig c = default_sim_config();
  c.laser.plane.normal *= 1.001;
  expect_input_error([&] { c.validate("cfg"); }, {"cfg: laser.plane.normal"});
  c = default_sim_config();
  c.laser.direction = c.laser.plane.normal;  // not in the sheet
  expect_input_error([&] { c.validate("cfg"); }, {"laser.direction", "laser plane"});
}

TEST(SimConfig, BadBitDepthRotationAndStageAreErrorsNamingTheField) {
  Json j = to_json(default_sim_config());
  j["bit_depth"] = 10;
  expect_input_error([&] { (void)sim_config_from_json(j, "cfg.json"); }, {"bit_depth", "10"});
  j = to_json(default_sim_config());
  j["cam_from_artefact"]["rotation"][0][0] = 0.9;
  expect_input_error([&] { (void)sim_config_from_json(j, "cfg.json"); },
                     {"cam_from_artefact.rotation"});
  j = to_json(default_sim_config());
  j["stage"]["frames"] = 0;  // automatic plan, but start_mm still given
  expect_input_error([&] { (void)sim_config_from_json(j, "cfg.json"); }, {"stage.start_mm"});
  j = to_json(default_sim_config());
  j["stage"]["pitch_mm"] = 0.0;
  expect_input_error([&] { (void)sim_config_from_json(j, "cfg.json"); }, {"stage.pitch_mm"});
  j = to_json(default_sim_config());
  j["roi"]["width"] = 4000;
  expect_input_error([&] { (void)sim_config_from_json(j, "cfg.json"); }, {"roi"});
  j = to_json(default_sim_config());
  j["schema"] = "tracemet.sim_config/0";
  expect_input_error([&] { (void)sim_config_from_json(j, "cfg.json"); }, {"schema"});
}

TEST(SimConfig, DefaultIsTheSeed000System) {
  const SimConfig c = default_sim_config();
  const SeedGeometry g = seed000_geometry();
  // Table 1 vectors are unit to 5 digits, so normalising moves them by < 1e-5.
  EXPECT_NEAR((g.laser_normal - Eigen::Vector3d(-0.00982, -0.86241, 0.50612)).norm(), 0.0, 1e-4);
  EXPECT_NEAR((g.stage_direction - Eigen::Vector3d(-0.02641, -0.86659, 0.49832)).norm(), 0.0, 1e-4);
  // Triangulation angle = angle between the optical axis and the sheet: 30.4° (seed 000 §5).
  const double alpha = std::asin(std::abs(c.laser.plane.normal.z()));
  EXPECT_NEAR(alpha * 180 / M_PI, 30.4, 0.05);
  // Telecentric m = M / pixel = 0.4269 / 3.45 µm, sheet through the origin, 20 µm line.
  EXPECT_TRUE(c.camera.is_telecentric());
  EXPECT_NEAR(c.camera.params[0], 123.7391304, 1e-6);
  EXPECT_EQ(c.laser.plane.d, 0.0);
  EXPECT_EQ(c.laser.line_width_mm, 0.020);
  EXPECT_EQ(c.stage.pitch_mm, 0.01);
  // The part surface is parallel to the stage motion and ~30° from the optical axis.
  const Eigen::Vector3d z_art = c.cam_from_artefact.linear().col(2);
  EXPECT_NEAR(z_art.dot(c.stage.direction), 0.0, 1e-12);
  EXPECT_NEAR(std::acos(-z_art.z()) * 180 / M_PI, 29.9, 0.1);
  // The light travels nearly along the surface normal, into the part.
  EXPECT_LT(std::acos(-z_art.dot(c.laser.direction)) * 180 / M_PI, 1.5);
  EXPECT_EQ(c.artefact.type, ArtefactType::kStepMaster);
  EXPECT_EQ(c.bit_depth, 8);
  EXPECT_LT(c.photometry.peak_electrons * c.photometry.dn_per_electron, 255.0);
}

TEST(ScanPlan, AutomaticPlanCoversTheStepMasterInsideItsMargins) {
  SimConfig c = default_sim_config();
  c.stage.frames = 0;
  c.stage.auto_margin_mm = -0.1;
  const auto artefact = make_artefact(c.artefact);
  const ScanPlan plan = plan_scan(c, *artefact);
  // x from 0.1 to 2.4 mm on a 2.5 mm staircase at 10 µm: 231 frames (the reading advances
  // ~1 mm per mm of x since n_d ≈ n_p).
  EXPECT_NEAR(plan.frames, 231, 1);
  EXPECT_NEAR(plan.start_mm, 0.1, 0.01);
  const double first_x = reading_through(c, {0.1, 0, 0});
  EXPECT_LE(plan.start_mm, first_x + 1e-12);
  c.stage.auto_margin_mm = -2.0;
  expect_input_error([&] { (void)plan_scan(c, *artefact); }, {"auto_margin_mm"});
}

}  // namespace
}  // namespace tracemet::sim
