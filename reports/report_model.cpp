#include "reports/report_model.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "core/error.h"
#include "core/sha256.h"
#include "io/scan_dir.h"
#include "triangulate/sensor.h"
#include "reports/build_info.h"

namespace tracemet::reports {

namespace fs = std::filesystem;

namespace {

// --- Reading results that may be malformed: every error names the file and the member. ------

struct Where {
  std::string file;  // the result file
  std::string path;  // "result.steps[2].height_mm"
  [[nodiscard]] Where operator/(const std::string& key) const {
    return {file, path.empty() ? key : path + "." + key};
  }
  [[nodiscard]] Where operator[](std::size_t i) const {
    return {file, path + "[" + std::to_string(i) + "]"};
  }
  [[nodiscard]] std::string str() const { return file + ": " + path; }
};

const Json& member(const Json& j, const std::string& key, const Where& w) {
  if (!j.is_object()) throw InputError(w.str() + ": expected an object");
  const auto it = j.find(key);
  if (it == j.end()) throw InputError((w / key).str() + ": missing");
  return *it;
}

double number(const Json& j, const std::string& key, const Where& w) {
  const Json& v = member(j, key, w);
  if (!v.is_number() || !std::isfinite(v.get<double>()))
    throw InputError((w / key).str() + ": expected a finite number");
  return v.get<double>();
}

// A number or null (JSON null stands for "infinite" degrees of freedom or "not given").
Json number_or_null(const Json& j, const std::string& key, const Where& w) {
  const Json& v = member(j, key, w);
  if (v.is_null()) return nullptr;
  if (!v.is_number() || !std::isfinite(v.get<double>()))
    throw InputError((w / key).str() + ": expected a finite number or null");
  return v.get<double>();
}

std::string string(const Json& j, const std::string& key, const Where& w) {
  const Json& v = member(j, key, w);
  if (!v.is_string()) throw InputError((w / key).str() + ": expected a string");
  return v.get<std::string>();
}

const Json& array(const Json& j, const std::string& key, const Where& w) {
  const Json& v = member(j, key, w);
  if (!v.is_array()) throw InputError((w / key).str() + ": expected an array");
  return v;
}

std::string string_or(const Json& j, const std::string& key, const std::string& fallback) {
  const auto it = j.is_object() ? j.find(key) : j.end();
  return it != j.end() && it->is_string() ? it->get<std::string>() : fallback;
}

bool boolean(const Json& j, const std::string& key, const Where& w) {
  const Json& v = member(j, key, w);
  if (!v.is_boolean()) throw InputError((w / key).str() + ": expected true or false");
  return v.get<bool>();
}

// A count (a non-negative integer, possibly written as a double).
long long count(const Json& j, const std::string& key, const Where& w) {
  const double v = number(j, key, w);
  if (v < 0.0 || v > 1e15 || v != std::floor(v))
    throw InputError((w / key).str() + ": expected a non-negative integer");
  return static_cast<long long>(v);
}

Json vector3(const Json& j, const std::string& key, const Where& w) {
  const Json& v = array(j, key, w);
  if (v.size() != 3) throw InputError((w / key).str() + ": expected 3 numbers");
  for (std::size_t i = 0; i < 3; ++i)
    if (!v[i].is_number() || !std::isfinite(v[i].get<double>()))
      throw InputError((w / key).str() + ": expected 3 finite numbers");
  return v;
}

const char* const kVerdicts[] = {"pass", "fail", "inconclusive", "not_evaluated"};

// A verdict string of a result; anything else is an error (an unknown string must not count
// as "not evaluated" and so slip past the overall verdict).
std::string verdict_value(const Json& j, const std::string& key, const Where& w) {
  const std::string v = string(j, key, w);
  for (const char* known : kVerdicts)
    if (v == known) return v;
  throw InputError((w / key).str() + ": verdict '" + v +
                   "' is not pass, fail, inconclusive or not_evaluated");
}

// [lower, upper] of two finite numbers, or null.
Json interval_or_null(const Json& j, const std::string& key, const Where& w) {
  const auto it = j.find(key);
  if (it == j.end() || it->is_null()) return nullptr;
  if (!it->is_array() || it->size() != 2 || !(*it)[0].is_number() || !(*it)[1].is_number())
    throw InputError((w / key).str() + ": expected [lower, upper]");
  return *it;
}

// A quantity as the report states every measured value.
Json quantity(const std::string& name, double value, double u, double U, double k,
              const Json& dof, double p, const std::string& method) {
  return {{"name", name}, {"unit", "mm"},  {"value", value}, {"u", u},          {"U", U},
          {"k", k},       {"dof", dof},    {"coverage_probability", p},       {"method", method}};
}

// --- The report being assembled. ------------------------------------------------------------

class Builder {
 public:
  explicit Builder(const ReportContext& context) : context_(context) {}

  void add_result(const std::string& path);
  Json finish();

 private:
  // The file a result names, resolved, re-hashed and checked against the recorded hash.
  std::string checked_file(const std::string& role, const Json& file_object, const Where& w,
                           const fs::path& base);
  void add_input(const std::string& role, const std::string& file, const std::string& sha256);
  void warn(const std::string& source, const std::string& message);
  void add_cloud_provenance(const std::string& cloud_path);
  void add_calibration(const std::string& path, const std::string& sha256);
  void add_certificate(const std::string& path, const std::string& sha256);
  void add_verdict(const std::string& quantity, const Json& verdict);

  void step_evaluation(const Json& doc, const Where& w, const fs::path& base);
  void flatness(const Json& doc, const Where& w, const fs::path& base);
  void alignment(const Json& doc, const Where& w, const fs::path& base);

  const ReportContext& context_;
  Json inputs_ = Json::array();
  std::set<std::pair<std::string, std::string>> input_keys_;
  Json warnings_ = Json::array();
  Json results_ = Json::object();
  Json budgets_ = Json::array();
  Json verdicts_ = Json::array();
  Json scan_ = nullptr, reconstruction_ = nullptr, calibration_ = nullptr, certificate_ = nullptr;
  Json environment_ = {{"temperature_C", nullptr}, {"u_temperature_K", nullptr},
                       {"source", "not given"}};
  std::string scan_id_, artefact_id_, operator_from_scan_;
  std::set<std::string> clouds_seen_;
};

// A path a result recorded: absolute as is; relative, beside the result first (tracemet scan
// writes them so), then from the current directory (as given to the evaluating command).
std::vector<fs::path> candidates(const std::string& file, const fs::path& base) {
  const fs::path p(file);
  if (p.is_absolute() || base.empty()) return {p};
  return {base / p, p};
}

fs::path resolve(const std::string& file, const fs::path& base) {
  for (const fs::path& c : candidates(file, base))
    if (fs::exists(c)) return c;
  return candidates(file, base).front();
}

std::string Builder::checked_file(const std::string& role, const Json& file_object,
                                  const Where& w, const fs::path& base) {
  const std::string file = string(file_object, "file", w);
  const std::string recorded = string(file_object, "sha256", w);
  std::string tried, actual;
  for (const fs::path& p : candidates(file, base)) {
    if (!fs::exists(p)) continue;
    actual = sha256_file_hex(p.string());
    if (actual == recorded) {
      add_input(role, p.string(), actual);
      return p.string();
    }
    tried += (tried.empty() ? "" : ", ") + p.string();
  }
  if (tried.empty())
    throw InputError((w / "file").str() + ": '" + file + "' does not exist (the " + role +
                     " this result was computed from)");
  throw InputError((w / "sha256").str() + ": '" + file + "' has changed since the result was " +
                   "written (SHA-256 recorded " + recorded + ", now " + actual + " at " + tried +
                   "); evaluate it again");
}

void Builder::add_input(const std::string& role, const std::string& file,
                        const std::string& sha256) {
  if (!input_keys_.insert({role, file}).second) return;
  inputs_.push_back({{"role", role}, {"file", file}, {"sha256", sha256}});
}

void Builder::warn(const std::string& source, const std::string& message) {
  const Json w = {{"source", source}, {"message", message}};
  if (std::find(warnings_.begin(), warnings_.end(), w) == warnings_.end()) warnings_.push_back(w);
}

void Builder::add_verdict(const std::string& quantity, const Json& verdict) {
  verdicts_.push_back(verdict);
  verdicts_.back()["quantity"] = quantity;
}

// The cloud's reconstruction summary (CLOUD.json next to CLOUD.ply) and the scan it names.
void Builder::add_cloud_provenance(const std::string& cloud_path) {
  if (!clouds_seen_.insert(cloud_path).second) return;
  const fs::path summary_path = fs::path(cloud_path).replace_extension(".json");
  if (!fs::exists(summary_path)) {
    warn("report", "no reconstruction summary " + summary_path.string() + " next to the cloud " +
                       cloud_path + ": the scan and its raw data are not traced");
    return;
  }
  const Json summary = read_json_file(summary_path.string());
  const Where sw{summary_path.string(), ""};
  if (schema_of(summary) != "tracemet.reconstruct_summary/1")
    throw InputError(summary_path.string() + ": schema '" + schema_of(summary) +
                     "', expected tracemet.reconstruct_summary/1 (the summary of " + cloud_path +
                     ")");
  if (summary.contains("cloud_sha256")) {
    // Written by reconstruct since the summary names its cloud's hash: it must be this cloud.
    const std::string recorded = string(summary, "cloud_sha256", sw);
    std::string cloud_hash;  // checked_file hashed it already
    for (const auto& in : inputs_)
      if (in["role"] == "cloud" && in["file"] == cloud_path) cloud_hash = in["sha256"];
    if (cloud_hash.empty()) cloud_hash = sha256_file_hex(cloud_path);
    if (recorded != cloud_hash)
      throw InputError((sw / "cloud_sha256").str() + ": this summary belongs to another cloud than " +
                       cloud_path + " (SHA-256 " + recorded + ")");
  } else {
    warn("report", summary_path.string() + " does not name its cloud's SHA-256 (written before "
                   "tracemet recorded it): it is taken as the summary of " + cloud_path);
  }
  add_input("reconstruction_summary", summary_path.string(),
            sha256_file_hex(summary_path.string()));
  const int frames = static_cast<int>(number(summary, "frames", sw));
  const int without = static_cast<int>(number(summary, "frames_without_stripe", sw));
  reconstruction_ = {{"cloud", cloud_path},
                     {"summary", summary_path.string()},
                     {"extractor", string(summary, "extractor", sw)},
                     {"frames", frames},
                     {"frames_without_stripe", without},
                     {"points", number(summary, "points", sw)},
                     {"rejected_triangulation", number(summary, "rejected_triangulation", sw)},
                     {"saturated_points", number(summary, "saturated_points", sw)},
                     {"median_sigma_px", number(summary, "median_sigma_px", sw)},
                     {"median_point_sigma_mm", number_or_null(summary, "median_point_sigma_mm", sw)},
                     {"point_covariance", member(summary, "point_covariance", sw)},
                     {"options", member(summary, "options", sw)},
                     {"software", string(summary, "software", sw)}};
  if (without > 0)
    warn("reconstruction", std::to_string(without) + " of " + std::to_string(frames) +
                               " frames have no stripe (no points from them)");
  const int saturated = static_cast<int>(number(summary, "saturated_points", sw));
  if (saturated > 0) warn("reconstruction", std::to_string(saturated) + " saturated stripe points");
  // The calibration the cloud was reconstructed with (a flatness or alignment result names none
  // of its own); its id must be the one the summary recorded.
  const fs::path calib = resolve(string(summary, "calibration_file", sw), summary_path.parent_path());
  const std::string calib_id = string(summary, "calibration_id", sw);
  if (fs::exists(calib)) {
    const std::string h = sha256_file_hex(calib.string());
    add_input("calibration", calib.string(), h);
    add_calibration(calib.string(), h);
    if (calibration_["id"] != calib_id)
      warn("report", "the calibration " + calib.string() + " has id " +
                         calibration_["id"].get<std::string>() + ", but the cloud was " +
                         "reconstructed with '" + calib_id + "'");
  } else {
    warn("report", "the calibration " + calib.string() + " the cloud was reconstructed with is "
                   "not here: it is not traced");
  }
  // The scan: ScanDirectory re-checks every file of the manifest.
  const fs::path scan_dir = resolve(string(summary, "scan_dir", sw), summary_path.parent_path());
  if (!fs::exists(scan_dir / "scan.json")) {
    warn("report", "the scan directory " + scan_dir.string() + " named by " +
                       summary_path.string() + " is not here: its raw data are not traced");
    return;
  }
  const ScanDirectory scan(scan_dir);
  const std::string recorded_id = string(summary, "scan_id", sw);
  if (scan.scan_id() != recorded_id)
    throw InputError((sw / "scan_id").str() + ": the scan at " + scan_dir.string() +
                     " is not the one this cloud was reconstructed from (scan id " +
                     scan.scan_id() + ", recorded " + recorded_id + ")");
  scan_id_ = scan.scan_id();
  const ScanManifest& m = scan.manifest();
  add_input("scan_manifest", (scan_dir / "scan.json").string(), scan.scan_id());
  Json files = Json::array();
  for (const auto& [rel, hash] : m.file_sha256) {
    const std::string role = rel == "stage.csv" ? "stage_log"
                             : rel.rfind("frames/", 0) == 0 ? "frame"
                                                             : "scan_file";
    add_input(role, (scan_dir / rel).string(), hash);
  }
  if (artefact_id_.empty()) artefact_id_ = m.artefact_id;
  operator_from_scan_ = m.operator_name;
  scan_ = {{"scan_dir", scan_dir.string()},
           {"scan_id", scan.scan_id()},
           {"created_by", m.created_by},
           {"sensor", m.sensor_name},
           {"bit_depth", m.bit_depth},
           {"frame_count", m.frame_count},
           {"files_checked", m.file_sha256.size()},
           {"calibration_id", m.calibration_id},
           {"artefact_id", m.artefact_id},
           {"operator", m.operator_name},
           {"environment", m.environment}};
  if (m.environment.is_object() && m.environment.contains("temperature_c") &&
      m.environment["temperature_c"].is_number() && environment_["source"] == "not given")
    environment_ = {{"temperature_C", m.environment["temperature_c"]},
                    {"u_temperature_K", nullptr},
                    {"source", "scan manifest (recorded at acquisition; not used in the "
                               "evaluation unless given to it)"}};
}

void Builder::add_calibration(const std::string& path, const std::string& sha256) {
  if (!calibration_.is_null()) return;
  (void)read_sensor_calibration(path);  // the strict reader: a malformed file is an InputError
  const Json doc = read_json_file(path);
  const Where w{path, ""};
  // A simulator truth holds the calibration under "calibration".
  const bool truth = doc.is_object() && doc.contains("calibration") && !doc.contains("camera");
  const Json& c = truth ? member(doc, "calibration", w) : doc;
  const Where cw = truth ? w / "calibration" : w;
  const Json& camera = member(c, "camera", cw);
  const Json& params = member(camera, "params", cw / "camera");
  Json parameters = Json::array();
  std::map<std::string, double> sigma;
  const bool has_covariance = c.contains("covariance") && c["covariance"].is_object();
  if (has_covariance) {
    const Json& cov = c["covariance"];
    const Json& names = array(cov, "parameters", cw / "covariance");
    const Json& matrix = array(cov, "matrix", cw / "covariance");
    for (std::size_t i = 0; i < names.size() && i < matrix.size(); ++i)
      if (names[i].is_string() && matrix[i].is_array() && i < matrix[i].size() &&
          matrix[i][i].is_number())
        sigma[names[i].get<std::string>()] = std::sqrt(std::max(0.0, matrix[i][i].get<double>()));
  }
  auto add = [&](const std::string& name, const Json& value, const std::string& unit) {
    const auto it = sigma.find(name);
    parameters.push_back({{"name", name},
                          {"value", value},
                          {"unit", unit},
                          {"u", it == sigma.end() ? Json(nullptr) : Json(it->second)}});
  };
  if (params.is_object())
    for (auto it = params.begin(); it != params.end(); ++it) {
      const std::string& n = it.key();
      const std::string unit = n.find("_mm") != std::string::npos ? "mm"
                               : n.rfind("tau", 0) == 0            ? "rad"
                               : n == "m_px_per_mm"                ? "px/mm"
                               : (n[0] == 'f' || n[0] == 'c' || n[0] == 'u' || n[0] == 'v')
                                   ? "px"
                                   : "1";
      add("camera." + n, it.value(), unit);
    }
  const Json& plane = member(c, "laser_plane", cw);
  const Json& normal = array(plane, "normal", cw / "laser_plane");
  const char* axes[] = {"nx", "ny", "nz"};
  for (std::size_t i = 0; i < 3 && i < normal.size(); ++i)
    add(std::string("laser_plane.") + axes[i], normal[i], "1");
  add("laser_plane.d_mm", member(plane, "d_mm", cw / "laser_plane"), "mm");
  const Json& stage = member(c, "stage", cw);
  const Json& dir = array(stage, "direction", cw / "stage");
  const char* daxes[] = {"dx", "dy", "dz"};
  for (std::size_t i = 0; i < 3 && i < dir.size(); ++i)
    add(std::string("stage.") + daxes[i], dir[i], "1");
  const Json provenance = c.contains("provenance") ? c["provenance"] : Json(nullptr);
  std::string date;
  if (provenance.is_object())
    for (const char* key : {"date_utc", "date"})
      if (provenance.contains(key) && provenance[key].is_string()) {
        date = provenance[key].get<std::string>();
        break;
      }
  calibration_ = {{"id", string_or(c, "id", "")},
                  {"file", path},
                  {"sha256", sha256},
                  {"kind", truth ? "simulator truth (the exact sensor of a simulated scan)"
                                 : "calibration"},
                  {"date", date.empty() ? Json(nullptr) : Json(date)},
                  {"camera_model", string(camera, "model", cw / "camera")},
                  {"covariance", has_covariance},
                  {"parameters", parameters}};
}

void Builder::add_certificate(const std::string& path, const std::string& sha256) {
  if (!certificate_.is_null()) return;
  const Json doc = read_json_file(path);
  certificate_ = {{"id", string_or(doc, "id", "")},
                  {"type", string_or(doc, "type", "")},
                  {"certificate_number", string_or(doc, "certificate_number", "")},
                  {"calibrating_lab", string_or(doc, "calibrating_lab", "")},
                  {"date", string_or(doc, "date", "")},
                  {"maker", string_or(doc, "maker", "")},
                  {"serial", string_or(doc, "serial", "")},
                  {"file", path},
                  {"sha256", sha256}};
  if (artefact_id_.empty()) artefact_id_ = string_or(doc, "id", "");
}

// The budget of one GUM output, largest contribution first; inputs the output does not depend
// on (BudgetEntry::independent) are left out.
Json gum_budget(const Json& b, const Where& w, const std::string& quantity_name,
                const std::string& unit) {
  Json entries = Json::array();
  const Json& list = array(b, "entries", w);
  for (std::size_t i = 0; i < list.size(); ++i) {
    const Json& e = list[i];
    const Where ew = (w / "entries")[i];
    const auto ind = e.find("independent");
    if (ind != e.end() && ind->is_boolean() && ind->get<bool>()) continue;
    entries.push_back({{"input", string(e, "input", ew)},
                       {"estimate", number(e, "estimate", ew)},
                       {"standard_uncertainty", number(e, "standard_uncertainty", ew)},
                       {"sensitivity", number(e, "sensitivity", ew)},
                       {"contribution", number(e, "contribution", ew)},
                       {"share", number(e, "variance_share", ew)},
                       {"dof", number_or_null(e, "dof", ew)},
                       {"distribution", string(e, "distribution", ew)}});
  }
  std::stable_sort(entries.begin(), entries.end(), [](const Json& a, const Json& c) {
    return std::abs(a["contribution"].get<double>()) > std::abs(c["contribution"].get<double>());
  });
  double cross_share = 0.0;
  const Json& cross = array(b, "cross_terms", w);
  for (std::size_t i = 0; i < cross.size(); ++i)
    cross_share += number(cross[i], "variance_share", (w / "cross_terms")[i]);
  return {{"quantity", quantity_name},
          {"unit", unit},
          {"method", "GUM law of propagation (JCGM 100:2008), first order"},
          {"u", number(b, "standard_uncertainty", w)},
          {"U", number(b, "expanded_uncertainty", w)},
          {"k", number(b, "coverage_factor", w)},
          {"dof", number_or_null(b, "effective_dof", w)},
          {"coverage_probability", number(b, "coverage_probability", w)},
          {"entries", entries},
          {"cross_term_share", cross_share},
          {"monte_carlo", {{"validated", nullptr},
                           {"status", "not run (`tracemet budget --mc` validates a model "
                                      "file)"}}}};
}

void Builder::step_evaluation(const Json& doc, const Where& w, const fs::path& base) {
  const std::string cloud = checked_file("cloud", member(doc, "cloud", w), w / "cloud", base);
  const std::string cert = checked_file("certificate", member(doc, "artefact", w), w / "artefact", base);
  add_certificate(cert, sha256_file_hex(cert));
  const Json& calib = member(doc, "calibration", w);
  if (!calib.is_null()) {
    const std::string c = checked_file("calibration", calib, w / "calibration", base);
    add_calibration(c, sha256_file_hex(c));
  }
  add_cloud_provenance(cloud);

  const Where rw = w / "result";
  const Json& r = member(doc, "result", w);
  const Json& options = member(r, "options", rw);
  const Json& summary = member(r, "summary", rw);
  const double p = number(options, "coverage_probability", rw / "options");
  const Json mpe = number_or_null(options, "mpe_mm", rw / "options");
  const std::string rule = string(options, "decision_rule", rw / "options");
  const Json temperature = number_or_null(options, "temperature_C", rw / "options");
  if (!temperature.is_null())
    environment_ = {{"temperature_C", temperature},
                    {"u_temperature_K", number(options, "u_temperature_K", rw / "options")},
                    {"source", "given to the step evaluation (thermal term included)"}};
  const bool valid = boolean(summary, "valid", rw / "summary");
  const Json& summary_warnings = array(summary, "warnings", rw / "summary");
  for (const auto& m : summary_warnings)
    if (m.is_string()) warn("step_evaluation", m.get<std::string>());
  const Json& gum = member(r, "gum", rw);
  if (gum.contains("summary") && gum["summary"].contains("warnings"))
    for (const auto& m : gum["summary"]["warnings"])
      if (m.is_string()) warn("step_evaluation (GUM)", m.get<std::string>());

  Json steps = Json::array();
  const Json& list = array(r, "steps", rw);
  for (std::size_t i = 0; i < list.size(); ++i) {
    const Json& s = list[i];
    const Where sw = (rw / "steps")[i];
    const std::string name = string(s, "name", sw);
    const std::string gum_method = "GUM (JCGM 100:2008)";
    Json step = {
        {"name", name},
        {"nominal_mm", number(s, "nominal_mm", sw)},
        {"certified", {{"value", number(s, "certified_mm", sw)},
                       {"U", number(s, "certified_U_mm", sw)},
                       {"k", number(s, "certified_k", sw)},
                       {"unit", "mm"}}},
        {"height", quantity("height." + name, number(s, "height_mm", sw),
                            number(s, "u_height_mm", sw), number(s, "U_height_mm", sw),
                            number(s, "k_height", sw), number_or_null(s, "dof_height", sw), p,
                            gum_method)},
        {"error", quantity("error." + name, number(s, "error_mm", sw), number(s, "u_error_mm", sw),
                           number(s, "U_error_mm", sw), number(s, "k_error", sw),
                           number_or_null(s, "dof_error", sw), p, gum_method)},
        {"en", number(s, "en", sw)},
        {"u_components_mm", member(s, "u_components_mm", sw)}};
    const Json& decision = member(s, "decision", sw);
    Json verdict;
    if (decision.is_null()) {
      verdict = {{"verdict", "not_evaluated"},
                 {"rule", nullptr},
                 {"tolerance_mm", nullptr},
                 {"reason", "no MPE given (--mpe-um)"}};
    } else {
      const Where dw = sw / "decision";
      verdict = {{"verdict", verdict_value(decision, "verdict", dw)},
                 {"rule", string(decision, "rule", dw)},
                 {"value_mm", number(decision, "value", dw)},
                 {"U_mm", number(decision, "expanded_uncertainty", dw)},
                 {"tolerance_mm", interval_or_null(decision, "tolerance", dw)},
                 {"acceptance_zone_mm", interval_or_null(decision, "acceptance_zone", dw)},
                 {"reason", string(decision, "reason", dw)}};
    }
    if (!valid && verdict["verdict"] == "pass") verdict["verdict"] = "inconclusive";
    step["verdict"] = verdict["verdict"];
    add_verdict("error." + name, verdict);
    steps.push_back(step);
  }
  // Budgets: the error of indication of each step (what is verified) and its height.
  const Json& budgets = array(gum, "budgets", rw / "gum");
  for (std::size_t i = 0; i < budgets.size(); ++i) {
    const Where bw = (rw / "gum" / "budgets")[i];
    const std::string output = string(budgets[i], "output", bw);
    budgets_.push_back(gum_budget(budgets[i], bw, output, "mm"));
  }
  if (!valid) warn("step_evaluation", "the fit did not converge: the result is not valid and "
                                      "no verdict can be a pass");
  Json levels = Json::array();
  const Json& level_list = array(r, "levels", rw);
  for (std::size_t i = 0; i < level_list.size(); ++i) {
    const Json& l = level_list[i];
    const Where lw = (rw / "levels")[i];
    Json level = {{"name", string(l, "name", lw)},
                  {"reference", boolean(l, "reference", lw)},
                  {"nominal_mm", number(l, "nominal_mm", lw)},
                  {"points_in_level", count(l, "points_in_level", lw)},
                  {"points_used", count(l, "points_used", lw)},
                  {"points_down_weighted", count(l, "points_down_weighted", lw)},
                  {"points_rejected", count(l, "points_rejected", lw)},
                  {"width_mm", number(l, "width_mm", lw)},
                  {"edge_band_mm", number(l, "edge_band_mm", lw)},
                  {"offset_mm", number(l, "offset_mm", lw)},
                  {"residual_rms_mm", number(l, "residual_rms_mm", lw)},
                  {"residual_pv_mm", number(l, "residual_pv_mm", lw)},
                  // Results written before axis_start_mm existed: the profile omits the planes.
                  {"axis_start_mm", l.contains("axis_start_mm")
                                        ? Json(number(l, "axis_start_mm", lw))
                                        : Json(nullptr)}};
    levels.push_back(level);
  }
  const std::string reference_level =
      string(member(r, "certificate", rw), "reference_level", rw / "certificate");
  bool reference_found = false;
  for (const auto& l : levels) reference_found |= l["name"] == reference_level;
  if (!reference_found)
    throw InputError((rw / "levels").str() + ": no level is the reference level '" +
                     reference_level + "'");
  const Json& lin = member(r, "linearity", rw);
  const Where linw = rw / "linearity";
  Json linearity = {{"computed", boolean(lin, "computed", linw)}};
  if (linearity["computed"].get<bool>()) {
    for (const char* key : {"slope", "intercept_mm", "max_deviation_mm", "full_scale_mm",
                            "linearity_percent"})
      linearity[key] = number(lin, key, linw);
  } else {
    linearity["reason"] = string_or(lin, "reason", "not computed");
  }
  results_["steps"] = {
      {"source", w.file},
      {"cloud", cloud},
      {"artefact_id", string(member(r, "certificate", rw), "id", rw / "certificate")},
      {"certificate_number",
       string(member(r, "certificate", rw), "certificate_number", rw / "certificate")},
      {"reference_level",
       string(member(r, "certificate", rw), "reference_level", rw / "certificate")},
      {"valid", valid},
      {"status", string(summary, "status", rw / "summary")},
      {"mpe_mm", mpe},
      {"decision_rule", rule},
      {"up", vector3(summary, "up", rw / "summary")},
      {"step_axis", vector3(summary, "step_axis", rw / "summary")},
      {"random_source", string(summary, "random_source", rw / "summary")},
      {"calibration_term", member(summary, "calibration_term", rw / "summary")},
      {"thermal_term", member(summary, "thermal_term", rw / "summary")},
      {"steps", steps},
      {"linearity", linearity},
      {"levels", levels}};
}

Json mc_quantity(const std::string& name, const Json& u, const Where& w, double p) {
  // Flatness Monte Carlo: U is the half-width of the probabilistically symmetric interval.
  const Json& interval = array(u, "coverage_interval_mm", w);
  if (interval.size() != 2 || !interval[0].is_number() || !interval[1].is_number())
    throw InputError((w / "coverage_interval_mm").str() + ": expected [low, high]");
  const double lo = interval[0].get<double>(), hi = interval[1].get<double>();
  Json q = quantity(name, number(u, "value_mm", w), number(u, "u_mm", w), 0.5 * (hi - lo),
                    0.0, nullptr, p, "Monte Carlo (JCGM 101:2008)");
  q["k"] = nullptr;  // no coverage factor: the interval comes from the distribution
  q["coverage_interval_mm"] = {lo, hi};
  q["noise_bias_mm"] = number(u, "noise_bias_mm", w);
  return q;
}

void Builder::flatness(const Json& doc, const Where& w, const fs::path& base) {
  const std::string cloud = checked_file("cloud", member(doc, "cloud", w), w / "cloud", base);
  add_cloud_provenance(cloud);
  const Where rw = w / "result";
  const Json& r = member(doc, "result", w);
  for (const auto& m : array(r, "warnings", rw))
    if (m.is_string()) warn("flatness", m.get<std::string>());
  const Json& mz = member(r, "minimum_zone", rw);
  const Json& ls = member(r, "least_squares", rw);
  const Json& unc = member(r, "uncertainty", rw);
  const bool evaluated = boolean(unc, "evaluated", rw / "uncertainty");
  Json out = {{"source", w.file},
              {"cloud", cloud},
              {"points", member(r, "points", rw)},
              {"minimum_zone_mm", number(mz, "width_mm", rw / "minimum_zone")},
              {"least_squares_pv_mm", number(ls, "peak_to_valley_mm", rw / "least_squares")},
              {"least_squares_rms_mm", number(ls, "rms_mm", rw / "least_squares")},
              {"uncertainty_status", string(unc, "status", rw / "uncertainty")}};
  if (evaluated) {
    const double p = number(unc, "coverage_probability", rw / "uncertainty");
    const Where uw = rw / "uncertainty";
    out["minimum_zone"] = mc_quantity("flatness.minimum_zone", member(unc, "minimum_zone", uw),
                                      uw / "minimum_zone", p);
    out["least_squares_pv"] = mc_quantity("flatness.ls_peak_to_valley",
                                          member(unc, "ls_peak_to_valley", uw),
                                          uw / "ls_peak_to_valley", p);
    out["least_squares_rms"] =
        mc_quantity("flatness.ls_rms", member(unc, "ls_rms", uw), uw / "ls_rms", p);
    for (const char* q : {"minimum_zone", "least_squares_pv", "least_squares_rms"})
      budgets_.push_back({{"quantity", out[q]["name"]},
                          {"unit", "mm"},
                          {"method", "Monte Carlo (JCGM 101:2008) from the per-point covariances"},
                          {"u", out[q]["u"]},
                          {"U", out[q]["U"]},
                          {"k", nullptr},
                          {"dof", nullptr},
                          {"coverage_probability", p},
                          {"entries", Json::array()},
                          {"cross_term_share", 0.0},
                          {"trials", member(unc, "trials", uw)},
                          {"monte_carlo", {{"validated", nullptr},
                                           {"status", "the Monte Carlo result is the result (a "
                                                      "peak-to-valley has no useful first-order "
                                                      "model)"}}}});
  } else {
    warn("flatness", "flatness reported without uncertainty: " +
                         string(unc, "status", rw / "uncertainty"));
  }
  add_verdict("flatness.minimum_zone",
              {{"verdict", "not_evaluated"},
               {"rule", nullptr},
               {"tolerance_mm", nullptr},
               {"reason", "no flatness tolerance in the result"}});
  results_["flatness"] = out;
}

void Builder::alignment(const Json& doc, const Where& w, const fs::path& base) {
  const std::string cloud = checked_file("cloud", member(doc, "cloud", w), w / "cloud", base);
  const Json& cads = array(doc, "cad", w);
  for (std::size_t i = 0; i < cads.size(); ++i) checked_file("cad", cads[i], (w / "cad")[i], base);
  const Json& init = member(doc, "init", w);
  if (!init.is_null()) checked_file("initial_pose", init, w / "init", base);
  if (doc.contains("datums") && doc["datums"].is_object() && doc["datums"].contains("file"))
    checked_file("datums", doc["datums"], w / "datums", base);
  add_cloud_provenance(cloud);
  for (const auto& m : array(doc, "warnings", w))
    if (m.is_string()) warn("alignment", m.get<std::string>());
  const Json& dev = member(doc, "deviation", w);
  const Where dw = w / "deviation";
  const Json& overall = member(dev, "overall", dw);
  auto extreme = [&](const Json& stats, const Where& sw, const char* which) {
    const std::string key = std::string(which) + "_mm";
    const double value = number(stats, key, sw);
    const double u = number(stats, "u_" + key, sw);
    return quantity(std::string("deviation.") + which, value, u, 2.0 * u, 2.0, nullptr, 0.9545,
                    "combined point and pose covariance, k = 2 (normal)");
  };
  const Json& icp = member(doc, "icp", w);
  // A pass of an ICP that did not converge is inconclusive (as tracemet align's own verdict).
  const bool converged =
      icp.is_null() || boolean(member(icp, "summary", w / "icp"), "converged", w / "icp" / "summary");
  auto final_verdict = [&](const Json& stats, const Where& sw) -> Json {
    const auto it = stats.find("verdict");
    if (it == stats.end() || it->is_null()) return nullptr;
    const std::string v = verdict_value(stats, "verdict", sw);
    return !converged && v == "pass" ? "inconclusive" : v;
  };
  auto statistics = [&](const Json& stats, const Where& sw) -> Json {
    if (stats.is_null()) return nullptr;
    Json s = {{"points", count(stats, "points", sw)}};
    for (const char* key : {"mean_mm", "std_mm", "rms_mm", "p5_mm", "p50_mm", "p95_mm",
                            "median_abs_mm"})
      s[key] = number(stats, key, sw);
    s["fraction_within_tolerance"] = number_or_null(stats, "fraction_within_tolerance", sw);
    s["verdict"] = final_verdict(stats, sw);
    const auto md = stats.find("max_decision");
    s["tolerance_mm"] = md != stats.end() && md->is_object()
                            ? interval_or_null(*md, "tolerance", sw / "max_decision")
                            : Json(nullptr);
    s["rule"] = md != stats.end() && md->is_object() ? Json(string(*md, "rule", sw / "max_decision"))
                                                    : Json(nullptr);
    s["min"] = extreme(stats, sw, "min");
    s["max"] = extreme(stats, sw, "max");
    return s;
  };
  const Json overall_stats = statistics(overall, dw / "overall");
  if (overall_stats.is_null()) throw InputError((dw / "overall").str() + ": no statistics");
  Json regions = Json::array();
  if (dev.contains("regions")) {
    const Json& list = array(dev, "regions", dw);
    for (std::size_t i = 0; i < list.size(); ++i) {
      const Json& reg = list[i];
      const Where gw = (dw / "regions")[i];
      const Json& stats = member(reg, "statistics", gw);
      const bool empty = stats.is_null() || count(stats, "points", gw / "statistics") == 0;
      regions.push_back({{"name", string(reg, "name", gw)},
                         {"statistics", empty ? Json(nullptr) : statistics(stats, gw / "statistics")}});
    }
  }
  const Json& hist = member(dev, "histogram", dw);
  const Where hw = dw / "histogram";
  Json histogram = {{"lower_mm", number(hist, "lower_mm", hw)},
                    {"upper_mm", number(hist, "upper_mm", hw)},
                    {"below", count(hist, "below", hw)},
                    {"above", count(hist, "above", hw)},
                    {"counts", Json::array()}};
  if (!(histogram["upper_mm"].get<double>() > histogram["lower_mm"].get<double>()))
    throw InputError(hw.str() + ": upper_mm must be above lower_mm");
  const Json& counts = array(hist, "counts", hw);
  for (std::size_t i = 0; i < counts.size(); ++i)
    if (!counts[i].is_number() || counts[i].get<double>() < 0.0)
      throw InputError((hw / "counts")[i].str() + ": expected a non-negative count");
    else
      histogram["counts"].push_back(counts[i]);
  const Json& verdict = member(doc, "verdict", w);
  if (verdict.is_null()) {
    add_verdict("deviation", {{"verdict", "not_evaluated"},
                              {"rule", nullptr},
                              {"tolerance_mm", nullptr},
                              {"reason", "no tolerance given (--tolerance-mm)"}});
  } else {
    std::string value = verdict_value(verdict, "value", w / "verdict");
    if (!converged && value == "pass") value = "inconclusive";
    add_verdict("deviation", {{"verdict", value},
                              {"reason", string(verdict, "reason", w / "verdict")},
                              {"rule", overall_stats["rule"]},
                              {"tolerance_mm", overall_stats["tolerance_mm"]}});
  }
  const Json& map = member(doc, "deviation_map", w);
  Json map_entry = nullptr;
  if (!map.is_null()) {
    if (!map.is_string()) throw InputError((w / "deviation_map").str() + ": expected a path");
    const fs::path p = resolve(map.get<std::string>(), base);
    if (fs::exists(p)) {
      const std::string h = sha256_file_hex(p.string());
      add_input("deviation_map", p.string(), h);
      map_entry = {{"file", p.string()}, {"sha256", h}};
    } else {
      warn("report", "the deviation map " + map.get<std::string>() + " is missing");
    }
  }
  results_["deviation"] = {{"source", w.file},
                           {"cloud", cloud},
                           {"overall", overall_stats},
                           {"regions", regions},
                           {"histogram", histogram},
                           {"unmatched_points", member(dev, "unmatched_points", dw)},
                           {"sign_convention", member(dev, "sign_convention", dw)},
                           {"cad_from_scan", member(doc, "cad_from_scan", w)},
                           {"icp_summary", icp.is_null() ? Json(nullptr)
                                                         : member(icp, "summary", w / "icp")},
                           {"alignment", doc.value("alignment", Json(nullptr))},
                           {"point_covariance", member(doc, "point_covariance", w)},
                           {"deviation_map", map_entry}};
  for (const char* which : {"min", "max"}) {
    const Json& q = results_["deviation"]["overall"][which];
    budgets_.push_back({{"quantity", q["name"]},
                        {"unit", "mm"},
                        {"method", q["method"]},
                        {"u", q["u"]},
                        {"U", q["U"]},
                        {"k", q["k"]},
                        {"dof", nullptr},
                        {"coverage_probability", q["coverage_probability"]},
                        {"entries", Json::array()},
                        {"cross_term_share", 0.0},
                        {"note", "tracemet.alignment/1 records the combined u only"},
                        {"monte_carlo", {{"validated", nullptr}, {"status", "not run"}}}});
  }
}

void Builder::add_result(const std::string& path) {
  const Json doc = read_json_file(path);
  const std::string schema = schema_of(doc);
  const Where w{path, ""};
  const fs::path base = fs::path(path).parent_path();
  add_input("result", path, sha256_file_hex(path));
  if (schema == "tracemet.step_evaluation/1") {
    if (results_.contains("steps"))
      throw InputError(path + ": a second step evaluation; a report holds one of each kind");
    step_evaluation(doc, w, base);
  } else if (schema == "tracemet.flatness_evaluation/1") {
    if (results_.contains("flatness"))
      throw InputError(path + ": a second flatness result; a report holds one of each kind");
    flatness(doc, w, base);
  } else if (schema == "tracemet.alignment/1" || schema == "tracemet.alignment/1.1") {
    if (results_.contains("deviation"))
      throw InputError(path + ": a second alignment result; a report holds one of each kind");
    alignment(doc, w, base);
  } else {
    throw InputError(path + ": schema '" + schema +
                     "' is not a result that a report can hold (tracemet.step_evaluation/1, "
                     "tracemet.flatness_evaluation/1, tracemet.alignment/1)");
  }
}

std::string worst(const std::string& a, const std::string& b) {
  auto rank = [](const std::string& v) {
    return v == "fail" ? 3 : v == "inconclusive" ? 2 : v == "pass" ? 1 : 0;
  };
  return rank(a) >= rank(b) ? a : b;
}

Json Builder::finish() {
  std::string overall = "not_evaluated";
  int evaluated = 0;
  for (const Json& v : verdicts_) {
    const std::string s = v["verdict"].get<std::string>();
    if (s != "not_evaluated") ++evaluated;
    overall = worst(overall, s);
  }
  // A report with some quantities evaluated and others not says so; "pass" means every
  // evaluated quantity passed.
  std::string overall_reason =
      evaluated == 0 ? "no quantity has a tolerance"
                     : std::to_string(evaluated) + " of " + std::to_string(verdicts_.size()) +
                           " quantities evaluated against a tolerance; the worst verdict";
  const std::string part = !context_.part_id.empty() ? context_.part_id
                           : !artefact_id_.empty()   ? artefact_id_
                                                     : "unnamed part";
  Json report = {
      {"schema", kReportSchema},
      {"identification",
       {{"scan_id", scan_id_.empty() ? Json(nullptr) : Json(scan_id_)},
        {"part_id", part},
        {"artefact_id", artefact_id_.empty() ? Json(nullptr) : Json(artefact_id_)},
        {"operator", !context_.operator_name.empty() ? context_.operator_name : operator_from_scan_},
        {"station", context_.station},
        {"notes", context_.notes},
        {"report_time_utc", context_.report_time_utc}}},
      {"provenance",
       {{"software",
         {{"name", "tracemet"},
          {"version", TRACEMET_VERSION},
          {"git_commit", build_git_commit()},
          {"git_dirty", build_git_dirty()}}},
        {"command_line", context_.command_line},
        {"pipeline", context_.pipeline},
        {"inputs", inputs_},
        {"scan", scan_},
        {"reconstruction", reconstruction_},
        {"calibration", calibration_},
        {"certificate", certificate_},
        {"environment", environment_}}},
      {"results",
       {{"steps", results_.value("steps", Json(nullptr))},
        {"flatness", results_.value("flatness", Json(nullptr))},
        {"deviation", results_.value("deviation", Json(nullptr))}}},
      {"budgets", budgets_},
      {"verdicts",
       {{"overall",
         {{"verdict", overall},
          {"rule", "the worst verdict of the quantities evaluated against a tolerance (fail > "
                   "inconclusive > pass); quantities without a tolerance are not_evaluated and "
                   "listed"},
          {"reason", overall_reason}}},
        {"quantities", verdicts_}}},
      {"warnings", warnings_},
      {"timestamp_fields", Json::array({"identification.report_time_utc"})}};
  return report;
}

}  // namespace

Json build_report(const std::vector<std::string>& result_paths, const ReportContext& context) {
  if (result_paths.empty()) throw InputError("report: no result file given");
  Builder builder(context);
  for (const auto& p : result_paths) builder.add_result(p);
  return builder.finish();
}

std::string overall_verdict(const Json& report) {
  return report.at("verdicts").at("overall").at("verdict").get<std::string>();
}


}  // namespace tracemet::reports
