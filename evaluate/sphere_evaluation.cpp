#include "evaluate/sphere_evaluation.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "evaluate/cloud_point_terms.h"
#include "evaluate/range_monte_carlo.h"
#include "triangulate/point_model.h"
#include "uncertainty/input_set.h"
#include "uncertainty/model.h"
#include "uncertainty/uncertainty_json.h"

namespace tracemet {
namespace un = uncertainty;

void SphereEvaluationOptions::validate() const {
  const std::string w = "sphere evaluation options: ";
  require(!temperature_c || std::isfinite(*temperature_c), w + "temperature_c", "must be finite");
  require(std::isfinite(u_temperature_k) && u_temperature_k >= 0.0, w + "u_temperature_k",
          "must be >= 0");
  require(coverage_probability > 0.0 && coverage_probability < 1.0, w + "coverage_probability",
          "must be in (0, 1)");
  require(!mpe_mm || (std::isfinite(*mpe_mm) && *mpe_mm > 0.0), w + "mpe_mm", "must be > 0");
  require(std::isfinite(max_stripe_mismatch_px) && max_stripe_mismatch_px > 0.0,
          w + "max_stripe_mismatch_px", "must be > 0");
  require(!form_mpe_mm || (std::isfinite(*form_mpe_mm) && *form_mpe_mm > 0.0), w + "form_mpe_mm",
          "must be > 0");
  try {
    probing_form.validate();
  } catch (const InputError& e) {
    throw InputError(w + "probing_form: " + e.what());
  }
}

namespace {

// The model of the header. Inputs [δ_0 (4)] .. [δ_{S−1} (4)] [ϑ (N)] [T, α]? [C]; outputs
// ball bar [L, SD, D_A, D_B], sphere [D, PS]. Sphere parameters in the order cx cy cz r.
struct SphereModel {
  bool ball_bar = true;
  int calibration_parameters = 0;
  bool thermal = false;
  double reference_temperature_c = 20.0;
  std::vector<Eigen::Vector4d> fitted;
  std::vector<Eigen::Matrix<double, 4, Eigen::Dynamic>> sensitivity;
  Eigen::VectorXd theta;

  template <typename T>
  bool operator()(const T* x, T* y) const {
    using std::sqrt;
    const int spheres = static_cast<int>(fitted.size());
    const int n = calibration_parameters;
    const int calib = 4 * spheres;
    T p[2][4];
    for (int s = 0; s < spheres; ++s)
      for (int c = 0; c < 4; ++c) {
        p[s][c] = T(fitted[s][c]) + x[4 * s + c];
        for (int t = 0; t < n; ++t)
          p[s][c] += T(sensitivity[s](c, t)) * (x[calib + t] - T(theta(t)));
      }
    T factor = T(1.0);
    if (thermal)
      factor = T(1.0) - x[calib + n + 1] * (x[calib + n] - T(reference_temperature_c));
    const T& certified = x[calib + n + (thermal ? 2 : 0)];
    if (ball_bar) {
      const T dx = p[1][0] - p[0][0], dy = p[1][1] - p[0][1], dz = p[1][2] - p[0][2];
      y[0] = sqrt(dx * dx + dy * dy + dz * dz) * factor;
      y[1] = y[0] - certified;
      y[2] = T(2.0) * p[0][3] * factor;
      y[3] = T(2.0) * p[1][3] * factor;
    } else {
      y[0] = T(2.0) * p[0][3] * factor;
      y[1] = y[0] - certified;
    }
    return true;
  }
};

}  // namespace

SphereEvaluation evaluate_spheres(const PointCloud& cloud, const ArtefactCertificate& certificate,
                                  const SheetOfLightSensor* sensor,
                                  const SphereEvaluationOptions& options) {
  options.validate();
  const bool ball_bar = certificate.type == ArtefactType::kBallBar;
  if (!ball_bar && certificate.type != ArtefactType::kSphere)
    throw InputError("sphere evaluation: certificate '" + certificate.id + "' is of type " +
                     to_string(certificate.type) + ", not a ball_bar or sphere");
  if (!certificate.certified)
    throw InputError("sphere evaluation: certificate '" + certificate.id +
                     "' has no certified value");
  const std::vector<Eigen::Vector3d>& pts = cloud.xyz;
  for (std::size_t i = 0; i < pts.size(); ++i)
    if (!pts[i].allFinite())
      throw InputError("sphere evaluation: cloud vertex " + std::to_string(i) +
                       " has a non-finite coordinate");
  SphereEvaluation ev;
  ev.options = options;
  ev.certificate_id = certificate.id;
  ev.certificate_number = certificate.certificate_number;
  ev.artefact_type = certificate.type;
  if (sensor) ev.calibration_id = sensor->id;
  SphereEvaluationSummary& summary = ev.summary;
  summary.cloud_points = pts.size();

  // 1. The spheres.
  const int count = ball_bar ? 2 : 1;
  SphereDetectionOptions detection = options.detection;
  detection.nominal_radius_mm =
      0.5 * (ball_bar ? certificate.ball_diameter_mm : certificate.certified->nominal_mm);
  std::vector<SphereFit> fits = detect_spheres(pts, count, detection);
  if (static_cast<int>(fits.size()) < count)
    throw InputError("sphere evaluation: found " + std::to_string(fits.size()) + " of the " +
                     std::to_string(count) + " spheres of '" + certificate.id +
                     "' (nominal radius " + std::to_string(detection.nominal_radius_mm) +
                     " mm within " + std::to_string(100.0 * detection.radius_tolerance_relative) +
                     " %, at least " + std::to_string(detection.min_inliers) +
                     " points within " + std::to_string(detection.inlier_distance_mm) +
                     " mm) in a cloud of " + std::to_string(pts.size()) + " points");
  if (ball_bar && fits[1].sphere.centre.x() < fits[0].sphere.centre.x()) std::swap(fits[0], fits[1]);

  // 2. Per-point terms; a single sphere is trimmed (0.3 %) and gives P_F.
  CloudPointTerms terms(cloud, sensor);
  summary.random_source = terms.random_source();
  const int n_theta = terms.calibration_parameters();
  if (!ball_bar) {
    SphereFit& f = fits[0];
    std::vector<bool> taken(pts.size(), false);
    for (std::size_t i : f.indices) taken[i] = true;
    const double shell = kNearShellFactor * detection.inlier_distance_mm;
    for (std::size_t i = 0; i < pts.size(); ++i)
      if (!taken[i] && std::abs((pts[i] - f.sphere.centre).norm() - f.sphere.radius) <= shell)
        ++summary.near_shell_points;
    const std::size_t allowance =
        largest_fraction_count(options.probing_form.outlier_fraction, f.indices.size());
    if (summary.near_shell_points > allowance)
      summary.warnings.push_back(
          std::to_string(summary.near_shell_points) + " points lie beyond the inlier distance (" +
          std::to_string(detection.inlier_distance_mm) + " mm) but within " +
          std::to_string(shell) + " mm of the sphere, more than the " +
          std::to_string(allowance) + " that removing " +
          std::to_string(100.0 * options.probing_form.outlier_fraction) +
          " % may take: if they are on the sphere, P_F is understated (raise the inlier distance, "
          "or take the stem or base out of the cloud)");
    std::vector<Eigen::Vector3d> sphere_points;
    std::vector<Eigen::Matrix3d> covariances;
    ProbingFormCalibration calibration;
    sphere_points.reserve(f.indices.size());
    const bool with_calibration = terms.calibration_term() && certificate.form;
    if (with_calibration) calibration.covariance = sensor->covariance;
    Eigen::Matrix3d c;
    Eigen::Matrix<double, 3, Eigen::Dynamic> j;
    for (std::size_t i : f.indices) {
      sphere_points.push_back(pts[i]);
      if (terms.random_covariance(i, &c)) covariances.push_back(c);
      if (with_calibration && terms.calibration_jacobian(i, &j)) calibration.point_jacobians.push_back(j);
    }
    if (covariances.size() != sphere_points.size()) covariances.clear();
    // A point that cannot be differentiated fails the evaluation in terms.finish().
    const bool calibration_complete =
        with_calibration && calibration.point_jacobians.size() == sphere_points.size();
    ProbingFormOptions form_options = options.probing_form;
    form_options.coverage_probability = options.coverage_probability;
    // Without a certified form there is no P_F: only the trimmed fit is wanted.
    if (!certificate.form) form_options.monte_carlo_trials = 0;
    ProbingFormResult form = evaluate_probing_form(
        sphere_points, covariances, f.sphere,
        certificate.form ? *certificate.form : CertifiedValue{}, form_options, f.indices,
        calibration_complete ? &calibration : nullptr);
    // The trimmed fit, with indices into the cloud.
    for (std::size_t& k : form.fit.indices) k = f.indices[k];
    for (std::size_t& k : form.removed) k = f.indices[k];
    f = form.fit;
    if (certificate.form) {
      if (!form.valid)
        summary.warnings.push_back("the probing form error P_F is not valid (" + form.status +
                                   "): no verdict");
      ev.probing_form = std::move(form);
    } else {
      summary.warnings.push_back("the certificate '" + certificate.id +
                                 "' states no form deviation: the probing form error P_F is not "
                                 "evaluated");
    }
  }
  if (ball_bar && options.form_mpe_mm)
    summary.warnings.push_back("a probing form MPE was given, but P_F is evaluated on a single "
                               "sphere, not on a ball bar: ignored");
  std::size_t used = 0;
  for (const SphereFit& f : fits) used += f.indices.size();
  summary.unused_points = pts.size() - used;

  // 3. Per sphere: random covariance (Type A, propagated) and calibration sensitivity.
  SphereModel model;
  model.ball_bar = ball_bar;
  model.calibration_parameters = n_theta;
  model.thermal = options.temperature_c.has_value();
  model.reference_temperature_c = certificate.reference_temperature_c;
  std::vector<Eigen::Matrix4d> v_random(count), v_prop(count), v_a(count);
  std::vector<double> dof(count);
  Eigen::Matrix<double, 3, Eigen::Dynamic> d_p_d_theta(3, n_theta);
  summary.valid = true;
  for (int s = 0; s < count; ++s) {
    const SphereFit& f = fits[s];
    Eigen::Matrix<double, 4, Eigen::Dynamic> sens = Eigen::MatrixXd::Zero(4, n_theta);
    Eigen::Matrix4d prop = Eigen::Matrix4d::Zero();
    for (std::size_t k = 0; k < f.indices.size(); ++k) {
      const Eigen::Matrix<double, 4, 3> g = f.parameter_gradient(pts, k);
      Eigen::Matrix3d cov;
      if (terms.random_covariance(f.indices[k], &cov)) prop += g * cov * g.transpose();
      if (terms.calibration_jacobian(f.indices[k], &d_p_d_theta)) sens += g * d_p_d_theta;
    }
    v_prop[s] = prop;
    v_a[s] = f.type_a_covariance();
    const bool type_a = v_a[s].trace() >= prop.trace();
    v_random[s] = type_a ? v_a[s] : prop;
    dof[s] = type_a ? static_cast<double>(f.indices.size() - 4) : un::kInfiniteDof;
    if (s == 0) summary.random_method = type_a ? "type_a" : "propagated";
    else if (summary.random_method != (type_a ? "type_a" : "propagated"))
      summary.random_method = "mixed";
    model.fitted.push_back(Eigen::Vector4d(f.sphere.centre.x(), f.sphere.centre.y(),
                                           f.sphere.centre.z(), f.sphere.radius));
    model.sensitivity.push_back(sens);
    summary.valid = summary.valid && f.converged;
    if (!f.converged)
      summary.warnings.push_back("the fit of sphere " + std::to_string(s) + " did not converge in " +
                                 std::to_string(f.iterations) + " iterations: not valid");
  }
  summary.stripe_mismatch_px = terms.finish("sphere evaluation", options.max_stripe_mismatch_px);
  if (summary.random_source == "none")
    summary.warnings.push_back(
        "the cloud has no per-point covariance (and no sigma_px with a calibration): the random "
        "term is the Type A estimate from the fit residuals only");
  summary.calibration_term = terms.calibration_term();
  if (!sensor)
    summary.warnings.push_back("no calibration given: the calibration term is not included");
  else if (!summary.calibration_term)
    summary.warnings.push_back("the calibration '" + sensor->id +
                               "' has no covariance: the calibration term is not included");
  if (!ball_bar)
    summary.warnings.push_back(
        "the probing size error P_S contains the sensor's systematic size error on a curved "
        "surface (the stripe extraction's bias, which cancels in a ball bar's centre distance): "
        "U is the uncertainty of measuring P_S, so a diameter measured with this sensor needs P_S "
        "as a correction or a bias term");
  summary.thermal_term = model.thermal;
  if (!summary.thermal_term)
    summary.warnings.push_back("no artefact temperature given: the thermal expansion term is "
                               "not included");

  // 4. The GUM model.
  const std::vector<std::string> names =
      ball_bar ? std::vector<std::string>{"A", "B"} : std::vector<std::string>{"sphere"};
  std::vector<std::string> input_names, output_names;
  un::InputSet inputs;
  for (int s = 0; s < count; ++s) {
    un::JointInput block;
    block.name = "fit." + names[s];
    for (const char* c : {"cx", "cy", "cz", "r"}) block.component_names.push_back(block.name + "." + c);
    block.estimates = Eigen::VectorXd::Zero(4);
    block.covariance = 0.5 * (v_random[s] + v_random[s].transpose());
    block.dof = dof[s];
    inputs.add(block);
    input_names.insert(input_names.end(), block.component_names.begin(),
                       block.component_names.end());
  }
  if (summary.calibration_term) {
    un::JointInput block;
    block.name = "calibration";
    block.component_names = sensor_parameter_names(sensor->camera.model);
    block.estimates = sensor_parameter_vector(*sensor);
    block.covariance = sensor->covariance;
    model.theta = block.estimates;
    inputs.add(block);
    input_names.insert(input_names.end(), block.component_names.begin(),
                       block.component_names.end());
  }
  if (model.thermal) {
    inputs.add(un::normal_input("temperature_C", *options.temperature_c, options.u_temperature_k));
    inputs.add(un::normal_input("cte_per_K", certificate.cte_per_k, certificate.u_cte_per_k));
    input_names.push_back("temperature_C");
    input_names.push_back("cte_per_K");
  }
  const CertifiedValue& c = *certificate.certified;
  const std::string quantity = ball_bar ? "centre_distance" : "diameter";
  inputs.add(un::normal_input("certificate." + quantity, c.calibrated_mm, c.standard_uncertainty_mm()));
  input_names.push_back("certificate." + quantity);
  EvaluatedSphereQuantity& q = ev.result;
  q.quantity = quantity;
  q.error_name = ball_bar ? "sphere_spacing_error" : "probing_size_error";
  output_names = {quantity, q.error_name};
  if (ball_bar) output_names.insert(output_names.end(), {"diameter.A", "diameter.B"});
  const un::Model gum_model(input_names, output_names, model);
  un::GumOptions gum_options;
  gum_options.coverage_probability = options.coverage_probability;
  ev.gum = un::propagate(gum_model, inputs, gum_options);
  for (const auto& w : ev.gum.summary.warnings) summary.warnings.push_back("GUM: " + w);

  // 5. Results.
  const double delta_t = model.thermal ? *options.temperature_c - certificate.reference_temperature_c : 0.0;
  const double factor = 1.0 - certificate.cte_per_k * delta_t;
  for (int s = 0; s < count; ++s) {
    const SphereFit& f = fits[s];
    EvaluatedSphere e;
    e.name = names[s];
    e.centre_mm = f.sphere.centre;
    e.u_centre_mm = v_random[s].diagonal().head<3>().cwiseMax(0.0).cwiseSqrt();
    e.radius_mm = f.sphere.radius;
    const un::OutputBudget& b = ball_bar ? ev.gum.budgets[2 + s] : ev.gum.budgets[0];
    e.diameter_mm = b.estimate;
    e.u_diameter_mm = b.standard_uncertainty;
    e.U_diameter_mm = b.expanded_uncertainty;
    e.k_diameter = b.coverage_factor;
    e.dof_diameter = b.effective_dof;
    e.points = f.indices.size();
    e.residual_rms_mm = f.rms_mm;
    const auto [lo, hi] = std::minmax_element(f.residuals_mm.begin(), f.residuals_mm.end());
    e.residual_range_mm = *hi - *lo;
    e.residual_variance_mm2 = f.residual_variance_mm2;
    e.iterations = f.iterations;
    e.converged = f.converged;
    ev.spheres.push_back(e);
  }
  const un::OutputBudget& bv = ev.gum.budgets[0];
  const un::OutputBudget& be = ev.gum.budgets[1];
  q.nominal_mm = c.nominal_mm;
  q.certified_mm = c.calibrated_mm;
  q.certified_expanded_uncertainty_mm = c.expanded_uncertainty_mm;
  q.certified_coverage_factor = c.coverage_factor;
  q.measured_mm = factor != 0.0 ? bv.estimate / factor : bv.estimate;
  q.value_mm = bv.estimate;
  q.u_value_mm = bv.standard_uncertainty;
  q.U_value_mm = bv.expanded_uncertainty;
  q.k_value = bv.coverage_factor;
  q.dof_value = bv.effective_dof;
  q.error_mm = be.estimate;
  q.u_error_mm = be.standard_uncertainty;
  q.U_error_mm = be.expanded_uncertainty;
  q.k_error = be.coverage_factor;
  q.dof_error = be.effective_dof;
  q.en = std::abs(q.error_mm) / std::hypot(q.U_value_mm, c.expanded_uncertainty_mm);
  // Components from the budget: the first-order variance of each input group.
  auto group_u = [&](const std::vector<std::string>& group) {
    auto in = [&](const std::string& name) {
      return std::find(group.begin(), group.end(), name) != group.end();
    };
    double sum = 0.0;
    for (const un::BudgetEntry& entry : bv.entries)
      if (in(entry.input)) sum += entry.contribution * entry.contribution;
    for (const un::CrossTerm& t : bv.cross_terms)
      if (in(t.input_a) && in(t.input_b)) sum += t.value;
    return std::sqrt(std::max(0.0, sum));
  };
  const std::vector<std::string> fit_names(input_names.begin(), input_names.begin() + 4 * count);
  q.u_random_mm = group_u(fit_names);
  if (summary.calibration_term) q.u_calibration_mm = group_u(sensor_parameter_names(sensor->camera.model));
  if (model.thermal) q.u_thermal_mm = group_u({"temperature_C", "cte_per_K"});
  // The two random estimates, each propagated through the value's sensitivity to the fits.
  {
    Eigen::VectorXd grad(4 * count);
    for (int i = 0; i < 4 * count; ++i) grad[i] = bv.entries[i].sensitivity;
    double va = 0.0, vp = 0.0;
    for (int s = 0; s < count; ++s) {
      const Eigen::Vector4d gs = grad.segment<4>(4 * s);
      va += gs.dot(v_a[s] * gs);
      vp += gs.dot(v_prop[s] * gs);
    }
    q.u_random_type_a_mm = std::sqrt(std::max(0.0, va));
    q.u_random_propagated_mm = std::sqrt(std::max(0.0, vp));
  }
  if (options.mpe_mm) {
    q.decision = decide_conformance(q.error_mm, q.U_error_mm, ToleranceZone::symmetric(*options.mpe_mm),
                                    options.decision_rule);
    if (!summary.valid) {
      q.decision->verdict = Verdict::kInconclusive;
      q.decision->reason = "the result is not valid (a sphere fit did not converge): no verdict";
    }
    summary.verdict = q.decision->verdict;
  }
  if (ev.probing_form) {
    ProbingFormResult& pf = *ev.probing_form;
    if (!summary.valid) {
      pf.valid = false;
      pf.status = "the sphere fit did not converge";
    }
    finish_probing_form(pf, options.form_mpe_mm, options.decision_rule);
    if (pf.decision) {
      // The worse of the two: fail, then inconclusive, then pass.
      auto rank = [](Verdict v) { return v == Verdict::kFail ? 2 : v == Verdict::kInconclusive ? 1 : 0; };
      if (!summary.verdict || rank(pf.decision->verdict) > rank(*summary.verdict))
        summary.verdict = pf.decision->verdict;
    }
  }
  summary.status = "ok";
  return ev;
}

namespace {

Json or_null(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

}  // namespace

Json to_json(const SphereEvaluation& ev) {
  const SphereEvaluationOptions& o = ev.options;
  const SphereDetectionOptions& d = o.detection;
  Json options = {{"detection",
                   {{"radius_tolerance_relative", d.radius_tolerance_relative},
                    {"inlier_distance_mm", d.inlier_distance_mm},
                    {"trials", d.trials},
                    {"min_inliers", d.min_inliers},
                    {"max_scored_points", d.max_scored_points},
                    {"seed", d.seed},
                    {"refinements", d.refinements}}},
                  {"temperature_C", o.temperature_c ? Json(*o.temperature_c) : Json(nullptr)},
                  {"u_temperature_K", o.u_temperature_k},
                  {"coverage_probability", o.coverage_probability},
                  {"mpe_mm", o.mpe_mm ? Json(*o.mpe_mm) : Json(nullptr)},
                  {"decision_rule", to_string(o.decision_rule)},
                  {"max_stripe_mismatch_px", o.max_stripe_mismatch_px},
                  {"form_mpe_mm", o.form_mpe_mm ? Json(*o.form_mpe_mm) : Json(nullptr)},
                  {"probing_form",
                   {{"outlier_fraction", o.probing_form.outlier_fraction},
                    {"monte_carlo_trials", o.probing_form.monte_carlo_trials},
                    {"seed", o.probing_form.seed},
                    {"threads", o.probing_form.threads}}}};
  Json spheres = Json::array();
  for (const EvaluatedSphere& s : ev.spheres)
    spheres.push_back({{"name", s.name},
                       {"centre_mm", to_json(s.centre_mm)},
                       {"u_centre_random_mm", to_json(s.u_centre_mm)},
                       {"radius_mm", s.radius_mm},
                       {"diameter_mm", s.diameter_mm},
                       {"u_diameter_mm", s.u_diameter_mm},
                       {"U_diameter_mm", s.U_diameter_mm},
                       {"k_diameter", s.k_diameter},
                       {"dof_diameter", or_null(s.dof_diameter)},
                       {"points", s.points},
                       {"residual_rms_mm", s.residual_rms_mm},
                       {"residual_range_mm", s.residual_range_mm},
                       {"residual_variance_mm2", s.residual_variance_mm2},
                       {"iterations", s.iterations},
                       {"converged", s.converged}});
  const EvaluatedSphereQuantity& q = ev.result;
  const Json result = {
      {"quantity", q.quantity},
      {"error_name", q.error_name},
      {"nominal_mm", q.nominal_mm},
      {"certified_mm", q.certified_mm},
      {"certified_U_mm", q.certified_expanded_uncertainty_mm},
      {"certified_k", q.certified_coverage_factor},
      {"measured_mm", q.measured_mm},
      {"value_mm", q.value_mm},
      {"u_value_mm", q.u_value_mm},
      {"U_value_mm", q.U_value_mm},
      {"k_value", q.k_value},
      {"dof_value", or_null(q.dof_value)},
      {"error_mm", q.error_mm},
      {"u_error_mm", q.u_error_mm},
      {"U_error_mm", q.U_error_mm},
      {"k_error", q.k_error},
      {"dof_error", or_null(q.dof_error)},
      {"en", q.en},
      {"u_components_mm",
       {{"random", q.u_random_mm},
        {"random_propagated", q.u_random_propagated_mm},
        {"random_type_a", q.u_random_type_a_mm},
        {"calibration", q.u_calibration_mm},
        {"thermal", q.u_thermal_mm},
        {"certificate", q.certified_expanded_uncertainty_mm / q.certified_coverage_factor}}},
      {"decision", q.decision ? to_json(*q.decision) : Json(nullptr)}};
  const SphereEvaluationSummary& s = ev.summary;
  const Json summary = {
      {"status", s.status},
      {"valid", s.valid},
      {"verdict", s.verdict ? Json(to_string(*s.verdict)) : Json(nullptr)},
      {"random_source", s.random_source},
      {"random_method", s.random_method},
      {"calibration_term", s.calibration_term},
      {"thermal_term", s.thermal_term},
      {"stripe_mismatch_px", s.stripe_mismatch_px >= 0 ? Json(s.stripe_mismatch_px) : Json(nullptr)},
      {"cloud_points", s.cloud_points},
      {"unused_points", s.unused_points},
      {"near_shell_points", s.near_shell_points},
      {"warnings", s.warnings}};
  return {{"certificate",
           {{"id", ev.certificate_id},
            {"certificate_number", ev.certificate_number},
            {"type", to_string(ev.artefact_type)}}},
          {"calibration_id", ev.calibration_id.empty() ? Json(nullptr) : Json(ev.calibration_id)},
          {"options", options},
          {"summary", summary},
          {"spheres", spheres},
          {"result", result},
          {"probing_form", ev.probing_form ? to_json(*ev.probing_form) : Json(nullptr)},
          {"gum", un::to_json(ev.gum)}};
}

}  // namespace tracemet
