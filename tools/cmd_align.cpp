// tracemet align: a scan against its CAD model (evaluate/align.h, evaluate/deviation.h).
//   align CLOUD --cad MESH[,MESH...] [--init POSE.json] --out RESULT.json
//       [--datums DATUMS.json [--alignment best-fit|datums]]
//       [--deviation-map MAP.png] [--cloud-units U] [--cad-units U] [--tolerance-mm T]
//       [--decision-rule R] [--loss L] [--trim F] [--max-distance-mm D] [--threads N]
// Several CAD files are the named regions of one model (named by their file stems). --init is a
// pose file or an earlier RESULT.json; --datums gives a 3-2-1 alignment
// (evaluate/datum_alignment.h), the ICP's start (best-fit) or the final pose (datums).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "core/error.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "core/length_unit.h"
#include "core/sha256.h"
#include "evaluate/align.h"
#include "evaluate/datum_alignment.h"
#include "evaluate/deviation.h"
#include "evaluate/deviation_map.h"
#include "geometry/mesh_topology.h"
#include "io/cloud_io.h"
#include "io/mesh_io.h"
#include "tools/cli_args.h"
#include "tools/commands.h"

namespace tracemet::cli {

namespace {

constexpr const char* kAlignmentSchema = "tracemet.alignment/1.1";
constexpr const char* kPoseConvention =
    "cad_from_scan; covariance of [omega rad, delta_t mm] with R = Exp(omega) R0, "
    "t = t0 + delta_t (docs/frame_chain.md)";

Json pose_json(const UncertainTransform& t) {
  Json j = to_json(t);
  j["convention"] = kPoseConvention;
  return j;
}

// --init: a pose file {rotation, translation_mm[, covariance_rad_mm]}, or the result of an
// earlier `tracemet align` (its cad_from_scan). Only the pose is used (a start).
Eigen::Isometry3d read_start_pose(const std::string& path) {
  const Json j = read_json_file(path);
  const std::string schema = schema_of(j);
  if (schema.empty()) return uncertain_transform_from_json(j, path, false).value;
  if (schema != "tracemet.alignment/1" && schema != kAlignmentSchema)
    throw InputError(path + ": schema: \"" + schema +
                     "\" is neither a pose file nor a tracemet.alignment result");
  const std::string where = path + ": cad_from_scan";
  if (!j.contains("cad_from_scan")) throw InputError(where + ": required field is missing");
  Json pose = j.at("cad_from_scan");
  if (pose.is_object() && pose.contains("convention")) {
    // What `tracemet align` writes beside the matrices: it must be this convention.
    if (!pose.at("convention").is_string() ||
        pose.at("convention").get<std::string>() != kPoseConvention)
      throw InputError(where + ".convention: expected \"" + kPoseConvention + "\", got " +
                       pose.at("convention").dump());
    pose.erase("convention");
  }
  return uncertain_transform_from_json(pose, where, false).value;
}

enum class AlignmentMode { kBestFit, kDatums };

AlignmentMode parse_alignment_mode(const std::string& cmd, const std::string& value) {
  if (value == "best-fit") return AlignmentMode::kBestFit;
  if (value == "datums") return AlignmentMode::kDatums;
  throw UsageError(cmd + ": --alignment: expected best-fit or datums, got '" + value + "'");
}

}  // namespace

int run_align(const std::vector<std::string>& args) {
  const std::string cmd = "align";
  const ParsedArgs a = parse_args(
      cmd, args,
      {"--cad", "--init", "--out", "--deviation-map", "--cloud-units", "--cad-units",
       "--tolerance-mm", "--decision-rule", "--loss", "--trim", "--max-distance-mm", "--threads",
       "--datums", "--alignment"});
  if (a.positional.size() != 1)
    throw UsageError(cmd + ": expected one CLOUD argument, got " +
                     std::to_string(a.positional.size()));
  const std::string cloud_path = a.positional[0];
  const std::vector<std::string> cad_paths = split_commas(a.require(cmd, "--cad"));
  const std::string out = a.require(cmd, "--out");
  const std::optional<std::string> init_path = a.get("--init");
  const std::optional<std::string> map_path = a.get("--deviation-map");
  const std::optional<std::string> datums_path = a.get("--datums");
  const AlignmentMode mode = parse_alignment_mode(cmd, a.get("--alignment").value_or("best-fit"));
  if (mode == AlignmentMode::kDatums && !datums_path)
    throw UsageError(cmd + ": --alignment datums needs --datums DATUMS.json");
  std::vector<std::string> inputs = cad_paths;
  inputs.push_back(cloud_path);
  if (init_path) inputs.push_back(*init_path);
  if (datums_path) inputs.push_back(*datums_path);
  check_output_path(cmd, out, inputs);
  if (map_path) {
    check_output_path(cmd, *map_path, inputs);
    if (std::filesystem::absolute(*map_path) == std::filesystem::absolute(out))
      throw UsageError(cmd + ": --deviation-map and --out are the same file");
  }

  CloudReadOptions cloud_options;
  if (auto u = a.get("--cloud-units")) cloud_options.units.unit = parse_length_unit(*u, cmd + ": --cloud-units");
  MeshReadOptions mesh_options;
  if (auto u = a.get("--cad-units")) mesh_options.units.unit = parse_length_unit(*u, cmd + ": --cad-units");
  IcpOptions icp;
  if (auto l = a.get("--loss")) icp.loss = parse_robust_loss(*l, cmd + ": --loss");
  if (auto t = a.get("--trim")) icp.trim_fraction = parse_number(cmd, "--trim", *t, 0.0, 0.49);
  if (auto d = a.get("--max-distance-mm"))
    icp.max_distance_mm = parse_number(cmd, "--max-distance-mm", *d, 1e-9, 1e9);
  if (auto n = a.get("--threads"))
    icp.threads = static_cast<int>(parse_unsigned(cmd, "--threads", *n));
  DeviationOptions deviation;
  if (auto t = a.get("--tolerance-mm"))
    deviation.tolerance = ToleranceZone::symmetric(parse_number(cmd, "--tolerance-mm", *t, 1e-9, 1e6));
  if (auto r = a.get("--decision-rule"))
    deviation.decision_rule = parse_decision_rule(*r, cmd + ": --decision-rule");
  // Points the ICP does not match are not part of the deviations either (they are counted as
  // unmatched), so that a stray point cannot set the extremes and the verdict.
  deviation.max_distance_mm = icp.max_distance_mm;

  // The datums file first: its mistakes are found before the heavy reading.
  const std::optional<DatumSet> datum_set =
      datums_path ? std::optional<DatumSet>(read_datum_set(*datums_path)) : std::nullopt;

  // Inputs: the cloud, the CAD regions joined into one mesh.
  CloudSummary cloud_summary;
  const PointCloud cloud = read_cloud(cloud_path, cloud_options, &cloud_summary);
  TriangleMesh cad_mesh;
  CadRegions regions;
  Json cad_files = Json::array();
  // Warnings go to stderr as they arise (a later error must not hide a unit mistake that
  // explains it) and into the result.
  std::vector<std::string> warnings;
  auto warn = [&warnings](const std::vector<std::string>& ws) {
    for (const std::string& w : ws) {
      std::fprintf(stderr, "warning: %s\n", w.c_str());
      warnings.push_back(w);
    }
  };
  warn(cloud_summary.warnings);
  for (const std::string& path : cad_paths) {
    MeshSummary summary;
    const TriangleMesh part = read_mesh(path, mesh_options, &summary);
    const int base = static_cast<int>(cad_mesh.vertices.size());
    cad_mesh.vertices.insert(cad_mesh.vertices.end(), part.vertices.begin(), part.vertices.end());
    for (const auto& f : part.faces) {
      cad_mesh.faces.push_back({f[0] + base, f[1] + base, f[2] + base});
      regions.face_region.push_back(static_cast<int>(regions.names.size()));
    }
    regions.names.push_back(std::filesystem::path(path).stem().string());
    warn(summary.warnings);
    cad_files.push_back({{"file", path},
                         {"sha256", sha256_file_hex(path)},
                         {"region", regions.names.back()},
                         {"summary", to_json(summary)}});
  }
  // The whole model, welded: CAD exports split vertices at hard edges and region files meet at
  // seams, and both orientation checks and the pseudo-normals of the signs need shared edges.
  const std::size_t welded = merge_identical_vertices(cad_mesh);
  const MeshTopology topology = analyse_mesh_topology(cad_mesh);
  // Signed deviations need outward normals: refuse a model whose faces disagree with their
  // neighbours (there is no one "outside") or that is wound inward; open or non-manifold
  // models were warned about by the reader (distances stay defined, the sign is that of the
  // nearest face).
  const std::string model = cad_paths.size() == 1 ? cad_paths.front() : "the CAD model";
  if (topology.inconsistently_oriented_edges > 0)
    throw InputError(model + ": " + std::to_string(topology.inconsistently_oriented_edges) +
                     " edges are shared by faces wound in opposite directions: the mesh has "
                     "no consistent outside, so signed deviations are undefined (re-orient "
                     "the faces in the CAD export)");
  if (topology.closed() && topology.signed_volume_mm3 < 0.0)
    throw InputError(model + ": the closed mesh is wound inward (negative volume " +
                     std::to_string(topology.signed_volume_mm3) +
                     " mm^3): its normals point into the material, so every deviation sign "
                     "would be reversed (flip the faces in the CAD export)");
  if (auto w = scale_mismatch_warning(largest_extent(cloud.xyz), largest_extent(cad_mesh.vertices)))
    warn({*w});
  const MeshDistance cad(cad_mesh);

  // Start: the given pose, the datums, or the principal axes with their flips; with
  // --alignment datums the datum frame is the final pose (no ICP).
  const std::optional<Eigen::Isometry3d> init =
      init_path ? std::optional<Eigen::Isometry3d>(read_start_pose(*init_path)) : std::nullopt;
  std::optional<DatumAlignment> datum_alignment;
  DatumAlignmentOptions datum_options;
  if (datum_set) {
    datum_alignment = align_by_datums(cloud.xyz, cad_mesh, regions, *datum_set, init, datum_options);
    warn(datum_alignment->summary.warnings);
  }
  Json coarse_json = nullptr;
  std::string start_source;
  Eigen::Isometry3d start = Eigen::Isometry3d::Identity();
  if (datum_alignment) {
    start = datum_alignment->cad_from_scan.value;
    start_source = "datums";
  } else if (init) {
    start = *init;
    start_source = "init";
  } else {
    const CoarseAlignment coarse = coarse_align_principal_axes(cloud.xyz, cad, icp);
    start = coarse.cad_from_scan;
    start_source = "principal axes";
    coarse_json = {{"method", "principal axes, 4 flips"},
                   {"chosen_flip", coarse.chosen},
                   {"candidate_p90_distance_mm", coarse.candidate_score_mm},
                   {"warnings", coarse.warnings}};
    warn(coarse.warnings);
  }
  // The final pose, its covariance about a centre (analyse_deviations' convention) and the
  // convention's form (rotation about the scan origin).
  std::optional<IcpResult> icp_result;
  Eigen::Isometry3d cad_from_scan = start;
  Matrix6d pose_covariance = Matrix6d::Zero();
  Eigen::Vector3d pose_centre_mm = Eigen::Vector3d::Zero();
  UncertainTransform cad_from_scan_uncertain;
  if (mode == AlignmentMode::kBestFit) {
    icp_result = align_icp(cloud.xyz, cad, start, icp);
    warn(icp_result->summary.warnings);
    if (!icp_result->summary.covariance.allFinite())
      throw NumericalError(cmd + ": the alignment leaves the pose undetermined in " +
                           std::to_string(icp_result->summary.weak_directions.size()) +
                           " direction(s) (the scanned surface slides along the CAD): "
                           "deviations would depend on an arbitrary pose; scan more of the part");
    cad_from_scan = icp_result->cad_from_scan;
    pose_covariance = icp_result->summary.covariance;
    pose_centre_mm = icp_result->summary.covariance_centre_mm;
    cad_from_scan_uncertain = to_uncertain_transform(*icp_result);
  } else {
    // The datum reference frame: its covariance (rotation about the scan origin, i.e. about
    // the point the scan origin maps to in the CAD) is the deviations' pose term.
    cad_from_scan_uncertain = datum_alignment->cad_from_scan;
    cad_from_scan = cad_from_scan_uncertain.value;
    pose_covariance = cad_from_scan_uncertain.covariance;
    pose_centre_mm = cad_from_scan.translation();
  }

  // Deviations in the CAD frame, with the points' covariances rotated along.
  std::vector<Eigen::Vector3d> in_cad;
  in_cad.reserve(cloud.size());
  for (const auto& p : cloud.xyz) in_cad.push_back(cad_from_scan * p);
  std::vector<Eigen::Matrix3d> cov_in_cad;
  const Eigen::Matrix3d R = cad_from_scan.linear();
  // The total covariance (with the calibration terms) when the cloud has it: the guard band
  // of the verdict must not leave out the calibration (docs/formats.md).
  const bool total = !cloud.total_covariance_mm2.empty();
  const std::string point_covariance =
      total ? "total" : (cloud.covariance_mm2.empty() ? "none" : "random");
  for (const auto& c : total ? cloud.total_covariance_mm2 : cloud.covariance_mm2) {
    const Eigen::Matrix3d m = unpack_covariance(c);
    cov_in_cad.push_back(R * m * R.transpose());
  }
  const DeviationResult dev =
      analyse_deviations(in_cad, cov_in_cad, cad, pose_covariance, pose_centre_mm,
                         regions.names.size() > 1 ? &regions : nullptr, deviation);
  warn(dev.warnings);

  // The verdict of the whole inspection: that of the deviations, but never a pass from an
  // alignment that did not converge (the deviations then depend on where ICP stopped).
  std::optional<Verdict> verdict = dev.overall.verdict;
  std::string verdict_reason = verdict ? "deviation extremes against the tolerance" : "";
  if (verdict && icp_result && !icp_result->summary.converged && *verdict == Verdict::kPass) {
    verdict = Verdict::kInconclusive;
    verdict_reason = "the alignment did not converge";
  }
  const Json verdict_json = verdict ? Json{{"value", to_string(*verdict)}, {"reason", verdict_reason}}
                                    : Json(nullptr);

  // Everything is computed before anything is written (no partial output).
  std::string map_png;
  if (map_path) {
    DeviationMapOptions mo;
    if (deviation.tolerance) mo.range_mm = deviation.tolerance->upper;
    mo.title = std::filesystem::path(cloud_path).filename().string() + " against " +
               std::filesystem::path(cad_paths.front()).filename().string();
    map_png = render_deviation_map_png(in_cad, dev.deviation_mm, mo);
  }
  const Json result = {
      {"schema", kAlignmentSchema},
      {"software", std::string("tracemet ") + TRACEMET_VERSION},
      {"cloud", {{"file", cloud_path}, {"sha256", sha256_file_hex(cloud_path)},
                 {"summary", to_json(cloud_summary)}}},
      {"cad", cad_files},
      {"init", init_path ? file_json(*init_path) : Json(nullptr)},
      {"alignment", {{"mode", mode == AlignmentMode::kDatums ? "datums" : "best-fit"},
                     {"start", start_source}}},
      {"datums", datum_alignment ? Json{{"file", *datums_path},
                                        {"sha256", sha256_file_hex(*datums_path)},
                                        {"set", to_json(*datum_set)},
                                        {"options", to_json(datum_options)},
                                        {"summary", to_json(datum_alignment->summary)},
                                        {"cad_from_datum", to_json(UncertainTransform{
                                                               datum_alignment->cad_from_datum,
                                                               Matrix6d::Zero()})},
                                        {"scan_from_datum",
                                         to_json(datum_alignment->scan_from_datum)}}
                                 : Json(nullptr)},
      {"coarse_alignment", coarse_json},
      {"icp", icp_result ? Json{{"options", to_json(icp)},
                                {"summary", to_json(icp_result->summary)}}
                         : Json(nullptr)},
      {"cad_from_scan", pose_json(cad_from_scan_uncertain)},
      {"deviation", to_json(dev)},
      {"point_covariance", point_covariance},
      {"cad_welded_vertices", welded},
      {"verdict", verdict_json},
      {"deviation_map", map_path ? Json(*map_path) : Json(nullptr)},
      {"warnings", warnings}};
  // The map first: if the result cannot be written after it, the map is removed again, so a
  // failed run leaves neither.
  if (map_path) write_file_atomic(*map_path, map_png);
  try {
    write_file_atomic(out, dump_json(result));
  } catch (...) {
    if (map_path) std::filesystem::remove(*map_path);
    throw;
  }

  if (datum_alignment)
    for (const DatumPlaneFit& p : datum_alignment->summary.scan_frame.planes)
      std::printf("datum %-9s %-8s %6zu points (%zu rejected), sigma %.4f mm, RMS %.4f mm\n",
                  p.role.c_str(), p.name.c_str(), p.points, p.rejected, p.sigma_mm, p.rms_mm);
  if (icp_result) {
    const IcpSummary& s = icp_result->summary;
    std::printf("icp: %s after %d iterations, %zu of %zu points used, RMS %.4f mm, sigma %.4f mm\n",
                s.termination.c_str(), s.iterations, s.points_used, s.points, s.rms_mm,
                s.robust_sigma_mm);
  } else {
    std::printf("alignment: the datum reference frame (no ICP)\n");
  }
  const DeviationStatistics& o = dev.overall;
  std::printf("deviation (mm, + outside): mean %+.4f  std %.4f  min %+.4f  max %+.4f  "
              "p5 %+.4f  p50 %+.4f  p95 %+.4f\n",
              o.mean_mm, o.std_mm, o.min_mm, o.max_mm, o.p5_mm, o.p50_mm, o.p95_mm);
  for (const RegionDeviation& r : dev.regions) {
    if (r.statistics)
      std::printf("  region %-16s points %8zu  mean %+.4f  min %+.4f  max %+.4f\n",
                  r.name.c_str(), r.points, r.statistics->mean_mm, r.statistics->min_mm,
                  r.statistics->max_mm);
    else
      std::printf("  region %-16s points %8zu  (no statistics)\n", r.name.c_str(), r.points);
  }
  if (verdict) {
    std::printf("verdict: %s (%s; ±%.4f mm, %s; %.1f %% of the points within)\n",
                to_string(*verdict).c_str(), verdict_reason.c_str(), deviation.tolerance->upper,
                to_string(deviation.decision_rule).c_str(), 100.0 * o.fraction_within_tolerance);
    if (*verdict != Verdict::kPass) return static_cast<int>(ExitCode::kFailure);
  }
  return 0;
}

}  // namespace tracemet::cli
