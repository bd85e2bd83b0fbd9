#include "evaluate/frame_chain.h"

#include <cmath>
#include <map>
#include <set>

#include "core/error.h"

namespace tracemet {
namespace {

constexpr const char* kMasterSchema = "tracemet.master_part/1";

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

// A product of independent uncertain transforms (each factor one of `inputs` or its inverse),
// with its first-order covariance: the exact Jacobian of each factor, summed per input.
struct Factor {
  std::size_t input;
  bool inverted;
};

UncertainTransform product(const std::vector<UncertainTransform>& inputs,
                           const std::vector<Factor>& factors) {
  const std::size_t k = factors.size();
  std::vector<Eigen::Isometry3d> f(k);
  for (std::size_t j = 0; j < k; ++j) {
    const Eigen::Isometry3d& v = inputs[factors[j].input].value;
    f[j] = factors[j].inverted ? v.inverse() : v;
  }
  std::vector<Eigen::Isometry3d> prefix(k + 1, Eigen::Isometry3d::Identity());
  std::vector<Eigen::Isometry3d> suffix(k + 1, Eigen::Isometry3d::Identity());
  for (std::size_t j = 0; j < k; ++j) prefix[j + 1] = prefix[j] * f[j];
  for (std::size_t j = k; j-- > 0;) suffix[j] = f[j] * suffix[j + 1];
  std::vector<Matrix6d> jac(inputs.size(), Matrix6d::Zero());
  for (std::size_t j = 0; j < k; ++j) {
    // prefix · (f_j · suffix): δ of the whole by δ of f_j (uncertain_transform.h).
    Matrix6d d =
        product_jacobian_right(prefix[j]) * product_jacobian_left(f[j], suffix[j + 1]);
    if (factors[j].inverted) d = d * inverse_jacobian(inputs[factors[j].input].value);
    jac[factors[j].input] += d;
  }
  UncertainTransform out;
  out.value = prefix[k];
  for (std::size_t v = 0; v < inputs.size(); ++v)
    out.covariance += jac[v] * inputs[v].covariance * jac[v].transpose();
  out.covariance = 0.5 * (out.covariance + out.covariance.transpose());
  return out;
}

std::string scan_where(const std::string& set, const ElementScan& s) {
  return set + " scan at robot position " + std::to_string(s.robot_position) + " (element '" +
         s.element_id + "')";
}

std::string element_list(const MasterPart& master) {
  std::string s;
  for (const auto& e : master.elements) s += (s.empty() ? "" : ", ") + e.element_id;
  return s;
}

// Scans of one set by robot position, validated against the master part.
std::map<int, const ElementScan*> index_scans(const std::vector<ElementScan>& scans,
                                              const std::string& set, const MasterPart& master,
                                              double rotation_tolerance) {
  std::map<int, const ElementScan*> by_position;
  for (const ElementScan& s : scans) {
    const std::string where = scan_where(set, s);
    if (s.robot_position < 0) throw InputError(where + ": robot positions are >= 0");
    if (!by_position.emplace(s.robot_position, &s).second)
      throw InputError(where + ": robot position " + std::to_string(s.robot_position) +
                       " appears twice in the " + set + " scans");
    if (!master.find(s.element_id))
      throw InputError(where + ": element '" + s.element_id + "' is not in master part '" +
                       master.id + "' (elements: " + element_list(master) + ")");
    check_uncertain_transform(s.lts_from_element, rotation_tolerance, where + ": lts_from_element");
  }
  if (!by_position.count(0))
    throw InputError("the " + set +
                     " scans have no robot position 0: position 0 must scan the element that "
                     "materialises the part frame");
  return by_position;
}

}  // namespace

const CertifiedElementFrame* MasterPart::find(const std::string& element_id) const {
  for (const auto& e : elements)
    if (e.element_id == element_id) return &e;
  return nullptr;
}

MasterPart master_part_from_json(const Json& json, const std::string& where) {
  JsonObjectReader r(json, where);
  MasterPart m;
  const std::string schema = r.string("schema");
  if (schema != kMasterSchema)
    throw InputError(r.where("schema") + ": expected \"" + kMasterSchema + "\", got \"" + schema +
                     "\"");
  m.id = r.string("id");
  if (m.id.empty()) throw InputError(r.where("id") + ": must not be empty");
  m.measured_by = r.string("measured_by");
  m.date = r.string("date");
  m.note = r.string_or("note", "");
  const Json& elements = r.raw("elements");
  const std::string ew = r.where("elements");
  if (!elements.is_array() || elements.empty())
    throw InputError(ew + ": expected a non-empty array of elements");
  for (std::size_t k = 0; k < elements.size(); ++k) {
    const std::string at = ew + "[" + std::to_string(k) + "]";
    JsonObjectReader e(elements[k], at);
    CertifiedElementFrame f;
    f.element_id = e.string("id");
    if (f.element_id.empty()) throw InputError(e.where("id") + ": must not be empty");
    if (m.find(f.element_id))
      throw InputError(e.where("id") + ": element '" + f.element_id + "' appears twice");
    f.part_from_element =
        uncertain_transform_from_json(e.raw("part_from_element"), e.where("part_from_element"));
    e.finish();
    m.elements.push_back(f);
  }
  r.finish();
  return m;
}

MasterPart read_master_part(const std::string& path) {
  return master_part_from_json(read_json_file(path), path);
}

Json to_json(const MasterPart& m) {
  Json elements = Json::array();
  for (const auto& e : m.elements)
    elements.push_back({{"id", e.element_id}, {"part_from_element", to_json(e.part_from_element)}});
  Json j = {{"schema", kMasterSchema},
            {"id", m.id},
            {"measured_by", m.measured_by},
            {"date", m.date},
            {"elements", elements}};
  if (!m.note.empty()) j["note"] = m.note;
  return j;
}

void FrameChainOptions::validate() const {
  const std::string w = "frame chain options";
  require(std::isfinite(repeatability_rotation_rad) && repeatability_rotation_rad >= 0, w,
          "repeatability_rotation_rad must be >= 0");
  require(std::isfinite(repeatability_translation_mm) && repeatability_translation_mm >= 0, w,
          "repeatability_translation_mm must be >= 0");
  require(std::isfinite(rotation_tolerance) && rotation_tolerance > 0 && rotation_tolerance <= 1e-3,
          w, "rotation_tolerance must be in (0, 1e-3]");
}

FrameChainResult chain_production_elements(const MasterPart& master,
                                           const std::vector<ElementScan>& master_scans,
                                           const std::vector<ElementScan>& production_scans,
                                           const FrameChainOptions& options) {
  options.validate();
  std::set<std::string> ids;
  for (const auto& e : master.elements) {
    const std::string where = "master part '" + master.id + "' element '" + e.element_id + "'";
    if (e.element_id.empty())
      throw InputError("master part '" + master.id + "': an element id is empty");
    if (!ids.insert(e.element_id).second) throw InputError(where + ": the id appears twice");
    check_uncertain_transform(e.part_from_element, options.rotation_tolerance,
                              where + ": part_from_element");
  }
  const auto master_at = index_scans(master_scans, "master", master, options.rotation_tolerance);
  const auto prod_at =
      index_scans(production_scans, "production", master, options.rotation_tolerance);
  for (const auto& [position, scan] : prod_at) {
    const auto m = master_at.find(position);
    if (m == master_at.end())
      throw InputError(scan_where("production", *scan) +
                       ": the master has no scan at this robot position, so eq 23 has no master "
                       "reference for it");
    if (m->second->element_id != scan->element_id)
      throw InputError(scan_where("production", *scan) + ": the master scan at robot position " +
                       std::to_string(position) + " is of element '" + m->second->element_id +
                       "': master and production must scan the same element at each position");
  }

  FrameChainResult result;
  FrameChainSummary& s = result.summary;
  s.master_id = master.id;
  s.part_frame_element = master_at.at(0)->element_id;
  const bool repeatability_known =
      options.repeatability_rotation_rad > 0 || options.repeatability_translation_mm > 0;
  if (!repeatability_known)
    s.warnings.push_back(
        "no robot repeatability given (FrameChainOptions::repeatability_*): the covariances "
        "contain only the cloud fits and the CMM certificate");
  for (const auto& [position, scan] : master_at)
    if (!prod_at.count(position))
      s.warnings.push_back("robot position " + std::to_string(position) + " (element '" +
                           scan->element_id + "'): no production scan, skipped");

  Matrix6d visit = Matrix6d::Zero();
  visit.topLeftCorner<3, 3>().diagonal().setConstant(
      std::pow(options.repeatability_rotation_rad, 2));
  visit.bottomRightCorner<3, 3>().diagonal().setConstant(
      std::pow(options.repeatability_translation_mm, 2));

  // Independent inputs: certified frames, then each scan (fit + visit), then R(i).
  std::vector<UncertainTransform> inputs;
  std::map<std::string, std::size_t> certified;
  for (const auto& e : master.elements) {
    certified[e.element_id] = inputs.size();
    inputs.push_back(e.part_from_element);
  }
  auto add_scan = [&](const ElementScan& scan) {
    UncertainTransform t = scan.lts_from_element;
    t.covariance += visit;
    inputs.push_back(t);
    return inputs.size() - 1;
  };
  const std::size_t m0 = add_scan(*master_at.at(0));
  const std::size_t p0 = add_scan(*prod_at.at(0));
  const std::size_t c0 = certified.at(s.part_frame_element);

  for (const auto& [position, scan] : prod_at) {
    const std::size_t mi = position == 0 ? m0 : add_scan(*master_at.at(position));
    const std::size_t pi = position == 0 ? p0 : add_scan(*scan);
    // R(i): the production visit's rigid motion in the LTS (about the LTS origin), from the
    // repeatability stated at the element origin t: g = [[I, 0], [[t]×, I]] δ.
    Matrix6d to_lts_origin = Matrix6d::Identity();
    to_lts_origin.bottomLeftCorner<3, 3>() = skew(scan->lts_from_element.value.translation());
    UncertainTransform r;
    r.covariance = to_lts_origin * visit * to_lts_origin.transpose();
    inputs.push_back(r);
    const std::size_t ri = inputs.size() - 1;
    const std::size_t cn = certified.at(scan->element_id);
    std::vector<Factor> chain = {{c0, false}, {p0, true},  {m0, false},
                                 {c0, true},  {cn, false}, {mi, true}};
    ChainedElement out;
    out.robot_position = position;
    out.element_id = scan->element_id;
    chain.push_back({ri, false});
    out.part_from_lts = product(inputs, chain);
    chain.back() = {pi, false};
    out.part_from_element = product(inputs, chain);
    result.elements.push_back(out);
  }
  s.positions_chained = result.elements.size();
  s.status = "ok";
  return result;
}

Json to_json(const FrameChainOptions& o) {
  return {{"repeatability_rotation_rad", o.repeatability_rotation_rad},
          {"repeatability_translation_mm", o.repeatability_translation_mm},
          {"rotation_tolerance", o.rotation_tolerance}};
}

Json to_json(const FrameChainResult& r) {
  Json elements = Json::array();
  for (const auto& e : r.elements)
    elements.push_back({{"robot_position", e.robot_position},
                        {"element_id", e.element_id},
                        {"part_from_element", to_json(e.part_from_element)},
                        {"part_from_lts", to_json(e.part_from_lts)}});
  const FrameChainSummary& s = r.summary;
  return {{"summary",
           {{"status", s.status},
            {"master_id", s.master_id},
            {"part_frame_element", s.part_frame_element},
            {"positions_chained", s.positions_chained},
            {"warnings", s.warnings}}},
          {"elements", elements}};
}

}  // namespace tracemet
