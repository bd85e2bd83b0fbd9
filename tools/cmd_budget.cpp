// tracemet budget: the GUM uncertainty budget (and optionally the Monte Carlo result and the
// validation of the GUM by it) of a measurement model written in a file
// (lib/uncertainty/model_file.h, docs/formats.md "Budget model file"), or of one reconstructed
// scan point or the difference and distance of two (--scan CLOUD.ply --calib CALIB.json
// --points I[,J]: lib/triangulate/point_model.h, docs/uncertainty.md "Per-point uncertainty").
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "core/sha256.h"
#include "io/ply.h"
#include "tools/cli_args.h"
#include "tools/commands.h"
#include "triangulate/point_model.h"
#include "triangulate/point_uncertainty.h"
#include "triangulate/sensor.h"
#include "triangulate/triangulate.h"
#include "uncertainty/gum.h"
#include "uncertainty/model_file.h"
#include "uncertainty/monte_carlo.h"
#include "uncertainty/uncertainty_json.h"

namespace tracemet::cli {

namespace {

using namespace tracemet::uncertainty;

// Fixed Monte Carlo runs keep every trial (8 bytes per trial and output): cap them.
constexpr long long kMaxFixedTrials = 50000000;

// The scan mode (--scan): the cloud, its calibration and the points whose budget is asked for.
struct ScanBudgetOptions {
  std::string cloud_path, calib_path;
  std::vector<long long> points;     // 0-based vertex indices, one or two, distinct
  double stage_position_u_mm = 0.0;  // u of a stage reading (--stage-u-mm), as reconstruct's
};

struct BudgetCommandOptions {
  std::string model_path;                 // model-file mode
  std::optional<ScanBudgetOptions> scan;  // scan mode
  std::optional<std::string> out_path;
  std::optional<double> coverage_probability;  // overrides the model file's options
  bool second_order_terms = false;             // on if given here or in the file
  bool monte_carlo = false;
  bool adaptive = false;   // --mc adaptive (JCGM 101 §7.9)
  long long trials = 0;    // --mc N
  std::uint64_t seed = 1;  // MonteCarloOptions default

  // UsageError for a combination or value the command line should not have given.
  void validate(double coverage) const {
    if (!monte_carlo) return;
    const double min_trials = std::ceil(1.0 / (1.0 - coverage) - 1e-9);
    if (!adaptive && (trials < min_trials || trials > kMaxFixedTrials))
      throw UsageError("budget: --mc N needs N in [" +
                       std::to_string(static_cast<long long>(min_trials)) + ", " +
                       std::to_string(kMaxFixedTrials) +
                       "] (JCGM 101 7.2.2: at least 1/(1 - p) trials for the coverage probability "
                       "p), or --mc adaptive");
  }
};

// --points I or I,J: 0-based vertex indices. The range is checked against the cloud later.
std::vector<long long> parse_points(const std::string& text) {
  const std::string usage =
      "budget: --points expects I or I,J (0-based vertex indices of the "
      "cloud), got '" +
      text + "'";
  std::vector<long long> points;
  std::size_t begin = 0;
  while (true) {
    const std::size_t comma = text.find(',', begin);
    const std::string item =
        text.substr(begin, comma == std::string::npos ? std::string::npos : comma - begin);
    if (item.empty() || item.find_first_not_of("0123456789") != std::string::npos)
      throw UsageError(usage);
    const unsigned long long i = parse_unsigned("budget", "--points", item);
    if (i > static_cast<unsigned long long>(std::numeric_limits<long long>::max()))
      throw UsageError(usage);
    points.push_back(static_cast<long long>(i));
    if (comma == std::string::npos) break;
    begin = comma + 1;
  }
  if (points.size() > 2) throw UsageError(usage + ": at most two points");
  if (points.size() == 2 && points[0] == points[1])
    throw UsageError("budget: --points " + text +
                     ": the two indices are the same point (its distance to itself is 0 and has "
                     "no uncertainty budget); give two different vertices");
  return points;
}

BudgetCommandOptions parse_options(const ParsedArgs& a) {
  BudgetCommandOptions o;
  if (a.get("--scan")) {
    if (!a.positional.empty())
      throw UsageError("budget: give either MODEL.json or --scan CLOUD.ply, not both");
    ScanBudgetOptions s;
    s.cloud_path = *a.get("--scan");
    s.calib_path = a.require("budget --scan", "--calib");
    s.points = parse_points(a.require("budget --scan", "--points"));
    if (auto u = a.get("--stage-u-mm"))
      s.stage_position_u_mm = parse_number("budget", "--stage-u-mm", *u, 0.0, 1.0);
    if (a.flags.count("--second-order") > 0)
      throw UsageError(
          "budget: --second-order is for model files: the GUM 5.1.2 formula needs uncorrelated "
          "inputs and a scan point's calibration inputs are correlated; use --mc to check the "
          "first-order budget");
    o.scan = s;
  } else {
    for (const char* scan_only : {"--calib", "--points", "--stage-u-mm"})
      if (a.get(scan_only))
        throw UsageError(std::string("budget: ") + scan_only + " belongs to --scan CLOUD.ply");
    if (a.positional.size() != 1)
      throw UsageError(
          "budget: expected one MODEL.json argument, or --scan CLOUD.ply --calib "
          "CALIB.json --points I[,J]");
    o.model_path = a.positional[0];
  }
  o.out_path = a.get("--out");
  if (auto p = a.get("--coverage")) {
    char* end = nullptr;
    const double c = std::strtod(p->c_str(), &end);
    if (p->empty() || *end != '\0' || !(c > 0.0 && c < 1.0))
      throw UsageError("budget: --coverage expects a probability strictly between 0 and 1, got '" +
                       *p + "'");
    o.coverage_probability = c;
  }
  o.second_order_terms = a.flags.count("--second-order") > 0;
  if (auto m = a.get("--mc")) {
    o.monte_carlo = true;
    if (*m == "adaptive") {
      o.adaptive = true;
    } else {
      // An integer, also in exponent notation (JCGM 101 writes M = 10^6 as 1e6).
      char* end = nullptr;
      const double n = std::strtod(m->c_str(), &end);
      if (m->empty() || *end != '\0' || !std::isfinite(n) || n < 0.0 || n != std::floor(n))
        throw UsageError(
            "budget: --mc expects a number of trials (e.g. 200000 or 1e6) or "
            "'adaptive', got '" +
            *m + "'");
      o.trials = static_cast<long long>(std::min(n, static_cast<double>(kMaxFixedTrials + 1)));
    }
  }
  if (auto s = a.get("--seed")) {
    if (!o.monte_carlo)
      throw UsageError("budget: --seed is for the Monte Carlo run; give --mc too");
    o.seed = parse_unsigned("budget", "--seed", *s);
  }
  return o;
}

// Runs an engine call and prefixes its InputError / NumericalError with the model file: the
// engine knows the inputs and outputs by name, not the file they came from.
template <typename Call>
auto with_file_name(const std::string& source, Call call) {
  try {
    return call();
  } catch (const InputError& e) {
    throw InputError(source + ": " + e.what());
  } catch (const NumericalError& e) {
    throw NumericalError(source + ": " + e.what());
  }
}

std::string unit_suffix(const BudgetModel& model, const std::string& name) {
  const auto it = model.units.find(name);
  return it == model.units.end() || it->second.empty() ? "" : " " + it->second;
}

std::string dof_text(double dof) {
  if (!std::isfinite(dof)) return "inf";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", dof);
  return buf;
}

void print_model(const BudgetModel& model) {
  std::printf("model: %s (sha256 %s)\n", model.source.c_str(), model.sha256.c_str());
  if (!model.description.empty()) std::printf("  %s\n", model.description.c_str());
  if (!model.intermediates.empty()) {
    std::printf("intermediates at the estimates:");
    const char* separator = " ";
    for (const QuantityDefinition& d : model.intermediates) {
      std::printf("%s%s = %.10g%s", separator, d.name.c_str(), d.value_at_estimates,
                  unit_suffix(model, d.name).c_str());
      separator = ", ";
    }
    std::printf("\n");
  }
}

// The budget table of one output, largest contribution first. `unit` is the output's unit ("" if
// none). With more than `max_cross_terms` cross terms (a calibration's full joint covariance has
// hundreds) the table gives their total and the largest ones; the JSON has them all.
void print_budget(const std::string& unit, const OutputBudget& b, const GumOptions& options,
                  std::size_t max_cross_terms = std::numeric_limits<std::size_t>::max()) {
  const std::string bracketed_unit = unit.empty() ? "" : " [" + unit + "]";
  std::printf("\noutput %s%s (GUM, %s)\n", b.output.c_str(), bracketed_unit.c_str(),
              options.second_order_terms ? "with second-order terms" : "first order");
  std::printf("  y = %.10g  u_c(y) = %.5g", b.estimate, b.standard_uncertainty);
  if (options.second_order_terms) std::printf(" (first order %.5g)", b.first_order_uncertainty);
  std::printf("  nu_eff = %s  k = %.4f (p = %g, nu = %s)  U = %.5g\n",
              dof_text(b.effective_dof).c_str(), b.coverage_factor, b.coverage_probability,
              dof_text(b.coverage_dof).c_str(), b.expanded_uncertainty);
  std::vector<const BudgetEntry*> entries;
  int width = 5;
  for (const BudgetEntry& e : b.entries) {
    entries.push_back(&e);
    width = std::max(width, static_cast<int>(e.input.size()));
  }
  std::stable_sort(entries.begin(), entries.end(), [](const BudgetEntry* l, const BudgetEntry* r) {
    return std::abs(l->contribution) > std::abs(r->contribution);
  });
  std::printf("  %-*s %17s %12s %6s %12s %12s %8s\n", width, "input", "estimate", "u(x_i)", "nu",
              "c_i", "u_i(y)", "share");
  for (const BudgetEntry* e : entries)
    std::printf("  %-*s %17.10g %12.4g %6s %12.4g %12.4g %7.2f%%\n", width, e->input.c_str(),
                e->estimate, e->standard_uncertainty, dof_text(e->dof).c_str(), e->sensitivity,
                e->contribution + 0.0, 100.0 * e->variance_share);  // + 0.0: no "-0" for c·0
  std::vector<const CrossTerm*> cross;
  double cross_total = 0.0, cross_share = 0.0;
  for (const CrossTerm& c : b.cross_terms) {
    cross.push_back(&c);
    cross_total += c.value;
    cross_share += c.variance_share;
  }
  if (cross.size() > max_cross_terms) {
    std::stable_sort(cross.begin(), cross.end(), [](const CrossTerm* l, const CrossTerm* r) {
      return std::abs(l->value) > std::abs(r->value);
    });
    std::printf(
        "  cross terms of %zu correlated pairs: total %.4g, share %.2f%%; the largest %zu:\n",
        cross.size(), cross_total, 100.0 * cross_share, max_cross_terms);
    cross.resize(max_cross_terms);
  }
  for (const CrossTerm* c : cross)
    std::printf("  cross term %s, %s: r = %.4g, 2 c_a c_b u(a, b) = %.4g, share %.2f%%\n",
                c->input_a.c_str(), c->input_b.c_str(), c->correlation, c->value,
                100.0 * c->variance_share);
  if (!b.negligible_inputs.empty()) {
    std::printf("  flagged (u > 0 but no first-order contribution; see --second-order or --mc):");
    for (const std::string& n : b.negligible_inputs) std::printf(" %s", n.c_str());
    std::printf("\n");
  }
}

void print_monte_carlo(const MonteCarloResult& mc, const std::vector<GumValidation>& validation) {
  const MonteCarloSummary& s = mc.summary;
  std::printf("\nMonte Carlo (JCGM 101), %s, seed %llu: %lld trials in %d block%s, %s\n",
              mc.options.adaptive ? "adaptive" : "fixed number of trials",
              static_cast<unsigned long long>(mc.options.seed), s.trials, s.blocks,
              s.blocks == 1 ? "" : "s", s.converged ? "converged" : s.termination.c_str());
  for (std::size_t k = 0; k < mc.outputs.size(); ++k) {
    const MonteCarloOutput& o = mc.outputs[k];
    const GumValidation& v = validation[k];
    std::printf(
        "  %s: y = %.10g  u(y) = %.5g  %g %% symmetric interval [%.10g, %.10g]  "
        "(half-width %.5g)\n",
        o.output.c_str(), o.estimate, o.standard_uncertainty,
        100.0 * mc.options.coverage_probability, o.symmetric.low, o.symmetric.high,
        0.5 * (o.symmetric.high - o.symmetric.low));
    std::printf(
        "    validation of the GUM (JCGM 101 8, n_dig = %d): delta = %.3g, d_low = %.3g, "
        "d_high = %.3g: %s\n",
        v.significant_digits, v.numerical_tolerance, v.d_low, v.d_high,
        v.passed ? "passed" : "not validated");
  }
}

// The Monte Carlo run of --mc and the JCGM 101 §8 validation of the GUM result by it.
struct MonteCarloPart {
  std::optional<MonteCarloResult> result;
  std::vector<GumValidation> validation;
};

MonteCarloPart run_monte_carlo_part(const BudgetCommandOptions& options, double coverage,
                                    const Model& model, const InputSet& inputs,
                                    const GumResult& gum, const std::string& source) {
  MonteCarloPart part;
  if (!options.monte_carlo) return part;
  MonteCarloOptions mc_options;
  mc_options.seed = options.seed;
  mc_options.coverage_probability = coverage;
  mc_options.adaptive = options.adaptive;
  if (!options.adaptive) mc_options.trials = options.trials;
  part.result = with_file_name(source, [&] { return run_monte_carlo(model, inputs, mc_options); });
  part.validation = validate_gum(gum, *part.result, mc_options.significant_digits);
  return part;
}

// The engine refuses a non-finite u_c; U = k·u can still overflow for u near the limit.
void check_expanded_uncertainties(const GumResult& gum, const std::string& source) {
  for (const OutputBudget& b : gum.budgets)
    if (!std::isfinite(b.expanded_uncertainty))
      throw NumericalError(source + ": output '" + b.output +
                           "': the expanded uncertainty overflows double; express the quantities "
                           "in units that keep u(y) below about 1e150");
}

// --- Scan mode -----------------------------------------------------------------------------

// The PLY stores u, v as float: rounding is ≤ half an ulp, 1.2e-4 px below 4096 px and 4.9e-4 px
// below 16384 px. A point whose image under the calibration is farther than this from the
// stored (u, v) was not reconstructed with that calibration.
constexpr double kCloudUvTolerancePx = 1e-3;
// Two vertices of one frame were seen at one stage reading: their recovered readings agree to
// rounding (~1e-13 mm) when the cloud and the calibration belong together.
constexpr double kSameFrameReadingToleranceMm = 1e-6;
// |n_p·n_d| below this: the stage moves (nearly) within the laser plane, so the reading cannot be
// recovered from a point (and the sensor could not scan). Same bound as
// TriangulationOptions::min_ray_plane_cos for the viewing rays.
constexpr double kMinPlaneStageCos = 0.05;
// Cross terms printed per output before they are summarised (the JSON has all of them).
constexpr std::size_t kPrintedCrossTerms = 5;

// A cloud vertex with what the budget needs: the stripe position (u, v) and its σ, the frame,
// and the stage reading d, which the PLY does not store.
struct ScanPoint {
  long long index = 0;
  int frame = -1;
  Eigen::Vector3d p_in_scan = Eigen::Vector3d::Zero();
  Eigen::Vector2d uv_in_cloud_px = Eigen::Vector2d::Zero();  // as stored (float)
  // The calibration's image of the point, = uv_in_cloud_px to float rounding: the stripe
  // estimate of the budget, so that the model gives back the cloud's x, y, z exactly.
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();
  double sigma_px = 0.0;
  double stage_position_mm = 0.0;  // recovered reading d of the vertex's frame
};

std::string num_text(double x, int digits = 10) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.*g", digits, x);
  return buf;
}

std::string vec_text(const Eigen::VectorXd& v, int digits = 10) {
  std::string t = "(";
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%s%.*g", i ? ", " : "", digits, v[i]);
    t += buf;
  }
  return t + ")";
}

// The vertex `index` of the cloud with its stage reading recovered from the calibration: the
// point was reconstructed as P = p_cam − d·n_d with p_cam on the laser plane n_p·p + d_p = 0
// (seed 000 eq 17), so d = −(n_p·P + d_p)/(n_p·n_d) and p_cam = P + d·n_d; exact in double
// (x, y, z are doubles in the PLY, u, v only floats). p_cam must image to the stored (u, v):
// otherwise the cloud was made with another calibration.
ScanPoint recover_scan_point(const PointCloud& cloud, const std::string& cloud_path,
                             const SheetOfLightSensor& sensor, const std::string& calib_path,
                             long long index) {
  const std::string where = cloud_path + ": vertex " + std::to_string(index);
  const auto i = static_cast<std::size_t>(index);
  ScanPoint s;
  s.index = index;
  s.frame = cloud.frame[i];
  s.p_in_scan = cloud.xyz[i];
  s.uv_in_cloud_px = Eigen::Vector2d(cloud.u[i], cloud.v[i]);
  s.sigma_px = cloud.sigma_px[i];
  if (!s.p_in_scan.allFinite())
    throw InputError(where + ": x, y, z = " + vec_text(s.p_in_scan) + " is not finite");
  if (!s.uv_in_cloud_px.allFinite())
    throw InputError(where + ": u, v = " + vec_text(s.uv_in_cloud_px) + " is not finite");
  if (!std::isfinite(s.sigma_px) || s.sigma_px < 0)
    throw InputError(where + ": sigma_px = " + num_text(s.sigma_px) +
                     " is not a finite 1-sigma (>= 0)");
  const Eigen::Vector3d& n_p = sensor.laser_plane_in_cam.normal;
  const Eigen::Vector3d& n_d = sensor.stage_direction_in_cam;
  const double cos_plane_stage = n_p.dot(n_d);
  if (std::abs(cos_plane_stage) < kMinPlaneStageCos) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.3g < %g", std::abs(cos_plane_stage), kMinPlaneStageCos);
    throw NumericalError(calib_path +
                         ": the stage direction lies (nearly) in the laser plane "
                         "(|n_p.n_d| = " +
                         buf +
                         "): the stage reading of a point cannot be recovered from the cloud");
  }
  s.stage_position_mm = -(n_p.dot(s.p_in_scan) + sensor.laser_plane_in_cam.d) / cos_plane_stage;
  const Eigen::Vector3d p_in_cam = s.p_in_scan + s.stage_position_mm * n_d;
  const auto uv = project(sensor.camera, p_in_cam);
  const double mismatch_px =
      uv ? (*uv - s.uv_in_cloud_px).norm() : std::numeric_limits<double>::infinity();
  if (!(mismatch_px <= kCloudUvTolerancePx)) {
    std::string detail;
    if (uv) {
      char buf[96];
      std::snprintf(buf, sizeof buf, "%.3g px > %g px", mismatch_px, kCloudUvTolerancePx);
      detail = "the point images to (u, v) = " + vec_text(*uv, 8) + " px under " + calib_path +
               " but the cloud stores " + vec_text(s.uv_in_cloud_px, 8) + " px (|difference| " +
               buf + ")";
      if (const auto p = triangulate_pixel(sensor, s.uv_in_cloud_px)) {
        std::snprintf(buf, sizeof buf, "%.3g",
                      (s.p_in_scan - scan_from_cam_at(sensor, *p, s.stage_position_mm)).norm());
        detail += std::string(", |P - (p_cam(u, v) - d n_d)| = ") + buf + " mm";
      }
    } else {
      detail = "its position does not image under " + calib_path;
    }
    throw InputError(where + " (frame " + std::to_string(s.frame) +
                     ", P = " + vec_text(s.p_in_scan) + " mm): " + detail + ": " + cloud_path +
                     " was not reconstructed with the calibration " + calib_path);
  }
  s.uv_px = *uv;
  return s;
}

Json to_json(const ScanPoint& s) {
  return {{"index", s.index},
          {"frame", s.frame},
          {"p_in_scan_mm", {s.p_in_scan.x(), s.p_in_scan.y(), s.p_in_scan.z()}},
          {"u_px", s.uv_px.x()},
          {"v_px", s.uv_px.y()},
          {"uv_in_cloud_px", {s.uv_in_cloud_px.x(), s.uv_in_cloud_px.y()}},
          {"sigma_px", s.sigma_px},
          {"stage_position_mm", s.stage_position_mm}};
}

void print_scan_point(const ScanPoint& s, const char* label) {
  std::printf(
      "%s: vertex %lld, frame %d, (u, v) = (%.4f, %.4f) px, sigma_px = %.4g, stage reading "
      "d = %.9g mm (recovered), P = %s mm\n",
      label, s.index, s.frame, s.uv_px.x(), s.uv_px.y(), s.sigma_px, s.stage_position_mm,
      vec_text(s.p_in_scan).c_str());
}

int run_scan_budget(const BudgetCommandOptions& options) {
  const ScanBudgetOptions& scan = *options.scan;
  if (options.out_path)
    check_output_path("budget", *options.out_path, {scan.cloud_path, scan.calib_path});
  const double coverage = options.coverage_probability.value_or(GumOptions{}.coverage_probability);
  options.validate(coverage);

  const SheetOfLightSensor sensor = read_sensor_calibration(scan.calib_path);
  const std::string calib_sha256 = sha256_file_hex(scan.calib_path);
  const PointCloud cloud = read_ply(scan.cloud_path);
  const std::string cloud_sha256 = sha256_file_hex(scan.cloud_path);
  if (!cloud.has_image_extras() || cloud.u.size() != cloud.size() ||
      cloud.v.size() != cloud.size() || cloud.sigma_px.size() != cloud.size())
    throw InputError(scan.cloud_path +
                     ": the vertices have no frame, u, v, sigma_px properties (the stripe "
                     "position of each point, which its budget needs); give a cloud written by "
                     "tracemet reconstruct");
  for (const long long i : scan.points)
    if (i >= static_cast<long long>(cloud.size()))
      throw InputError("budget: --points " + std::to_string(i) + ": " + scan.cloud_path + " has " +
                       std::to_string(cloud.size()) + " points (0-based indices 0.." +
                       std::to_string(static_cast<long long>(cloud.size()) - 1) + ")");
  std::vector<ScanPoint> points;
  for (const long long i : scan.points)
    points.push_back(recover_scan_point(cloud, scan.cloud_path, sensor, scan.calib_path, i));
  const bool pair = points.size() == 2;
  const bool same_frame = pair && points[0].frame >= 0 && points[0].frame == points[1].frame;
  if (same_frame && std::abs(points[0].stage_position_mm - points[1].stage_position_mm) >
                        kSameFrameReadingToleranceMm)
    throw InputError(scan.cloud_path + ": vertices " + std::to_string(points[0].index) + " and " +
                     std::to_string(points[1].index) + " are both of frame " +
                     std::to_string(points[0].frame) + " but their stage readings under " +
                     scan.calib_path + " differ (" + num_text(points[0].stage_position_mm, 12) +
                     " and " + num_text(points[1].stage_position_mm, 12) +
                     " mm): the cloud was not reconstructed with this calibration");

  PointUncertaintyOptions point_options;
  point_options.stage_position_u_mm = scan.stage_position_u_mm;
  std::vector<PointObservation> observations;
  for (const ScanPoint& p : points)
    observations.push_back(
        PointObservation::from_stripe(p.uv_px, p.stage_position_mm, p.sigma_px, p.frame));
  const CameraModel camera_model = sensor.camera.model;
  const Model model = pair ? point_pair_model(camera_model) : point_model(camera_model);
  std::string source = scan.cloud_path + " --points " + std::to_string(points[0].index);
  if (pair) source += "," + std::to_string(points[1].index);
  source += " with " + scan.calib_path;
  const InputSet inputs = with_file_name(source, [&] {
    return pair ? point_pair_inputs(sensor, observations[0], observations[1], point_options)
                : point_inputs(sensor, observations[0], point_options);
  });

  std::vector<std::string> warnings;
  const bool calibration_covariance = sensor.covariance.size() > 0;
  if (!calibration_covariance)
    warnings.push_back(scan.calib_path +
                       " has no covariance: the calibration terms of the budget are zero (only "
                       "the stripe position and the stage reading contribute)");

  GumOptions gum_options;
  gum_options.coverage_probability = coverage;
  const GumResult gum =
      with_file_name(source, [&] { return propagate(model, inputs, gum_options); });
  check_expanded_uncertainties(gum, source);
  const MonteCarloPart mc = run_monte_carlo_part(options, coverage, model, inputs, gum, source);

  Json scan_points = Json::array();
  for (const ScanPoint& p : points) scan_points.push_back(to_json(p));
  Json model_json = {
      {"name", pair ? "point_pair_model" : "point_model"},
      {"description",
       pair ? "seed 000 eq 19-20: the difference P1 - P2 (dx_mm, dy_mm, dz_mm) and the distance "
              "|P1 - P2| (distance_mm) of two scan points, calibration fully correlated "
              "between them (lib/triangulate/point_model.h)"
            : "seed 000 eq 18: P = p(u, v; calibration) - d n_d, scan frame, mm "
              "(lib/triangulate/point_model.h)"},
      {"camera_model", to_string(camera_model)},
      {"input_names", model.input_names()},
      {"output_names", model.output_names()}};
  Json result = {
      {"schema", "tracemet.budget/1"},
      {"software", std::string("tracemet ") + TRACEMET_VERSION},
      {"model", model_json},
      {"scan",
       {{"cloud", {{"file", scan.cloud_path}, {"sha256", cloud_sha256}, {"points", cloud.size()}}},
        {"calibration",
         {{"file", scan.calib_path},
          {"id", sensor.id},
          {"sha256", calib_sha256},
          {"covariance", calibration_covariance}}},
        {"stage_position_u_mm", scan.stage_position_u_mm},
        {"points", scan_points},
        {"same_frame", same_frame},
        {"warnings", warnings}}},
      {"gum", to_json(gum)},
      {"monte_carlo", mc.result ? to_json(*mc.result) : Json(nullptr)},
      {"validation", mc.result ? to_json(mc.validation) : Json(nullptr)}};
  // Serialise (which checks every number) and write before printing: a failure leaves no file.
  if (options.out_path) write_file_atomic(*options.out_path, dump_json(result));

  std::printf("scan: %s (sha256 %s), %zu points\n", scan.cloud_path.c_str(), cloud_sha256.c_str(),
              cloud.size());
  std::printf("calibration: %s (id %s, sha256 %s), %s camera, %s\n", scan.calib_path.c_str(),
              sensor.id.c_str(), calib_sha256.c_str(), to_string(camera_model).c_str(),
              calibration_covariance ? "with covariance" : "no covariance");
  if (pair) {
    print_scan_point(points[0], "point 1");
    print_scan_point(points[1], "point 2");
    std::printf("model: dP = P1 - P2 and D = |dP| (seed 000 eq 19-20), calibration shared, %s\n",
                same_frame ? "one frame: the stage reading is shared (d1 - d2 exact)"
                           : "two frames: independent stage readings");
  } else {
    print_scan_point(points[0], "point");
    std::printf("model: P = p(u, v; calibration) - d n_d (seed 000 eq 18)\n");
  }
  std::printf("u(d) = %g mm (--stage-u-mm)\n", scan.stage_position_u_mm);
  for (const OutputBudget& b : gum.budgets) print_budget("mm", b, gum_options, kPrintedCrossTerms);
  for (const std::string& w : warnings) std::printf("warning: %s\n", w.c_str());
  for (const std::string& w : gum.summary.warnings) std::printf("warning: %s\n", w.c_str());
  if (mc.result) {
    print_monte_carlo(*mc.result, mc.validation);
    for (const std::string& w : mc.result->summary.warnings)
      std::printf("warning: %s\n", w.c_str());
  }
  if (options.out_path) std::printf("\nbudget -> %s\n", options.out_path->c_str());
  return 0;
}

}  // namespace

int run_budget(const std::vector<std::string>& args) {
  const ParsedArgs a = parse_args(
      "budget", args,
      {"--mc", "--coverage", "--seed", "--out", "--scan", "--calib", "--points", "--stage-u-mm"},
      {"--second-order"});
  const BudgetCommandOptions options = parse_options(a);
  if (options.scan) return run_scan_budget(options);
  if (options.out_path) check_output_path("budget", *options.out_path, {options.model_path});

  const BudgetModel model = read_budget_model(options.model_path);
  GumOptions gum_options = model.gum_options;
  if (options.coverage_probability)
    gum_options.coverage_probability = *options.coverage_probability;
  gum_options.second_order_terms = gum_options.second_order_terms || options.second_order_terms;
  options.validate(gum_options.coverage_probability);

  const GumResult gum = with_file_name(
      model.source, [&] { return propagate(model.model, model.inputs, gum_options); });
  check_expanded_uncertainties(gum, model.source);
  Json result = {
      {"schema", "tracemet.budget/1"}, {"software", std::string("tracemet ") + TRACEMET_VERSION},
      {"model", to_json(model)},       {"gum", to_json(gum)},
      {"monte_carlo", nullptr},        {"validation", nullptr}};
  const MonteCarloPart mc = run_monte_carlo_part(options, gum_options.coverage_probability,
                                                 model.model, model.inputs, gum, model.source);
  if (mc.result) {
    result["monte_carlo"] = to_json(*mc.result);
    result["validation"] = to_json(mc.validation);
  }
  // Serialise (which checks every number) and write before printing: a failure leaves no file.
  if (options.out_path) write_file_atomic(*options.out_path, dump_json(result));

  print_model(model);
  for (const OutputBudget& b : gum.budgets) {
    const std::string unit = unit_suffix(model, b.output);
    print_budget(unit.empty() ? unit : unit.substr(1), b, gum_options);
  }
  for (const std::string& w : gum.summary.warnings) std::printf("warning: %s\n", w.c_str());
  if (mc.result) {
    print_monte_carlo(*mc.result, mc.validation);
    for (const std::string& w : mc.result->summary.warnings)
      std::printf("warning: %s\n", w.c_str());
  }
  if (options.out_path) std::printf("\nbudget -> %s\n", options.out_path->c_str());
  return 0;
}

}  // namespace tracemet::cli
