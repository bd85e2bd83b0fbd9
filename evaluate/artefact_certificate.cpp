#include "evaluate/artefact_certificate.h"

#include <cmath>
#include <set>

#include "core/error.h"

namespace tracemet {

namespace {

constexpr const char* kSchema = "tracemet.artefact_certificate/1";

ArtefactType parse_type(const std::string& name, const std::string& where) {
  for (ArtefactType t : {ArtefactType::kStepMaster, ArtefactType::kStepBlock,
                         ArtefactType::kOpticalFlat, ArtefactType::kSphere, ArtefactType::kBallBar})
    if (to_string(t) == name) return t;
  throw InputError(where + ": unknown artefact type '" + name +
                   "' (known: step_master, step_block, optical_flat, sphere, ball_bar)");
}

void require_field(bool ok, const std::string& where, const std::string& what) {
  if (!ok) throw InputError(where + ": " + what);
}

std::string nonempty_string(JsonObjectReader& r, const std::string& key) {
  std::string s = r.string(key);
  require_field(!s.empty(), r.where(key), "must not be empty");
  return s;
}

// U and k of a certified value ("U_um", "k").
void read_uncertainty(JsonObjectReader& r, CertifiedValue* v) {
  const double u_um = r.number("U_um");
  require_field(u_um > 0, r.where("U_um"), "must be > 0 (a certified value has an uncertainty)");
  v->expanded_uncertainty_mm = u_um * 1e-3;
  v->coverage_factor = r.number("k");
  require_field(v->coverage_factor > 0 && v->coverage_factor <= 10, r.where("k"),
                "must be in (0, 10]");
}

// A step: {name, nominal_um, calibrated_um, U_um, k}.
CertifiedValue read_step(const Json& json, const std::string& where) {
  JsonObjectReader r(json, where);
  CertifiedValue v;
  v.name = nonempty_string(r, "name");
  v.nominal_mm = r.number("nominal_um") * 1e-3;
  v.calibrated_mm = r.number("calibrated_um") * 1e-3;
  require_field(v.nominal_mm != 0, r.where("nominal_um"),
                "must not be 0 (a step at the reference level's height is the reference itself)");
  read_uncertainty(r, &v);
  r.finish();
  return v;
}

// A length quantity in mm with U in µm: {nominal_mm, calibrated_mm, U_um, k}.
CertifiedValue read_length(JsonObjectReader& parent, const std::string& key) {
  JsonObjectReader r = parent.object(key);
  CertifiedValue v;
  v.name = key;
  v.nominal_mm = r.number("nominal_mm");
  v.calibrated_mm = r.number("calibrated_mm");
  require_field(v.nominal_mm > 0, r.where("nominal_mm"), "must be > 0");
  require_field(v.calibrated_mm > 0, r.where("calibrated_mm"), "must be > 0");
  read_uncertainty(r, &v);
  r.finish();
  return v;
}

// A form range (a flat's flatness, a sphere's form deviation) {calibrated_um, U_um, k}; its
// nominal is 0 (the perfect form).
CertifiedValue read_form_range(JsonObjectReader& parent, const std::string& key) {
  JsonObjectReader r = parent.object(key);
  CertifiedValue v;
  v.name = key;
  v.calibrated_mm = r.number("calibrated_um") * 1e-3;
  require_field(v.calibrated_mm >= 0, r.where("calibrated_um"), "must be >= 0");
  read_uncertainty(r, &v);
  r.finish();
  return v;
}

Json uncertainty_json(const CertifiedValue& v) {
  return {{"U_um", v.expanded_uncertainty_mm * 1e3}, {"k", v.coverage_factor}};
}

}  // namespace

std::string to_string(ArtefactType type) {
  switch (type) {
    case ArtefactType::kStepMaster: return "step_master";
    case ArtefactType::kStepBlock: return "step_block";
    case ArtefactType::kOpticalFlat: return "optical_flat";
    case ArtefactType::kSphere: return "sphere";
    case ArtefactType::kBallBar: return "ball_bar";
  }
  return "unknown";
}

ArtefactCertificate artefact_certificate_from_json(const Json& json, const std::string& where) {
  JsonObjectReader r(json, where);
  ArtefactCertificate c;
  const std::string schema = r.string("schema");
  if (schema != kSchema)
    throw InputError(r.where("schema") + ": expected \"" + kSchema + "\", got \"" + schema + "\"");
  c.type = parse_type(r.string("type"), r.where("type"));
  c.id = nonempty_string(r, "id");
  c.maker = nonempty_string(r, "maker");
  c.model = nonempty_string(r, "model");
  c.serial = nonempty_string(r, "serial");
  c.certificate_number = nonempty_string(r, "certificate_number");
  c.calibrating_lab = nonempty_string(r, "calibrating_lab");
  c.date = nonempty_string(r, "date");
  c.note = r.string_or("note", "");
  c.reference_temperature_c = r.number("reference_temperature_C");
  require_field(c.reference_temperature_c > -50 && c.reference_temperature_c < 100,
                r.where("reference_temperature_C"), "must be in (-50, 100) °C");
  c.cte_per_k = r.number("cte_per_K");
  require_field(c.cte_per_k >= 0 && c.cte_per_k < 1e-3, r.where("cte_per_K"),
                "must be in [0, 1e-3) 1/K (e.g. 7.9e-6 for zirconia ceramic)");
  c.u_cte_per_k = r.number("u_cte_per_K");
  require_field(c.u_cte_per_k >= 0 && c.u_cte_per_k < 1e-3, r.where("u_cte_per_K"),
                "must be in [0, 1e-3) 1/K (standard uncertainty of cte_per_K)");

  if (c.is_step_artefact()) {
    c.reference_level = nonempty_string(r, "reference_level");
    const Json& steps = r.raw("steps");
    const std::string steps_where = r.where("steps");
    require_field(steps.is_array(), steps_where, "must be an array of steps");
    require_field(!steps.empty(), steps_where, "must hold at least one step");
    std::set<std::string> names = {c.reference_level};
    for (std::size_t i = 0; i < steps.size(); ++i) {
      const std::string w = steps_where + "[" + std::to_string(i) + "]";
      CertifiedValue v = read_step(steps[i], w);
      if (!names.insert(v.name).second)
        throw InputError(w + ".name: '" + v.name + "' is used twice" +
                         (v.name == c.reference_level ? " (it is the reference_level)" : ""));
      for (const auto& other : c.steps)
        if (std::abs(other.nominal_mm - v.nominal_mm) < 1e-9)
          throw InputError(w + ".nominal_um: same nominal height as step '" + other.name +
                           "' (levels must be distinguishable by height)");
      c.steps.push_back(v);
    }
  } else if (c.type == ArtefactType::kOpticalFlat) {
    c.certified = read_form_range(r, "flatness");
    c.aperture_mm = r.number("aperture_mm");
    require_field(c.aperture_mm > 0, r.where("aperture_mm"), "must be > 0");
  } else if (c.type == ArtefactType::kSphere) {
    c.certified = read_length(r, "diameter");
    if (r.has("form")) c.form = read_form_range(r, "form");
  } else {
    c.certified = read_length(r, "centre_distance");
    c.ball_diameter_mm = r.number("ball_diameter_mm");
    require_field(c.ball_diameter_mm > 0, r.where("ball_diameter_mm"), "must be > 0");
  }
  r.finish();
  return c;
}

ArtefactCertificate read_artefact_certificate(const std::string& path) {
  return artefact_certificate_from_json(read_json_file(path), path);
}

Json to_json(const ArtefactCertificate& c) {
  Json j = {{"schema", kSchema},
            {"type", to_string(c.type)},
            {"id", c.id},
            {"maker", c.maker},
            {"model", c.model},
            {"serial", c.serial},
            {"certificate_number", c.certificate_number},
            {"calibrating_lab", c.calibrating_lab},
            {"date", c.date},
            {"reference_temperature_C", c.reference_temperature_c},
            {"cte_per_K", c.cte_per_k},
            {"u_cte_per_K", c.u_cte_per_k}};
  if (!c.note.empty()) j["note"] = c.note;
  if (c.is_step_artefact()) {
    j["reference_level"] = c.reference_level;
    Json steps = Json::array();
    for (const auto& s : c.steps) {
      Json step = {{"name", s.name},
                   {"nominal_um", s.nominal_mm * 1e3},
                   {"calibrated_um", s.calibrated_mm * 1e3}};
      step.update(uncertainty_json(s));
      steps.push_back(step);
    }
    j["steps"] = steps;
  } else if (c.certified) {
    const CertifiedValue& v = *c.certified;
    Json value;
    if (c.type == ArtefactType::kOpticalFlat) {
      value = {{"calibrated_um", v.calibrated_mm * 1e3}};
      j["aperture_mm"] = c.aperture_mm;
    } else {
      value = {{"nominal_mm", v.nominal_mm}, {"calibrated_mm", v.calibrated_mm}};
      if (c.type == ArtefactType::kBallBar) j["ball_diameter_mm"] = c.ball_diameter_mm;
    }
    value.update(uncertainty_json(v));
    j[v.name] = value;
  }
  if (c.form) {
    Json form = {{"calibrated_um", c.form->calibrated_mm * 1e3}};
    form.update(uncertainty_json(*c.form));
    j["form"] = form;
  }
  return j;
}

}  // namespace tracemet
