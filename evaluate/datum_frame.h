// 3-2-1 datum frame of an element from three (roughly) orthogonal planar features, each given
// as its own point cloud (segmented by the caller), with the frame's 6×6 covariance.
//
//   primary plane   → z axis = its unit normal n₁
//   secondary plane → x axis = its normal n₂ projected onto the primary plane, normalised
//   (y = z × x, so the frame is right-handed whatever the tertiary normal's sign)
//   tertiary plane  → origin = the point common to the three planes (solves nₖ·p = nₖ·mₖ)
// Every normal is oriented towards `DatumFrameOptions::viewpoint_mm` (the sensor origin in the
// cloud's frame): a surface the sensor sees has its outward normal facing the sensor, so this is
// the outward (material-to-air) normal, the same on the CMM and in every scan. A datum with an
// `outward_hint` is oriented along that direction instead (e.g. the CAD's outward normal moved
// into the scan by a rough pose, evaluate/datum_alignment.h).
//
// nominal_datum_frame_321 builds the same frame from three exact planes (a CAD model's datum
// features), with the same checks, so that a scan's datum frame and the model's correspond.
//
// Each plane is fitted robustly by evaluate/parallel_planes.h with one level (Tukey IRLS by
// default; the plain least-squares fit is the TLS fit of geometry/plane.h). Plane covariance,
// first order with the converged weights wᵢ held fixed, only the normal component εᵢ of each
// point's error mattering to first order, εᵢ independent with variance σ̂²:
//   δn = −Σ wᵢ A dᵢ εᵢ,   δ(offset at the weighted centroid m) = Σ wᵢ εᵢ / W,
//   dᵢ = pᵢ − m, W = Σ wᵢ, A = Σ_{e=2,3} v_e v_eᵀ/(λ_e − λ₁) (parallel_planes.h),
// σ̂ = 1.4826·MAD of the residuals for a robust loss (the robust scale of the last IRLS step;
// consistent for normal noise, insensitive to outliers), σ̂² = Σ rᵢ²/(N − 3) for the least-squares
// fit. Per plane the three parameters are (α, β, δ): the normal's tilt towards two tangent
// directions (rad) and the offset along the normal at m (mm). The frame covariance is
// J·blockdiag(C₁, C₂, C₃)·Jᵀ with J the 6×9 Jacobian of the frame (parametrised as in
// evaluate/uncertain_transform.h) by the nine plane parameters, by central differences (steps
// jacobian_step_rad / jacobian_step_mm). For Tukey with c = 4.685 and normal noise, holding the
// weights fixed underestimates the variance by ~4 % (E[w²]/E[w]² = 1.015 against the
// M-estimator's 1.053).
//
// Errors: InputError naming the datum for invalid options, too few points, or two datums whose
// normals are nearly parallel (or a tertiary normal nearly in the span of the other two, so that
// the three planes do not meet in one point); NumericalError naming the datum when its plane fit
// is degenerate (collinear points, a strip too narrow for its scatter).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "core/json_reader.h"
#include "evaluate/parallel_planes.h"
#include "evaluate/uncertain_transform.h"
#include "geometry/plane.h"

namespace tracemet {

// One datum feature: its name (in errors and the summary: "A", "flange face") and its points,
// mm, in the frame of the cloud (e.g. lts).
struct DatumCloud {
  std::string name;
  std::vector<Eigen::Vector3d> points;
  // When set (need not be unit, must not be zero): the normal is oriented so that
  // n·outward_hint > 0, instead of towards DatumFrameOptions::viewpoint_mm.
  std::optional<Eigen::Vector3d> outward_hint;
};

// An exact datum plane of a model: a point on it (mm) and its outward unit normal.
struct NominalDatumPlane {
  std::string name;
  Eigen::Vector3d point_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
};

struct DatumFrameOptions {
  ParallelPlanesOptions plane_fit;  // robust fit of each datum plane (Tukey by default)
  // Normals point towards this point (sensor origin in the cloud's frame), mm.
  Eigen::Vector3d viewpoint_mm = Eigen::Vector3d::Zero();
  std::size_t min_points = 30;  // per datum, >= 3
  // Smallest accepted angle between two datum normals, and between the tertiary normal and the
  // plane of the primary and secondary normals, rad, in (0, π/2]. 15° by default.
  double min_angle_rad = 0.2617993877991494;
  double jacobian_step_rad = 1e-7;  // central-difference steps of the covariance Jacobian, > 0
  double jacobian_step_mm = 1e-7;
  void validate() const;  // InputError "datum frame options: <field> ..."
};

struct DatumPlaneFit {
  std::string name;
  std::string role;                                    // "primary", "secondary", "tertiary"
  Plane plane;                                         // n·p + d = 0, n towards the viewpoint
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  // weighted, mm
  // Covariance of (α, β, δ) above; tangent_x, tangent_y = the directions of α, β.
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  Eigen::Vector3d tangent_x = Eigen::Vector3d::UnitX(), tangent_y = Eigen::Vector3d::UnitY();
  double sigma_mm = 0.0;  // σ̂
  double rms_mm = 0.0;    // RMS residual of all points
  std::size_t points = 0, rejected = 0;
  std::string termination;  // of the IRLS fit
};

struct DatumFrameSummary {
  std::string status = "not run";            // "ok" when returned
  std::vector<DatumPlaneFit> planes;         // primary, secondary, tertiary
  double primary_secondary_angle_rad = 0.0;  // angle between n₁ and n₂ (folded to [0, π/2])
  double tertiary_angle_rad = 0.0;           // between n₃ and the plane of n₁, n₂
  std::vector<std::string> warnings;         // e.g. a plane fit that did not converge
};

struct DatumFrame {
  UncertainTransform cloud_from_datum;  // e.g. lts_from_element when the clouds are in lts
  DatumFrameSummary summary;
};

[[nodiscard]] DatumFrame fit_datum_frame_321(const DatumCloud& primary, const DatumCloud& secondary,
                                             const DatumCloud& tertiary,
                                             const DatumFrameOptions& options = {});

// The 3-2-1 frame of three nominal planes (model_from_datum, no covariance), built as
// fit_datum_frame_321 builds it from fitted planes. Only `min_angle_rad` of the options is
// used. InputError naming the datums for a non-finite point, a normal that is not unit
// (within 1e-6) or a degenerate datum system (as fit_datum_frame_321).
struct NominalDatumFrame {
  Eigen::Isometry3d model_from_datum = Eigen::Isometry3d::Identity();
  double primary_secondary_angle_rad = 0.0;  // as in DatumFrameSummary
  double tertiary_angle_rad = 0.0;
};
[[nodiscard]] NominalDatumFrame nominal_datum_frame_321(const NominalDatumPlane& primary,
                                                        const NominalDatumPlane& secondary,
                                                        const NominalDatumPlane& tertiary,
                                                        const DatumFrameOptions& options = {});

[[nodiscard]] Json to_json(const DatumFrameOptions& options);
[[nodiscard]] Json to_json(const DatumFrameSummary& summary);

}  // namespace tracemet
