#include "evaluate/verification_plan.h"

#include <algorithm>
#include <filesystem>
#include <set>

#include "core/error.h"
#include "core/length_unit.h"

namespace tracemet {
namespace fs = std::filesystem;

namespace {

constexpr const char* kPlanSchema = "tracemet.verification_plan/1";

struct KindInfo {
  CheckKind kind;
  const char* name;
  bool one_sided;  // a range (>= 0): zone [0, MPE]
  bool percent;    // MPE in % of full scale
};

constexpr KindInfo kKinds[] = {
    {CheckKind::kStepError, "step_error", false, false},
    {CheckKind::kLinearity, "linearity", true, true},
    {CheckKind::kFlatnessError, "flatness_error", true, false},
    {CheckKind::kProbingForm, "probing_form", true, false},
    {CheckKind::kProbingSize, "probing_size", false, false},
    {CheckKind::kSphereSpacing, "sphere_spacing", false, false},
};

const KindInfo& info(CheckKind kind) {
  for (const KindInfo& k : kKinds)
    if (k.kind == kind) return k;
  throw Error("internal: unknown check kind");
}

bool artefact_fits(CheckKind kind, const ArtefactCertificate& cert) {
  switch (kind) {
    case CheckKind::kStepError:
    case CheckKind::kLinearity:
      return cert.is_step_artefact();
    case CheckKind::kFlatnessError:
      return cert.type == ArtefactType::kOpticalFlat;
    case CheckKind::kProbingForm:
    case CheckKind::kProbingSize:
      return cert.type == ArtefactType::kSphere;
    case CheckKind::kSphereSpacing:
      return cert.type == ArtefactType::kBallBar;
  }
  return false;
}

const char* needed_artefact(CheckKind kind) {
  switch (kind) {
    case CheckKind::kStepError:
    case CheckKind::kLinearity:
      return "a step_master or step_block";
    case CheckKind::kFlatnessError:
      return "an optical_flat";
    case CheckKind::kProbingForm:
    case CheckKind::kProbingSize:
      return "a sphere";
    case CheckKind::kSphereSpacing:
      return "a ball_bar";
  }
  return "";
}

// The plan directory / `value`, for relative paths.
std::string resolve(const std::string& plan_path, const std::string& value) {
  return (fs::path(plan_path).parent_path() / value).lexically_normal().string();
}

// Reads the path member `key` and requires it to exist (as a directory when `directory`).
std::string existing_path(JsonObjectReader& r, const std::string& key, const std::string& plan_path,
                          bool directory) {
  const std::string value = r.string(key);
  const std::string path = resolve(plan_path, value);
  std::error_code ec;
  if (!fs::exists(path, ec))
    throw InputError(r.where(key) + ": no such " + (directory ? "directory" : "file") + " '" +
                     path + "'");
  if (directory != fs::is_directory(path, ec))
    throw InputError(r.where(key) + ": '" + path + "' is " +
                     (directory ? "not a directory" : "a directory, expected a file"));
  return path;
}

PlanArtefact read_artefact(const std::string& id, const Json& json, const std::string& where,
                           const std::string& plan_path) {
  JsonObjectReader r(json, where);
  PlanArtefact a;
  a.id = id;
  a.certificate_path = existing_path(r, "certificate", plan_path, false);
  r.finish();
  try {
    a.certificate = read_artefact_certificate(a.certificate_path);
  } catch (const InputError& e) {
    throw InputError(r.where("certificate") + ": " + e.what());
  } catch (const IoError& e) {
    throw IoError(r.where("certificate") + ": " + e.what());
  }
  return a;
}

PlanScan read_scan(const std::string& id, const Json& json, const std::string& where,
                   const std::string& plan_path, const PlanReadOptions& options) {
  JsonObjectReader r(json, where);
  PlanScan s;
  s.id = id;
  const std::string type = r.string("type");
  if (type == "recorded") {
    s.source = ScanSource::kRecorded;
    s.scan_dir = existing_path(r, "dir", plan_path, true);
    std::error_code ec;
    if (!fs::is_regular_file(fs::path(s.scan_dir) / "scan.json", ec))
      throw InputError(r.where("dir") + ": '" + s.scan_dir +
                       "' is not a scan directory (no scan.json)");
    s.calibration_path = existing_path(r, "calibration", plan_path, false);
  } else if (type == "simulated") {
    s.source = ScanSource::kSimulated;
    const bool has_config = r.has("config"), has_preset = r.has("preset");
    if (has_config == has_preset)
      throw InputError(where +
                       ": a simulated scan needs exactly one of 'config' (a sensor "
                       "config file) and 'preset' (a preset name)");
    if (has_config) s.sensor_config_path = existing_path(r, "config", plan_path, false);
    if (has_preset) {
      s.sensor_preset = r.string("preset");
      const auto& known = options.known_sensor_presets;
      if (!known.empty() && std::find(known.begin(), known.end(), s.sensor_preset) == known.end()) {
        std::string list;
        for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
        throw InputError(r.where("preset") + ": unknown sensor preset '" + s.sensor_preset +
                         "' (known: " + list + ")");
      }
    }
    const long long seed = r.integer("seed");
    if (seed < 0) throw InputError(r.where("seed") + ": must be >= 0");
    s.seed = static_cast<std::uint64_t>(seed);
    if (r.has("calibration"))
      s.calibration_path = existing_path(r, "calibration", plan_path, false);
    if (r.has("fault")) {
      JsonObjectReader f = r.object("fault");
      s.fault.given = true;
      s.fault.laser_plane_tilt_deg = f.number_or("laser_plane_tilt_deg", 0.0);
      s.fault.stage_direction_deg = f.number_or("stage_direction_deg", 0.0);
      s.fault.magnification_relative = f.number_or("magnification_relative", 0.0);
      f.finish();
    }
  } else {
    throw InputError(r.where("type") + ": unknown scan type '" + type +
                     "' (recorded or simulated)");
  }
  r.finish();
  return s;
}

// The MPE of a check: exactly one of mpe_um, mpe_mm, mpe_percent, {"value", "unit"}.
void read_mpe(JsonObjectReader& r, PlanCheck& c) {
  const bool percent_kind = info(c.kind).percent;
  std::vector<std::string> given;
  for (const char* key : {"mpe", "mpe_um", "mpe_mm", "mpe_percent"})
    if (r.has(key)) given.push_back(key);
  const std::string forms = percent_kind
                                ? "'mpe_percent' or {\"value\": ..., \"unit\": \"percent\"}"
                                : "'mpe_um', 'mpe_mm' or {\"value\": ..., \"unit\": \"um\"}";
  if (given.empty())
    throw InputError(r.where() + ": missing MPE: give it with its unit, as " + forms);
  if (given.size() > 1)
    throw InputError(r.where() + ": more than one MPE ('" + given[0] + "', '" + given[1] + "')");
  const std::string key = given[0];
  double value = 0.0;
  bool percent = false;
  if (key == "mpe") {
    const Json& m = r.raw("mpe");
    if (!m.is_object())
      throw InputError(r.where("mpe") + ": an MPE without a unit (" + m.dump() + "): give " +
                       forms);
    JsonObjectReader mr(m, r.where("mpe"));
    value = mr.number("value");
    const std::string unit = mr.string("unit");
    mr.finish();
    if (unit == "percent" || unit == "%") {
      percent = true;
    } else {
      value *= mm_per_unit(parse_length_unit(unit, mr.where("unit")));
    }
  } else {
    value = r.number(key);
    percent = key == "mpe_percent";
    if (key == "mpe_um") value *= mm_per_unit(LengthUnit::kMicrometre);
  }
  if (!(value > 0)) throw InputError(r.where(key) + ": must be > 0");
  if (percent != percent_kind)
    throw InputError(r.where(key) + ": a " + to_string(c.kind) + " MPE is " +
                     (percent_kind ? "a percentage of full scale" : "a length") + ": give " +
                     forms);
  c.mpe = value;
  c.mpe_is_percent = percent;
  c.tolerance = mpe_tolerance_zone(c.kind, value);
}

PlanCheck read_check(const Json& json, const std::string& where, const VerificationPlan& plan) {
  JsonObjectReader r(json, where);
  PlanCheck c;
  c.kind = parse_check_kind(r.string("kind"), r.where("kind"));
  c.id = r.string_or("id", to_string(c.kind));
  if (c.id.empty()) throw InputError(r.where("id") + ": must not be empty");
  c.artefact_id = r.string("artefact");
  c.scan_id = r.string("scan");
  auto known_ids = [](const auto& items) {
    std::string list;
    for (const auto& i : items) list += (list.empty() ? "" : ", ") + i.id;
    return list;
  };
  const auto artefact = std::find_if(plan.artefacts.begin(), plan.artefacts.end(),
                                     [&](const PlanArtefact& a) { return a.id == c.artefact_id; });
  if (artefact == plan.artefacts.end())
    throw InputError(r.where("artefact") + ": unknown artefact '" + c.artefact_id +
                     "' (the plan's artefacts: " + known_ids(plan.artefacts) + ")");
  if (std::none_of(plan.scans.begin(), plan.scans.end(),
                   [&](const PlanScan& s) { return s.id == c.scan_id; }))
    throw InputError(r.where("scan") + ": unknown scan '" + c.scan_id +
                     "' (the plan's scans: " + known_ids(plan.scans) + ")");
  const ArtefactCertificate& cert = artefact->certificate;
  if (!artefact_fits(c.kind, cert))
    throw InputError(r.where("artefact") + ": a " + to_string(c.kind) + " check needs " +
                     needed_artefact(c.kind) + " certificate, '" + c.artefact_id + "' is a " +
                     to_string(cert.type));
  if (c.kind == CheckKind::kProbingForm && !cert.form)
    throw InputError(r.where("artefact") + ": a probing_form check needs the sphere's certified "
                     "form deviation, and the certificate " + artefact->certificate_path +
                     " of '" + c.artefact_id + "' has no \"form\" (artefacts/README.md)");

  if (c.kind == CheckKind::kStepError) {
    const Json& steps = r.raw("steps");
    if (steps.is_string() && steps.get<std::string>() == "all") {
      for (const CertifiedValue& s : cert.steps) c.steps.push_back(s.name);
    } else {
      c.steps = r.strings("steps");
      if (c.steps.empty()) throw InputError(r.where("steps") + ": \"all\" or a non-empty list");
      std::set<std::string> seen;
      for (const std::string& name : c.steps) {
        if (!seen.insert(name).second)
          throw InputError(r.where("steps") + ": step '" + name + "' is listed twice");
        if (std::none_of(cert.steps.begin(), cert.steps.end(),
                         [&](const CertifiedValue& s) { return s.name == name; }))
          throw InputError(r.where("steps") + ": step '" + name + "' is not in the certificate " +
                           artefact->certificate_path);
      }
    }
  }
  read_mpe(r, c);
  c.decision_rule = r.has("decision_rule")
                        ? parse_decision_rule(r.string("decision_rule"), r.where("decision_rule"))
                        : plan.decision_rule;
  c.mpe_source = r.string_or("mpe_source", "");
  r.finish();
  return c;
}

}  // namespace

std::string to_string(CheckKind kind) { return info(kind).name; }

CheckKind parse_check_kind(const std::string& name, const std::string& where) {
  std::string list;
  for (const KindInfo& k : kKinds) {
    if (name == k.name) return k.kind;
    list += (list.empty() ? "" : ", ") + std::string(k.name);
  }
  throw InputError(where + ": unknown check kind '" + name + "' (known: " + list + ")");
}

ToleranceZone mpe_tolerance_zone(CheckKind kind, double mpe) {
  const ToleranceZone symmetric = ToleranceZone::symmetric(mpe);  // validates mpe > 0
  return info(kind).one_sided ? ToleranceZone{0.0, mpe} : symmetric;
}

std::vector<std::string> PlanCheck::history_check_ids() const {
  if (kind != CheckKind::kStepError) return {id};
  std::vector<std::string> ids;
  for (const std::string& s : steps) ids.push_back(id + "." + s);
  return ids;
}

const PlanArtefact& VerificationPlan::artefact(const std::string& artefact_id) const {
  for (const PlanArtefact& a : artefacts)
    if (a.id == artefact_id) return a;
  throw Error("internal: plan " + id + " has no artefact '" + artefact_id + "'");
}

const PlanScan& VerificationPlan::scan(const std::string& scan_id) const {
  for (const PlanScan& s : scans)
    if (s.id == scan_id) return s;
  throw Error("internal: plan " + id + " has no scan '" + scan_id + "'");
}

VerificationPlan verification_plan_from_json(const Json& json, const std::string& plan_path,
                                             const PlanReadOptions& options) {
  JsonObjectReader r(json, plan_path);
  VerificationPlan plan;
  plan.path = plan_path;
  const std::string schema = r.string("schema");
  if (schema != kPlanSchema)
    throw InputError(r.where("schema") + ": unknown schema '" + schema + "' (expected " +
                     kPlanSchema + ")");
  plan.id = r.string("id");
  if (plan.id.empty()) throw InputError(r.where("id") + ": must not be empty");
  plan.description = r.string_or("description", "");
  plan.decision_rule = parse_decision_rule(r.string("decision_rule"), r.where("decision_rule"));

  auto members = [&](const std::string& key) -> const Json& {
    const Json& j = r.raw(key);
    if (!j.is_object() || j.empty())
      throw InputError(r.where(key) + ": expected a non-empty object {id: {...}}");
    return j;
  };
  for (const auto& [id, item] : members("artefacts").items())
    plan.artefacts.push_back(read_artefact(id, item, r.where("artefacts") + "." + id, plan_path));
  for (const auto& [id, item] : members("scans").items())
    plan.scans.push_back(read_scan(id, item, r.where("scans") + "." + id, plan_path, options));

  const Json& checks = r.raw("checks");
  if (!checks.is_array() || checks.empty())
    throw InputError(r.where("checks") + ": expected a non-empty array of checks");
  std::set<std::string> ids;
  for (std::size_t i = 0; i < checks.size(); ++i) {
    const std::string where = r.where("checks") + "[" + std::to_string(i) + "]";
    PlanCheck c = read_check(checks[i], where, plan);
    if (!ids.insert(c.id).second)
      throw InputError(where + ".id: check id '" + c.id +
                       "' is used twice (an omitted id is the kind)");
    plan.checks.push_back(std::move(c));
  }
  r.finish();
  return plan;
}

VerificationPlan read_verification_plan(const std::string& path, const PlanReadOptions& options) {
  return verification_plan_from_json(read_json_file(path), path, options);
}

}  // namespace tracemet
