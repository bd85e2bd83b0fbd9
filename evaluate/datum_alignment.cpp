#include "evaluate/datum_alignment.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/error.h"

namespace tracemet {
namespace {

constexpr const char* kDatumsSchema = "tracemet.datums/1";
constexpr std::array<const char*, 3> kRoles = {"primary", "secondary", "tertiary"};

std::string number_text(double v) {
  std::ostringstream s;
  s.precision(4);
  s << v;
  return s.str();
}

DatumScanSelection selection_from_json(JsonObjectReader r) {
  DatumScanSelection s;
  if (r.has("box_mm")) {
    JsonObjectReader b = r.object("box_mm");
    const Eigen::Vector3d lo = b.vector3("min"), hi = b.vector3("max");
    b.finish();
    if ((lo.array() > hi.array()).any())
      throw InputError(r.where("box_mm") + ": min must not exceed max in any coordinate");
    s.box_mm = Eigen::AlignedBox3d(lo, hi);
  }
  if (r.has("sphere_mm")) {
    JsonObjectReader b = r.object("sphere_mm");
    DatumScanSelection::Sphere sphere;
    sphere.centre_mm = b.vector3("centre");
    sphere.radius_mm = b.number("radius");
    b.finish();
    if (!(sphere.radius_mm > 0))
      throw InputError(r.where("sphere_mm") + ".radius: must be > 0");
    s.sphere_mm = sphere;
  }
  if (r.has("within_mm")) {
    s.within_mm = r.number("within_mm");
    if (!(*s.within_mm > 0)) throw InputError(r.where("within_mm") + ": must be > 0");
  }
  r.finish();
  if (!s.box_mm && !s.sphere_mm && !s.within_mm)
    throw InputError(r.where() +
                     ": selects nothing: give at least one of box_mm, sphere_mm, within_mm");
  return s;
}

DatumCadFeature cad_feature_from_json(JsonObjectReader r, const std::string& label) {
  DatumCadFeature f;
  if (r.has("region") == r.has("plane"))
    throw InputError(r.where() + ": give exactly one of 'region' (a CAD file's stem) and "
                                 "'plane' ({point_mm, normal})");
  if (r.has("region")) {
    f.region = r.string("region");
    if (f.region.empty()) throw InputError(r.where("region") + ": must not be empty");
  } else {
    JsonObjectReader p = r.object("plane");
    NominalDatumPlane plane;
    plane.name = label;
    plane.point_mm = p.vector3("point_mm");
    const Eigen::Vector3d n = p.vector3("normal");
    p.finish();
    if (!(n.norm() > 1e-12)) throw InputError(p.where("normal") + ": must not be zero");
    plane.normal = n.normalized();
    f.plane = plane;
  }
  r.finish();
  return f;
}

std::string feature_text(const DatumCadFeature& f) {
  return f.plane ? std::string("plane") : "region '" + f.region + "'";
}

std::string datum_where(const DatumSet& set, int k) {
  return set.source + ": " + kRoles[k] + " (datum '" + set.datums[k].label + "')";
}

// The plane of a planar CAD region: area-weighted normal and centroid of its triangles.
NominalDatumPlane region_plane(const TriangleMesh& cad, const CadRegions& regions, int region,
                               const std::string& label, const std::string& where,
                               double flatness_mm) {
  Eigen::Vector3d area_normal = Eigen::Vector3d::Zero(), moment = Eigen::Vector3d::Zero();
  double area = 0.0;
  for (std::size_t f = 0; f < cad.faces.size(); ++f) {
    if (regions.face_region[f] != region) continue;
    const auto& t = cad.faces[f];
    const Eigen::Vector3d& a = cad.vertices[t[0]];
    const Eigen::Vector3d& b = cad.vertices[t[1]];
    const Eigen::Vector3d& c = cad.vertices[t[2]];
    const Eigen::Vector3d n2 = (b - a).cross(c - a);  // twice the area along the normal
    area_normal += n2;
    area += 0.5 * n2.norm();
    moment += 0.5 * n2.norm() * (a + b + c) / 3.0;
  }
  if (!(area > 0.0) || !(area_normal.norm() > 1e-12 * area))
    throw InputError(where + ": region '" + regions.names[region] +
                     "' has no area (or its triangles' normals cancel): no datum plane");
  NominalDatumPlane p;
  p.name = label;
  p.normal = area_normal.normalized();
  p.point_mm = moment / area;
  double worst = 0.0;
  for (std::size_t f = 0; f < cad.faces.size(); ++f) {
    if (regions.face_region[f] != region) continue;
    for (int v : cad.faces[f]) worst = std::max(worst, std::abs(p.normal.dot(cad.vertices[v] - p.point_mm)));
  }
  if (worst > flatness_mm)
    throw InputError(where + ": region '" + regions.names[region] +
                     "' is not planar (a vertex lies " + number_text(worst) +
                     " mm off the region's plane, at most " + number_text(flatness_mm) +
                     " mm allowed: DatumAlignmentOptions::region_flatness_mm): give the datum "
                     "as a region of one planar face, or as an explicit 'plane'");
  return p;
}

}  // namespace

DatumSet datum_set_from_json(const Json& json, const std::string& where) {
  JsonObjectReader r(json, where);
  const std::string schema = r.string("schema");
  if (schema != kDatumsSchema)
    throw InputError(r.where("schema") + ": expected \"" + kDatumsSchema + "\", got \"" + schema +
                     "\"");
  DatumSet set;
  set.source = where;
  if (r.has("scan_viewpoint_mm")) set.scan_viewpoint_mm = r.vector3("scan_viewpoint_mm");
  for (int k = 0; k < 3; ++k) {
    JsonObjectReader d = r.object(kRoles[k]);
    DatumSpec& spec = set.datums[k];
    spec.label = d.string("label");
    if (spec.label.empty()) throw InputError(d.where("label") + ": must not be empty");
    spec.cad = cad_feature_from_json(d.object("cad"), spec.label);
    spec.scan = selection_from_json(d.object("scan"));
    d.finish();
  }
  r.finish();
  for (int k = 1; k < 3; ++k)
    for (int j = 0; j < k; ++j)
      if (set.datums[k].label == set.datums[j].label)
        throw InputError(r.where(kRoles[k]) + ".label: '" + set.datums[k].label +
                         "' is also the " + kRoles[j] + " datum's label");
  return set;
}

DatumSet read_datum_set(const std::string& path) {
  return datum_set_from_json(read_json_file(path), path);
}

void DatumAlignmentOptions::validate() const {
  const std::string w = "datum alignment options";
  frame.validate();
  require(std::isfinite(region_flatness_mm) && region_flatness_mm > 0, w,
          "region_flatness_mm must be > 0");
  require(std::isfinite(angle_mismatch_warning_rad) && angle_mismatch_warning_rad > 0, w,
          "angle_mismatch_warning_rad must be > 0");
}

DatumAlignment align_by_datums(const std::vector<Eigen::Vector3d>& scan_points,
                               const TriangleMesh& cad, const CadRegions& regions,
                               const DatumSet& datums,
                               const std::optional<Eigen::Isometry3d>& start_cad_from_scan,
                               const DatumAlignmentOptions& options) {
  options.validate();
  if (regions.face_region.size() != cad.faces.size())
    throw InputError("datum alignment: the region table has " +
                     std::to_string(regions.face_region.size()) + " faces, the mesh " +
                     std::to_string(cad.faces.size()));
  DatumAlignment out;
  DatumAlignmentSummary& s = out.summary;
  DatumFrameOptions frame_options = options.frame;
  if (datums.scan_viewpoint_mm) {
    frame_options.viewpoint_mm = *datums.scan_viewpoint_mm;
    s.orientation = "scan_viewpoint_mm";
  } else if (start_cad_from_scan) {
    s.orientation = "start pose";
  } else {
    throw InputError(datums.source +
                     ": scan_viewpoint_mm: missing, and there is no start pose (--init): the "
                     "outward side of the scanned datum planes is unknown (give the sensor "
                     "position in scan coordinates, or a rough start pose)");
  }

  // Nominal planes in the CAD and their frame.
  std::array<NominalDatumPlane, 3> nominal;
  for (int k = 0; k < 3; ++k) {
    const DatumSpec& spec = datums.datums[k];
    const std::string where = datum_where(datums, k) + ": cad";
    if (spec.cad.plane) {
      nominal[k] = *spec.cad.plane;
    } else {
      const auto it = std::find(regions.names.begin(), regions.names.end(), spec.cad.region);
      if (it == regions.names.end()) {
        std::string known;
        for (const std::string& n : regions.names) known += (known.empty() ? "'" : ", '") + n + "'";
        throw InputError(where + ".region: '" + spec.cad.region +
                         "' is not a CAD region (the regions are the --cad files' stems: " +
                         known + ")");
      }
      nominal[k] = region_plane(cad, regions, static_cast<int>(it - regions.names.begin()),
                                spec.label, where + ".region", options.region_flatness_mm);
    }
  }
  NominalDatumFrame cad_frame;
  try {
    cad_frame = nominal_datum_frame_321(nominal[0], nominal[1], nominal[2], frame_options);
  } catch (const InputError& e) {
    throw InputError(datums.source + ": in the CAD: " + e.what());
  }
  out.cad_from_datum = cad_frame.model_from_datum;
  s.cad_primary_secondary_angle_rad = cad_frame.primary_secondary_angle_rad;
  s.cad_tertiary_angle_rad = cad_frame.tertiary_angle_rad;

  // Scan selections.
  std::array<DatumCloud, 3> clouds;
  for (int k = 0; k < 3; ++k) {
    const DatumSpec& spec = datums.datums[k];
    const DatumScanSelection& sel = spec.scan;
    const std::string where = datum_where(datums, k) + ": scan";
    if (sel.within_mm && !start_cad_from_scan)
      throw InputError(where + ".within_mm: needs a start pose (--init) to place the nominal "
                               "plane in the scan");
    // The nominal plane in scan coordinates (when there is a start pose).
    Eigen::Vector3d n_in_scan = Eigen::Vector3d::Zero(), point_in_scan = Eigen::Vector3d::Zero();
    if (start_cad_from_scan) {
      const Eigen::Isometry3d scan_from_cad = start_cad_from_scan->inverse();
      n_in_scan = scan_from_cad.linear() * nominal[k].normal;
      point_in_scan = scan_from_cad * nominal[k].point_mm;
    }
    DatumCloud& c = clouds[k];
    c.name = spec.label;
    if (!datums.scan_viewpoint_mm) c.outward_hint = n_in_scan;
    for (const Eigen::Vector3d& p : scan_points) {
      if (!p.allFinite()) continue;
      if (sel.box_mm && !sel.box_mm->contains(p)) continue;
      if (sel.sphere_mm && (p - sel.sphere_mm->centre_mm).norm() > sel.sphere_mm->radius_mm)
        continue;
      if (sel.within_mm && std::abs(n_in_scan.dot(p - point_in_scan)) > *sel.within_mm) continue;
      c.points.push_back(p);
    }
    if (c.points.size() < frame_options.min_points)
      throw InputError(where + ": selects " + std::to_string(c.points.size()) +
                       " scan points, at least " + std::to_string(frame_options.min_points) +
                       " are needed (check the selection against the scan's coordinates)");
    DatumFeatureSummary f;
    f.role = kRoles[k];
    f.label = spec.label;
    f.cad_feature = feature_text(spec.cad);
    f.nominal = nominal[k];
    f.selected_points = c.points.size();
    s.features.push_back(f);
  }
  DatumFrame scan_frame;
  try {
    scan_frame = fit_datum_frame_321(clouds[0], clouds[1], clouds[2], frame_options);
  } catch (const InputError& e) {
    throw InputError(datums.source + ": in the scan: " + e.what());
  } catch (const NumericalError& e) {
    throw NumericalError(datums.source + ": in the scan: " + e.what());
  }
  s.scan_frame = scan_frame.summary;
  out.scan_from_datum = scan_frame.cloud_from_datum;

  UncertainTransform cad_from_datum;
  cad_from_datum.value = out.cad_from_datum;
  out.cad_from_scan = compose(cad_from_datum, inverse(out.scan_from_datum));

  for (const std::string& w : s.scan_frame.warnings) s.warnings.push_back(w);
  const double mismatch =
      std::max(std::abs(s.scan_frame.primary_secondary_angle_rad - s.cad_primary_secondary_angle_rad),
               std::abs(s.scan_frame.tertiary_angle_rad - s.cad_tertiary_angle_rad));
  if (mismatch > options.angle_mismatch_warning_rad)
    s.warnings.push_back(datums.source + ": the angles between the datums differ by " +
                         number_text(mismatch) +
                         " rad between CAD and scan: a selection may hold the wrong feature, or "
                         "the part's datum features are out of angle");
  if (start_cad_from_scan) {
    // The start and the datums should agree roughly: a flipped normal turns the frame over.
    const Vector6d d = pose_difference(out.cad_from_scan.value, *start_cad_from_scan);
    if (d.head<3>().norm() > 0.5)
      s.warnings.push_back(datums.source + ": the datum alignment is rotated by " +
                           number_text(d.head<3>().norm()) +
                           " rad from the start pose (check scan_viewpoint_mm and the selections)");
  }
  s.status = "ok";
  return out;
}

Json to_json(const DatumSet& set) {
  Json j = {{"schema", kDatumsSchema}};
  j["scan_viewpoint_mm"] = set.scan_viewpoint_mm ? to_json(*set.scan_viewpoint_mm) : Json(nullptr);
  for (int k = 0; k < 3; ++k) {
    const DatumSpec& d = set.datums[k];
    Json cad = d.cad.plane ? Json{{"plane",
                                   {{"point_mm", to_json(d.cad.plane->point_mm)},
                                    {"normal", to_json(d.cad.plane->normal)}}}}
                           : Json{{"region", d.cad.region}};
    Json scan = Json::object();
    if (d.scan.box_mm)
      scan["box_mm"] = {{"min", to_json(Eigen::Vector3d(d.scan.box_mm->min()))},
                        {"max", to_json(Eigen::Vector3d(d.scan.box_mm->max()))}};
    if (d.scan.sphere_mm)
      scan["sphere_mm"] = {{"centre", to_json(d.scan.sphere_mm->centre_mm)},
                           {"radius", d.scan.sphere_mm->radius_mm}};
    if (d.scan.within_mm) scan["within_mm"] = *d.scan.within_mm;
    j[kRoles[k]] = {{"label", d.label}, {"cad", cad}, {"scan", scan}};
  }
  return j;
}

Json to_json(const DatumAlignmentOptions& o) {
  return {{"frame", to_json(o.frame)},
          {"region_flatness_mm", o.region_flatness_mm},
          {"angle_mismatch_warning_rad", o.angle_mismatch_warning_rad}};
}

Json to_json(const DatumAlignmentSummary& s) {
  Json features = Json::array();
  const Json fits = to_json(s.scan_frame).at("planes");
  for (std::size_t k = 0; k < s.features.size(); ++k) {
    const DatumFeatureSummary& f = s.features[k];
    const Json fit = k < fits.size() ? fits.at(k) : Json(nullptr);
    features.push_back({{"role", f.role},
                        {"label", f.label},
                        {"cad_feature", f.cad_feature},
                        {"nominal_point_mm", to_json(f.nominal.point_mm)},
                        {"nominal_normal", to_json(f.nominal.normal)},
                        {"selected_points", f.selected_points},
                        {"scan_fit", fit}});
  }
  return {{"status", s.status},
          {"orientation", s.orientation},
          {"features", features},
          {"scan_primary_secondary_angle_rad", s.scan_frame.primary_secondary_angle_rad},
          {"scan_tertiary_angle_rad", s.scan_frame.tertiary_angle_rad},
          {"cad_primary_secondary_angle_rad", s.cad_primary_secondary_angle_rad},
          {"cad_tertiary_angle_rad", s.cad_tertiary_angle_rad},
          {"warnings", s.warnings}};
}

}  // namespace tracemet
