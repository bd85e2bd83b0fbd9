// 3-2-1 alignment of a scan to its CAD model from named datum features, as in GD&T inspection
// in a datum reference frame (ISO 5459, ASME Y14.5): the primary datum A fixes three degrees of
// freedom (a plane), the secondary B two, the tertiary C the last one.
//
// Each datum names its nominal feature in the CAD (a named region — one of the CAD files, whose
// triangles must be planar — or an explicit plane: point and outward normal, CAD mm) and where
// the feature is in the scan (the points inside an axis-aligned box and/or a sphere in scan
// coordinates and/or within a distance of the nominal plane placed in the scan by a rough start
// pose; all given conditions must hold). The scan selections are fitted by
// fit_datum_frame_321 (robust plane fits with covariances, evaluate/datum_frame.h), the CAD
// planes give the nominal frame by nominal_datum_frame_321, and
//   cad_from_scan = cad_from_datum · datum_from_scan = cad_from_datum · scan_from_datum⁻¹,
// with the covariance of scan_from_datum propagated through the inverse and the product
// (evaluate/uncertain_transform.h; the nominal CAD frame is exact).
//
// The scan normals must point out of the material as the CAD's do: they are oriented towards
// `DatumSet::scan_viewpoint_mm` (the sensor position in scan coordinates) when given, otherwise
// along the CAD normal moved into the scan by the start pose.
//
// Units: mm, rad. Failure modes (InputError, the message starting with DatumSet::source and the
// field): an unknown CAD region, a region whose triangles are not planar or have no area, a
// selection that selects fewer than DatumFrameOptions::min_points scan points, a `within_mm`
// selection or a missing scan_viewpoint_mm without a start pose, datums that are (nearly)
// parallel in the CAD or in the scan; NumericalError (prefixed likewise) when a scan datum's
// plane fit is degenerate.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "core/json_reader.h"
#include "evaluate/datum_frame.h"
#include "evaluate/deviation.h"
#include "evaluate/uncertain_transform.h"
#include "geometry/triangle_mesh.h"

namespace tracemet {

// Where a datum feature is in the scan (scan coordinates, mm): the points that satisfy every
// condition given (at least one).
struct DatumScanSelection {
  struct Sphere {
    Eigen::Vector3d centre_mm = Eigen::Vector3d::Zero();
    double radius_mm = 0.0;
  };
  std::optional<Eigen::AlignedBox3d> box_mm;  // closed box [min, max]
  std::optional<Sphere> sphere_mm;
  // Within this distance of the nominal plane moved into the scan by the start pose (needs a
  // start pose), mm, > 0.
  std::optional<double> within_mm;
};

// The nominal feature in the CAD: exactly one of a region name and an explicit plane.
struct DatumCadFeature {
  std::string region;                      // a named CAD region (the stem of a --cad file)
  std::optional<NominalDatumPlane> plane;  // point and outward unit normal, CAD mm
};

struct DatumSpec {
  std::string label;  // "A", "B", "C" or the drawing's name
  DatumCadFeature cad;
  DatumScanSelection scan;
};

// A datums file (schema "tracemet.datums/1", docs/formats.md).
struct DatumSet {
  std::string source = "datums";         // the file name, first in every error message
  std::array<DatumSpec, 3> datums;       // primary, secondary, tertiary
  std::optional<Eigen::Vector3d> scan_viewpoint_mm;  // sensor position, scan frame
};

// Strict reader: unknown or missing fields, a CAD feature that is both or neither a region and
// a plane, an empty selection, a non-positive radius or distance, a box with min > max, a zero
// normal are InputErrors naming `where` and the field ("datums.json: secondary.scan.box_mm").
[[nodiscard]] DatumSet datum_set_from_json(const Json& json, const std::string& where);
[[nodiscard]] DatumSet read_datum_set(const std::string& path);  // IoError / InputError
[[nodiscard]] Json to_json(const DatumSet& datums);

struct DatumAlignmentOptions {
  // Plane fits, min_points per datum, min_angle_rad between datums (viewpoint_mm is set from
  // DatumSet::scan_viewpoint_mm).
  DatumFrameOptions frame;
  // Largest distance of a CAD region's vertex from the region's plane, mm, > 0 (CAD exports in
  // float STL round coordinates to ~1e-5 of their size).
  double region_flatness_mm = 0.01;
  // A warning when the angles between the datum normals differ between CAD and scan by more
  // than this (the wrong feature selected, or a form error of the part), rad, > 0. 1° default.
  double angle_mismatch_warning_rad = 0.017453292519943295;
  void validate() const;  // InputError "datum alignment options: <field> ..."
};

struct DatumFeatureSummary {
  std::string role, label;
  std::string cad_feature;  // "region 'top'" or "plane"
  NominalDatumPlane nominal;  // CAD frame
  std::size_t selected_points = 0;
  // The fit (residuals, points used and rejected) is DatumAlignmentSummary::scan_frame.planes.
};

struct DatumAlignmentSummary {
  std::string status = "not run";  // "ok" when returned
  std::string orientation;         // what oriented the scan normals: "scan_viewpoint_mm", "start pose"
  std::vector<DatumFeatureSummary> features;  // primary, secondary, tertiary
  DatumFrameSummary scan_frame;                // the plane fits in the scan
  double cad_primary_secondary_angle_rad = 0.0, cad_tertiary_angle_rad = 0.0;
  std::vector<std::string> warnings;
};

struct DatumAlignment {
  UncertainTransform cad_from_scan;    // covariance from the scan datum fits
  UncertainTransform scan_from_datum;  // the scan's datum frame
  Eigen::Isometry3d cad_from_datum = Eigen::Isometry3d::Identity();  // the nominal one
  DatumAlignmentSummary summary;
};

// `cad` with `regions` (names and the region of every face; one region per CAD file),
// `start_cad_from_scan` a rough pose or nullopt.
[[nodiscard]] DatumAlignment align_by_datums(
    const std::vector<Eigen::Vector3d>& scan_points, const TriangleMesh& cad,
    const CadRegions& regions, const DatumSet& datums,
    const std::optional<Eigen::Isometry3d>& start_cad_from_scan,
    const DatumAlignmentOptions& options = {});

[[nodiscard]] Json to_json(const DatumAlignmentOptions& options);
[[nodiscard]] Json to_json(const DatumAlignmentSummary& summary);

}  // namespace tracemet
