// Artefact certificates: the shipped files read, agree with their JSON Schemas (required and
// allowed members), the simulator's certificate holds the simulator's exact heights, and every
// bad field is an InputError naming the field.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>

#include "acquire/sim/sim_config.h"
#include "core/error.h"
#include "core/json_reader.h"
#include "evaluate/artefact_certificate.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;

// Certified heights are stored in µm in JSON; 1e-9 mm is far below their 3-4 significant digits.
constexpr double kHeightTolMm = 1e-9;

fs::path artefacts_dir() { return fs::path(TRACEMET_SOURCE_DIR) / "artefacts"; }

// The subset of JSON Schema the certificate schemas use: required, additionalProperties false,
// nested objects and arrays of objects. Enough to catch a schema that drifts from the reader.
void check_against_schema(const Json& doc, const Json& schema, const std::string& where) {
  if (schema.contains("required")) {
    for (const auto& r : schema.at("required")) {
      EXPECT_TRUE(doc.contains(r.get<std::string>())) << where << ": missing required " << r;
    }
  }
  if (!schema.contains("properties")) return;
  const Json& props = schema.at("properties");
  for (auto it = doc.begin(); it != doc.end(); ++it) {
    ASSERT_TRUE(props.contains(it.key())) << where << ": '" << it.key() << "' not in the schema";
    const Json& sub = props.at(it.key());
    if (it.value().is_object()) check_against_schema(it.value(), sub, where + "." + it.key());
    if (it.value().is_array() && sub.contains("items"))
      for (const auto& item : it.value()) check_against_schema(item, sub.at("items"), where + "[]");
  }
}

// JSON equality with numbers compared to a relative 1e-12 (µm ↔ mm conversions round).
void expect_json_near(const Json& a, const Json& b, const std::string& where) {
  if (a.is_number() && b.is_number()) {
    const double x = a.get<double>(), y = b.get<double>();
    EXPECT_LE(std::abs(x - y), 1e-12 * std::max(std::abs(x), std::abs(y))) << where;
    return;
  }
  ASSERT_EQ(a.type(), b.type()) << where;
  if (a.is_object()) {
    ASSERT_EQ(a.size(), b.size()) << where;
    for (auto it = a.begin(); it != a.end(); ++it) {
      ASSERT_TRUE(b.contains(it.key())) << where << "." << it.key();
      expect_json_near(it.value(), b.at(it.key()), where + "." + it.key());
    }
  } else if (a.is_array()) {
    ASSERT_EQ(a.size(), b.size()) << where;
    for (std::size_t i = 0; i < a.size(); ++i) expect_json_near(a[i], b[i], where + "[]");
  } else {
    EXPECT_EQ(a, b) << where;
  }
}

std::string schema_file_for(ArtefactType type) {
  switch (type) {
    case ArtefactType::kStepMaster:
    case ArtefactType::kStepBlock: return "step_master_certificate.schema.json";
    case ArtefactType::kOpticalFlat: return "optical_flat_certificate.schema.json";
    case ArtefactType::kSphere: return "sphere_certificate.schema.json";
    case ArtefactType::kBallBar: return "ball_bar_certificate.schema.json";
  }
  return "";
}

TEST(Certificate, ShippedFilesReadRoundTripAndMatchTheirSchemas) {
  int files = 0;
  for (const auto& entry : fs::directory_iterator(artefacts_dir() / "certificates")) {
    const std::string path = entry.path().string();
    const ArtefactCertificate c = read_artefact_certificate(path);
    const Json doc = read_json_file(path);
    expect_json_near(to_json(c), doc, path);
    const Json schema = read_json_file((artefacts_dir() / "schema" / schema_file_for(c.type)).string());
    check_against_schema(doc, schema, path);
    ++files;
  }
  EXPECT_GE(files, 4);
}

TEST(Certificate, SimulatorCertificateHoldsTheSimulatorHeights) {
  const ArtefactCertificate c = read_artefact_certificate(
      (artefacts_dir() / "certificates" / "sim_step_master_20_50_100_300um.json").string());
  const sim::SimConfig config = sim::default_sim_config();
  EXPECT_EQ(c.id, config.artefact.id);
  const auto& jumps = config.artefact.step_master.jumps_mm;
  ASSERT_EQ(c.steps.size(), jumps.size());
  double h = 0;
  for (std::size_t k = 0; k < jumps.size(); ++k) {
    h += jumps[k];
    EXPECT_NEAR(c.steps[k].calibrated_mm, h, kHeightTolMm) << c.steps[k].name;
    EXPECT_NEAR(c.steps[k].expanded_uncertainty_mm, 0.05e-3, kHeightTolMm);
    EXPECT_EQ(c.steps[k].coverage_factor, 2.0);
  }
}

TEST(Certificate, CeraStepMasterExampleIsSeed000) {
  const ArtefactCertificate c = read_artefact_certificate(
      (artefacts_dir() / "certificates" / "mitutoyo_cera_step_master_300c_example.json").string());
  const std::vector<double> nominal_um = {20, 50, 100, 300};  // seed 000 §5.2
  ASSERT_EQ(c.steps.size(), nominal_um.size());
  for (std::size_t k = 0; k < nominal_um.size(); ++k) {
    EXPECT_NEAR(c.steps[k].nominal_mm, nominal_um[k] * 1e-3, kHeightTolMm);
    EXPECT_NEAR(c.steps[k].expanded_uncertainty_mm, 0.20e-3, kHeightTolMm);  // seed 000: 0.20 µm
  }
  const ArtefactCertificate block = read_artefact_certificate(
      (artefacts_dir() / "certificates" / "step_block_16x1mm_example.json").string());
  EXPECT_EQ(block.type, ArtefactType::kStepBlock);
  EXPECT_EQ(block.steps.size() + 1, 16u);  // seed 003: 16 steps
}

Json good_certificate() {
  return read_json_file(
      (artefacts_dir() / "certificates" / "sim_step_master_20_50_100_300um.json").string());
}

// Expects an InputError whose message contains `needle`.
void expect_error(const Json& doc, const std::string& needle) {
  try {
    (void)artefact_certificate_from_json(doc, "cert.json");
    ADD_FAILURE() << "no error; expected one mentioning '" << needle << "'";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(Certificate, EveryBadFieldIsNamed) {
  { Json d = good_certificate(); d["colour"] = "red"; expect_error(d, "'colour'"); }
  { Json d = good_certificate(); d.erase("serial"); expect_error(d, "serial"); }
  { Json d = good_certificate(); d["schema"] = "tracemet.target_certificate/1"; expect_error(d, "schema"); }
  { Json d = good_certificate(); d["type"] = "gauge_block"; expect_error(d, "unknown artefact type"); }
  { Json d = good_certificate(); d["id"] = ""; expect_error(d, "cert.json: id"); }
  { Json d = good_certificate(); d["cte_per_K"] = -1e-6; expect_error(d, "cte_per_K"); }
  { Json d = good_certificate(); d["u_cte_per_K"] = "0.5e-6"; expect_error(d, "u_cte_per_K"); }
  { Json d = good_certificate(); d["reference_temperature_C"] = 293.15; expect_error(d, "reference_temperature_C"); }
  { Json d = good_certificate(); d.erase("reference_level"); expect_error(d, "reference_level"); }
  { Json d = good_certificate(); d["steps"] = Json::object(); expect_error(d, "steps"); }
  { Json d = good_certificate(); d["steps"] = Json::array(); expect_error(d, "at least one step"); }
  { Json d = good_certificate(); d["steps"][2]["U_um"] = 0.0; expect_error(d, "steps[2].U_um"); }
  { Json d = good_certificate(); d["steps"][1]["k"] = -2; expect_error(d, "steps[1].k"); }
  { Json d = good_certificate(); d["steps"][0]["height_um"] = 20; expect_error(d, "'height_um'"); }
  { Json d = good_certificate(); d["steps"][0].erase("calibrated_um"); expect_error(d, "steps[0].calibrated_um"); }
  { Json d = good_certificate(); d["steps"][0]["nominal_um"] = 0; expect_error(d, "steps[0].nominal_um"); }
  { Json d = good_certificate(); d["steps"][3]["name"] = "L1"; expect_error(d, "steps[3].name: 'L1' is used twice"); }
  { Json d = good_certificate(); d["steps"][3]["name"] = "L0"; expect_error(d, "reference_level"); }
  { Json d = good_certificate(); d["steps"][3]["nominal_um"] = 20; expect_error(d, "same nominal height"); }
  { Json d = good_certificate(); d["steps"][0]["calibrated_um"] = nullptr; expect_error(d, "steps[0].calibrated_um"); }
  // A step member on an optical flat is unknown there.
  {
    Json d = read_json_file((artefacts_dir() / "certificates" / "optical_flat_example.json").string());
    d["steps"] = good_certificate()["steps"];
    expect_error(d, "'steps'");
  }
}

}  // namespace
}  // namespace tracemet
