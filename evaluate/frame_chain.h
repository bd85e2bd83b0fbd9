// Master-piece frame chain (seed 001 §4.2, eq 16-23): production elements in the part frame
// without robot data. docs/frame_chain.md has the frames and a figure-free derivation.
//
// A robot presents the part to the laser-triangulation sensor (LTS) at robot positions
// i = 0, 1, ...; at each position the sensor scans one element, whose frame lts_from_element(i)
// comes from its cloud (evaluate/datum_frame.h). Position 0 scans the element that materialises
// the part frame. On a master piece a CMM has certified part_from_element(N) for every element.
// The robot's absolute pose errors cancel when the production part is scanned at the same robot
// positions (seed 001 eq 21 = eq 22); only its repeatability remains. In tracemet's names, with
// M = master, P = production, C(N) = the master's certified part_from_element(N), element N seen at
// position i, element 0 at position 0:
//   lts_from_part_master(0) = lts_from_element_M(0) · C(0)⁻¹
//   lts_from_part_prod(0)   = lts_from_element_P(0) · C(0)⁻¹   (the production part frame is
//                             defined by its element 0 exactly as the master's: this is the datum)
//   part_from_lts(i)        = lts_from_part_prod(0)⁻¹ · lts_from_part_master(0) · C(N)
//                             · lts_from_element_M(i)⁻¹                        [· R(i), below]
//   part_from_element_prod(i) = part_from_lts(i) · lts_from_element_P(i)        (seed 001 eq 23)
// part_from_lts(i) maps a production point measured at position i into the part frame.
//
// Covariances (parametrisation of evaluate/uncertain_transform.h: rotation vector
// left-multiplied, translation of the origin in mm): first order, composing the 6×6 covariances
// of the independent inputs through the product with its exact Jacobians
//   C = A·B:  δ_C = [[I, 0], [−[R_A t_B]×, I]] δ_A  +  [[R_A, 0], [0, R_A]] δ_B
//   D = A⁻¹:  δ_D = [[−R_Aᵀ, 0], [−R_Aᵀ [t_A]×, −R_Aᵀ]] δ_A
// summed over every place an input appears (at position 0 the element's own terms cancel and
// part_from_element_prod(0) = C(0) with C(0)'s covariance). The inputs: each scan's
// lts_from_element (its fit covariance plus the robot repeatability of that visit, see
// FrameChainOptions) and each certified C(N). R(i) is the production visit's repeatability: the
// production part at position i is displaced from where the master was by a rigid motion of
// that covariance, which the mapped cloud carries (it does not enter part_from_element_prod,
// whose lts_from_element_P(i) already carries it). Results of different elements are correlated
// through the position-0 terms; each element's covariance is its marginal.
//
// Errors: InputError for invalid options; a master part with duplicate, empty or unknown element
// ids; scans at a negative or repeated robot position; no scan at robot position 0 in the master
// or the production set; a production position that the master does not have or whose element
// id differs from the master's at that position; rotations that are not orthonormal
// (FrameChainOptions::rotation_tolerance) or are reflections; non-finite, asymmetric or
// indefinite covariances. A master position without a production scan is skipped with a warning.
#pragma once

#include <string>
#include <vector>

#include "core/json_reader.h"
#include "evaluate/uncertain_transform.h"

namespace tracemet {

// The CMM's frame of one element of the master piece: part_from_element with its covariance.
struct CertifiedElementFrame {
  std::string element_id;
  UncertainTransform part_from_element;
};

// A master piece measured on a CMM (schema "tracemet.master_part/1", docs/frame_chain.md).
struct MasterPart {
  std::string schema = "tracemet.master_part/1";
  std::string id;           // copied into results
  std::string measured_by;  // CMM lab / machine
  std::string date;
  std::string note;  // optional: "simulated", "example"
  std::vector<CertifiedElementFrame> elements;
  // The element with this id, or nullptr.
  [[nodiscard]] const CertifiedElementFrame* find(const std::string& element_id) const;
};

// Strict reader (lib/core/json_reader.h); `where` names the document in errors
// ("master.json: elements[2].rotation: the rotation is not orthonormal ...").
[[nodiscard]] MasterPart master_part_from_json(const Json& json, const std::string& where);
[[nodiscard]] MasterPart read_master_part(const std::string& path);  // IoError / InputError
[[nodiscard]] Json to_json(const MasterPart& master);

// One scan: the element seen at a robot position and its frame in the LTS (from its cloud).
struct ElementScan {
  int robot_position = 0;  // i >= 0; 0 = the element that materialises the part frame
  std::string element_id;
  UncertainTransform lts_from_element;  // covariance: the cloud fit's (DatumFrame)
};

struct FrameChainOptions {
  // Robot repeatability seen at the element, 1σ per axis, added to every visit (master and
  // production): between two visits of one robot position the scanned element's pose in the
  // LTS differs by a rotation about the LTS axes through the element origin (rad) and a
  // translation of the element origin (mm), i.e. a perturbation of lts_from_element in the
  // parametrisation above. 0 = not known (a summary warning says the covariances then omit it).
  double repeatability_rotation_rad = 0.0;    // >= 0
  double repeatability_translation_mm = 0.0;  // >= 0
  // Largest accepted entry of |RᵀR − I| of an input rotation (computed in-process rotations are
  // orthonormal to ~1e-15; master_part_from_json re-orthonormalises what it reads). In (0, 1e-3].
  double rotation_tolerance = 1e-9;
  void validate() const;  // InputError "frame chain options: <field> ..."
};

struct ChainedElement {
  int robot_position = 0;
  std::string element_id;
  // The production element in the production part frame (seed 001 eq 23).
  UncertainTransform part_from_element;
  // Maps production points measured at this robot position (LTS frame) into the part frame.
  UncertainTransform part_from_lts;
};

struct FrameChainSummary {
  std::string status = "not run";  // "ok" when returned
  std::string master_id;
  std::string part_frame_element;     // the element at robot position 0
  std::size_t positions_chained = 0;  // production positions with a result
  std::vector<std::string> warnings;  // skipped master positions, repeatability not given
};

struct FrameChainResult {
  std::vector<ChainedElement> elements;  // by robot position, ascending
  FrameChainSummary summary;
};

[[nodiscard]] FrameChainResult chain_production_elements(
    const MasterPart& master, const std::vector<ElementScan>& master_scans,
    const std::vector<ElementScan>& production_scans, const FrameChainOptions& options = {});

[[nodiscard]] Json to_json(const FrameChainOptions& options);
[[nodiscard]] Json to_json(const FrameChainResult& result);

}  // namespace tracemet
