// Calibration certificates of reference artefacts (artefacts/certificates/*.json, schema
// "tracemet.artefact_certificate/1", JSON Schemas in artefacts/schema/, table in
// artefacts/README.md). One document type with a `type`:
//   step_master, step_block  levels with certified heights above a named reference level
//                            (seed 000 §5.2: Mitutoyo Cera Step Master 300C; seed 003 §3.2: a
//                            16-step block calibrated on a CMM)
//   optical_flat             certified flatness (peak-to-valley) over a stated aperture
//   sphere                   certified diameter, optionally its form deviation (the range of
//                            the radial deviations from its LS sphere; a probing_form check
//                            needs it)
//   ball_bar                 certified centre distance
// Every certified value is stated as the certificate states it: the value, its expanded
// uncertainty U and coverage factor k (u = U/k, taken as normal with infinite ν). Units are in
// the JSON names (_um, _mm, _per_K, _C); in C++ every length is in mm.
//
// The reader is strict (lib/core/json_reader.h): an unknown or missing member, a member of
// another type, a non-finite or out-of-range number, a duplicate level name or a reference level
// that is also a step is an InputError naming the file and the member
// ("cert.json: steps[2].U_um: must be > 0").
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/json_reader.h"

namespace tracemet {

enum class ArtefactType { kStepMaster, kStepBlock, kOpticalFlat, kSphere, kBallBar };

// "step_master", "step_block", "optical_flat", "sphere", "ball_bar".
[[nodiscard]] std::string to_string(ArtefactType type);

// One certified quantity, mm.
struct CertifiedValue {
  std::string name;             // level name ("L1"), or the quantity ("flatness", "diameter")
  double nominal_mm = 0.0;      // design value
  double calibrated_mm = 0.0;   // the certified value
  double expanded_uncertainty_mm = 0.0;  // U, > 0
  double coverage_factor = 2.0;          // k, > 0
  [[nodiscard]] double standard_uncertainty_mm() const {
    return expanded_uncertainty_mm / coverage_factor;
  }
};

struct ArtefactCertificate {
  std::string schema = "tracemet.artefact_certificate/1";
  ArtefactType type = ArtefactType::kStepMaster;
  std::string id;                  // copied into every result made against the artefact
  std::string maker, model, serial, certificate_number, calibrating_lab, date;
  double reference_temperature_c = 20.0;  // temperature the values are certified at
  double cte_per_k = 0.0;                 // linear thermal expansion coefficient α, 1/K, >= 0
  double u_cte_per_k = 0.0;               // its standard uncertainty, 1/K, >= 0
  std::string note;                       // optional: "simulated", "example, not a certificate"

  // step_master / step_block: heights above the reference level (whose height is 0 by
  // definition), in the order of the file.
  std::string reference_level;
  std::vector<CertifiedValue> steps;
  // optical_flat: flatness (PV) over the aperture; sphere: diameter; ball_bar: centre distance.
  std::optional<CertifiedValue> certified;
  double aperture_mm = 0.0;       // optical_flat: diameter of the certified area, > 0
  double ball_diameter_mm = 0.0;  // ball_bar: nominal ball diameter, > 0
  // sphere, optional: the certified form deviation (range of the radial deviations, >= 0).
  std::optional<CertifiedValue> form;

  [[nodiscard]] bool is_step_artefact() const {
    return type == ArtefactType::kStepMaster || type == ArtefactType::kStepBlock;
  }
};

// Strict reader of the JSON object; `where` names it in errors (usually the file name).
[[nodiscard]] ArtefactCertificate artefact_certificate_from_json(const Json& json,
                                                                 const std::string& where);
// Reads a certificate file. IoError if it cannot be read, InputError as above.
[[nodiscard]] ArtefactCertificate read_artefact_certificate(const std::string& path);
// The file form (what the reader reads back identically).
[[nodiscard]] Json to_json(const ArtefactCertificate& certificate);

}  // namespace tracemet
