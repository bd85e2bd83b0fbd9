// Verification plan (issue 8): what `tracemet verify PLAN.json` measures and against which
// maximum permissible errors. Schema "tracemet.verification_plan/1", JSON Schema in
// reports/schema/verification_plan.schema.json, members in docs/formats.md "Verification plan".
//
//   artefacts  id → certificate file (relative to the plan file), read and checked here
//   scans      id → a recorded scan directory (with its calibration file), or a simulated scan
//              (a sensor config file or a preset name, and a seed)
//   checks     kind, artefact, scan, MPE with its unit, optional decision rule
//
// Check kinds, the quantity recorded in the history, the artefact they need and the tolerance
// zone of the MPE (VDI/VDE 2634 part 2 for the optical-sensor ones):
//   step_error      height − certified height, per step     step_master/block  [−MPE, +MPE]
//   linearity       seed 003 eq 21, % of full scale          step_master/block  [0, MPE]
//   flatness_error  flatness measurement error F (a range)   optical_flat       [0, MPE]
//   probing_form    probing form error P_F (a range)         sphere             [0, MPE]
//   probing_size    diameter − certified diameter (P_S)      sphere             [−MPE, +MPE]
//   sphere_spacing  distance − certified distance (SD)       ball_bar           [−MPE, +MPE]
//
// MPE units: every MPE states its unit, as a unit-suffixed member (`mpe_um`, `mpe_mm`,
// `mpe_percent`) or an object {"value": 1.0, "unit": "um"} (units of core/length_unit.h, or
// "percent"); a bare number (`"mpe": 1.0`) is an InputError. Linearity takes a percentage,
// every other kind a length.
//
// Errors (InputError naming the plan file and the member, e.g. "plan.json: checks[1].mpe_um:
// must be > 0"): an unknown or missing member, an unknown kind/decision rule/artefact or scan
// id, a duplicate check id, an MPE without a unit or of the wrong dimension, a certificate of
// the wrong type for the check, a step name the certificate does not have, an unknown sensor
// preset, and a certificate, scan directory, calibration or sensor config file that does not
// exist ("plan.json: artefacts.step_master.certificate: no such file '...'"). A certificate that
// exists but is malformed gives the certificate reader's error, prefixed with the plan member.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "evaluate/artefact_certificate.h"
#include "evaluate/decision.h"

namespace tracemet {

enum class CheckKind {
  kStepError,
  kLinearity,
  kFlatnessError,
  kProbingForm,
  kProbingSize,
  kSphereSpacing
};
// "step_error", "linearity", "flatness_error", "probing_form", "probing_size", "sphere_spacing".
[[nodiscard]] std::string to_string(CheckKind kind);
[[nodiscard]] CheckKind parse_check_kind(const std::string& name, const std::string& where);
// The MPE's tolerance zone for `kind` (table above), in the MPE's unit. InputError for mpe <= 0.
[[nodiscard]] ToleranceZone mpe_tolerance_zone(CheckKind kind, double mpe);

struct PlanArtefact {
  std::string id;
  std::string certificate_path;  // as resolved: the plan's directory / the member's value
  ArtefactCertificate certificate;
};

enum class ScanSource { kRecorded, kSimulated };

// A fault of the simulated sensor (acquire/sim/sensor_fault.h applies it): the scan is
// simulated with the faulted sensor and reconstructed with the nominal calibration (the truth
// of the unfaulted sensor). Only for simulated scans; members optional in the file (default
// 0), finite numbers here, their ranges checked where the fault is applied.
struct PlanSensorFault {
  double laser_plane_tilt_deg = 0.0;    // sheet rotated about its stripe line, degrees
  double stage_direction_deg = 0.0;     // stage direction rotated about the same line, degrees
  double magnification_relative = 0.0;  // camera scale × (1 + this)
  bool given = false;                   // the plan has a "fault" member for this scan
};

struct PlanScan {
  std::string id;
  ScanSource source = ScanSource::kSimulated;
  // kRecorded: the scan directory (must hold scan.json) and its calibration file.
  std::string scan_dir;
  // The calibration to reconstruct with: required for recorded scans; for simulated ones
  // optional ("" = the simulated truth, SCAN_DIR/truth.json).
  std::string calibration_path;
  // kSimulated: exactly one of a sensor config file and a preset name, and the seed.
  std::string sensor_config_path;
  std::string sensor_preset;
  std::uint64_t seed = 0;
  // kSimulated: an optional simulated fault ("fault": {...}); a simulated scan with a fault
  // and without its own `calibration` is reconstructed with the nominal truth calibration.
  PlanSensorFault fault;
};

struct PlanCheck {
  std::string id;  // unique in the plan; history check ids derive from it
  CheckKind kind = CheckKind::kStepError;
  std::string artefact_id, scan_id;
  // step_error: the steps (level names of the certificate) to check; "all" in the file is
  // expanded to every step of the certificate, in certificate order.
  std::vector<std::string> steps;
  // The MPE in mm, or for linearity in % of full scale (mpe_is_percent).
  double mpe = 0.0;
  bool mpe_is_percent = false;
  ToleranceZone tolerance;  // mpe_tolerance_zone(kind, mpe), same unit as mpe
  DecisionRule decision_rule = DecisionRule::kGuardBanded;  // the check's, else the plan's
  std::string mpe_source;  // where the MPE comes from (free text, may be empty)
  // The ids this check writes into the history: "<id>.<step>" per step for step_error, "<id>"
  // for every other kind.
  [[nodiscard]] std::vector<std::string> history_check_ids() const;
};

struct VerificationPlan {
  std::string schema = "tracemet.verification_plan/1";
  std::string id;
  std::string description;
  std::string path;  // the plan file
  DecisionRule decision_rule = DecisionRule::kGuardBanded;
  std::vector<PlanArtefact> artefacts;  // sorted by id
  std::vector<PlanScan> scans;          // sorted by id
  std::vector<PlanCheck> checks;        // in file order
  [[nodiscard]] const PlanArtefact& artefact(const std::string& id) const;
  [[nodiscard]] const PlanScan& scan(const std::string& id) const;
};

struct PlanReadOptions {
  // The simulator's preset names (acquire/sim preset_names()); a simulated scan's `preset`
  // must be one of them. Empty: preset names are not checked here (the simulator will).
  std::vector<std::string> known_sensor_presets;
};

// Strict reader of a plan object; relative paths are taken relative to the directory of
// `plan_path`, which also names the plan in errors.
[[nodiscard]] VerificationPlan verification_plan_from_json(const Json& json,
                                                           const std::string& plan_path,
                                                           const PlanReadOptions& options = {});
// Reads a plan file: IoError if it cannot be read, InputError as above.
[[nodiscard]] VerificationPlan read_verification_plan(const std::string& path,
                                                      const PlanReadOptions& options = {});

}  // namespace tracemet
