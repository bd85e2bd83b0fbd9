#include "evaluate/step_evaluation.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include "core/error.h"
#include "evaluate/cloud_point_terms.h"
#include "triangulate/point_model.h"
#include "uncertainty/input_set.h"
#include "uncertainty/model.h"
#include "uncertainty/uncertainty_json.h"

namespace tracemet {

namespace un = uncertainty;

void StepEvaluationOptions::validate() const {
  const std::string w = "step evaluation options";
  segmentation.validate();
  fit.validate();
  require(edge_band_fraction >= 0 && edge_band_fraction < 0.5, w,
          "edge_band_fraction must be in [0, 0.5)");
  require(min_points_per_level >= 10, w, "min_points_per_level must be >= 10");
  require(std::isfinite(match_tolerance_um) && match_tolerance_um > 0, w,
          "match_tolerance_um must be > 0");
  require(match_tolerance_relative > 0 && match_tolerance_relative < 1, w,
          "match_tolerance_relative must be in (0, 1)");
  if (temperature_c)
    require(std::isfinite(*temperature_c) && *temperature_c > -50 && *temperature_c < 100, w,
            "temperature_c must be in (-50, 100) °C");
  require(std::isfinite(u_temperature_k) && u_temperature_k >= 0, w,
          "u_temperature_k must be >= 0");
  require(coverage_probability > 0 && coverage_probability < 1, w,
          "coverage_probability must be in (0, 1)");
  if (mpe_mm) require(std::isfinite(*mpe_mm) && *mpe_mm > 0, w, "mpe_mm must be > 0");
  require(std::isfinite(max_stripe_mismatch_px) && max_stripe_mismatch_px > 0, w,
          "max_stripe_mismatch_px must be > 0");
}

namespace {

std::string um(double mm, int precision = 3) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(precision);
  s << mm * 1e3;
  return s.str();
}

// The model of the header: inputs [δ_0..δ_{K−1}] [θ_0..θ_{N−1}] [T, α]? [C_0..C_{K−1}],
// outputs [H_0..H_{K−1}] [E_0..E_{K−1}].
struct StepHeightModel {
  int steps = 0;
  int calibration_parameters = 0;  // N, 0 without a calibration term
  bool thermal = false;
  std::vector<double> fitted_mm;   // h_k
  Eigen::MatrixXd sensitivity;     // S, K × N
  Eigen::VectorXd theta;           // θ̂
  double reference_temperature_c = 20.0;

  template <typename T>
  bool operator()(const T* x, T* y) const {
    const int n = calibration_parameters;
    T factor = T(1.0);
    if (thermal) {
      const T& temperature = x[steps + n];
      const T& alpha = x[steps + n + 1];
      factor = T(1.0) - alpha * (temperature - T(reference_temperature_c));
    }
    const int cert = steps + n + (thermal ? 2 : 0);
    for (int k = 0; k < steps; ++k) {
      T h = T(fitted_mm[k]) + x[k];
      for (int t = 0; t < n; ++t) h += T(sensitivity(k, t)) * (x[steps + t] - T(theta(t)));
      y[k] = h * factor;
      y[steps + k] = y[k] - x[cert + k];
    }
    return true;
  }
};

}  // namespace

StepEvaluation evaluate_steps(const PointCloud& cloud, const ArtefactCertificate& certificate,
                              const SheetOfLightSensor* sensor,
                              const StepEvaluationOptions& options) {
  options.validate();
  if (!certificate.is_step_artefact())
    throw InputError("step evaluation: certificate '" + certificate.id + "' is of type " +
                     to_string(certificate.type) + ", not a step_master or step_block");
  for (std::size_t i = 0; i < cloud.xyz.size(); ++i)
    if (!cloud.xyz[i].allFinite())
      throw InputError("step evaluation: cloud vertex " + std::to_string(i) +
                       " has a non-finite coordinate");
  StepEvaluation ev;
  ev.options = options;
  ev.certificate_id = certificate.id;
  ev.certificate_number = certificate.certificate_number;
  ev.reference_level = certificate.reference_level;
  if (sensor) ev.calibration_id = sensor->id;
  StepEvaluationSummary& summary = ev.summary;
  const std::vector<Eigen::Vector3d>& pts = cloud.xyz;

  // 1. Levels, oriented towards the sensor, matched to the certificate.
  StepLevelSegmentation seg = segment_step_levels(pts, options.segmentation);
  if (seg.up.z() > 0) {
    seg.up = -seg.up;
    std::reverse(seg.level_points.begin(), seg.level_points.end());
  }
  const int num_levels = static_cast<int>(seg.level_points.size());
  std::vector<double> level_height(num_levels);
  for (int j = 0; j < num_levels; ++j) {
    double sum = 0;
    for (const std::size_t i : seg.level_points[j]) sum += seg.up.dot(pts[i]);
    level_height[j] = sum / static_cast<double>(seg.level_points[j].size());
  }
  for (int j = num_levels - 1; j >= 0; --j) level_height[j] -= level_height[0];

  struct CertLevel {
    std::string name;
    double nominal_mm;
    int step;  // index into certificate.steps, −1 for the reference
  };
  std::vector<CertLevel> cert_levels = {{certificate.reference_level, 0.0, -1}};
  for (std::size_t s = 0; s < certificate.steps.size(); ++s)
    cert_levels.push_back({certificate.steps[s].name, certificate.steps[s].nominal_mm,
                           static_cast<int>(s)});
  std::sort(cert_levels.begin(), cert_levels.end(),
            [](const CertLevel& a, const CertLevel& b) { return a.nominal_mm < b.nominal_mm; });
  const double cert_base = cert_levels.front().nominal_mm;
  std::vector<int> cert_of_level(num_levels, -1), level_of_cert(cert_levels.size(), -1);
  std::string measured_list;
  for (int j = 0; j < num_levels; ++j)
    measured_list += (j ? ", " : "") + um(level_height[j], 1);
  for (int j = 0; j < num_levels; ++j) {
    int best = -1;
    double best_d = 0;
    for (std::size_t c = 0; c < cert_levels.size(); ++c) {
      const double rel = cert_levels[c].nominal_mm - cert_base;
      const double d = std::abs(level_height[j] - rel);
      const double tol =
          std::max(options.match_tolerance_um * 1e-3, options.match_tolerance_relative * std::abs(rel));
      if (d <= tol && (best < 0 || d < best_d)) {
        best = static_cast<int>(c);
        best_d = d;
      }
    }
    if (best >= 0 && level_of_cert[best] < 0) {
      cert_of_level[j] = best;
      level_of_cert[best] = j;
    }
  }
  std::string problems;
  for (std::size_t c = 0; c < cert_levels.size(); ++c)
    if (level_of_cert[c] < 0)
      problems += "; level '" + cert_levels[c].name + "' (nominal " +
                  um(cert_levels[c].nominal_mm - cert_base, 1) +
                  " um above the lowest certified level) is not found in the cloud";
  for (int j = 0; j < num_levels; ++j)
    if (cert_of_level[j] < 0)
      problems += "; the measured level at " + um(level_height[j], 1) +
                  " um above the lowest matches no certified level";
  if (!problems.empty())
    throw InputError("step evaluation: the certificate '" + certificate.id +
                     "' does not match the cloud" + problems + " (measured levels at " +
                     measured_list + " um above the lowest; a level with too few points is not "
                     "found: it needs min_level_fraction = " +
                     std::to_string(options.segmentation.min_level_fraction) +
                     " of the points)");

  // 2. Central parts.
  std::vector<std::vector<std::size_t>> central(num_levels);
  ev.levels.resize(num_levels);
  int reference = -1;
  for (int j = 0; j < num_levels; ++j) {
    const CertLevel& cl = cert_levels[cert_of_level[j]];
    EvaluatedLevel& level = ev.levels[j];
    level.name = cl.name;
    level.nominal_mm = cl.nominal_mm;
    level.reference = cl.step < 0;
    if (level.reference) reference = j;
    level.points_in_level = seg.level_points[j].size();
    const auto [smin, smax] = level_extent_along(pts, seg.level_points[j], seg.axis);
    level.width_mm = smax - smin;
    level.axis_start_mm = smin;
    level.edge_band_mm = options.edge_band_fraction * level.width_mm;
    for (const std::size_t i : seg.level_points[j]) {
      const double s = seg.axis.dot(pts[i]);
      if (s >= smin + level.edge_band_mm && s <= smax - level.edge_band_mm) central[j].push_back(i);
    }
    if (central[j].size() < options.min_points_per_level)
      throw InputError("step evaluation: level '" + cl.name + "' has only " +
                       std::to_string(central[j].size()) + " points in its central part (" +
                       std::to_string(level.points_in_level) + " on the level, width " +
                       um(level.width_mm, 1) + " um, edge band " + um(level.edge_band_mm, 1) +
                       " um at each end); need min_points_per_level = " +
                       std::to_string(options.min_points_per_level));
    level.points_used = central[j].size();
  }

  // 3. Joint robust fit with a common normal.
  const ParallelPlanesFit fit = fit_parallel_planes(pts, central, seg.up, options.fit);
  summary.up = fit.normal;
  summary.step_axis = (seg.axis - seg.axis.dot(fit.normal) * fit.normal).normalized();
  summary.fit_iterations = fit.iterations;
  summary.fit_converged = fit.converged;
  summary.fit_termination = fit.termination;
  if (!fit.converged)
    summary.warnings.push_back("the robust fit did not converge (" + fit.termination +
                               "): the result is not valid");
  std::vector<double> level_dof(num_levels);
  for (int j = 0; j < num_levels; ++j) {
    EvaluatedLevel& level = ev.levels[j];
    level.fit = fit.levels[j];
    // s_j² = mean ψ² (ψ = w·r; least squares: the mean square residual): the Type A estimate
    // of E[ψ²], the sandwich's meat (parallel_planes.h).
    double s_psi2 = 0;
    std::size_t active = 0;
    for (std::size_t t = 0; t < central[j].size(); ++t) {
      const double w = fit.weights[j][t];
      const double r = fit.normal.dot(pts[central[j][t]]) - fit.levels[j].offset_mm;
      s_psi2 += w * r * w * r;
      active += w > 0;
    }
    level.residual_variance_mm2 = s_psi2 / static_cast<double>(central[j].size());
    level_dof[j] = std::max<double>(1.0, static_cast<double>(active) - 1.0);
  }

  // Steps in the certificate's order, as indices of their measured levels.
  const int K = static_cast<int>(certificate.steps.size());
  std::vector<int> step_level(K);
  for (int j = 0; j < num_levels; ++j)
    if (cert_levels[cert_of_level[j]].step >= 0) step_level[cert_levels[cert_of_level[j]].step] = j;

  // 4. Sensitivities: random covariance (propagated, Type A) and calibration Jacobian.
  CloudPointTerms terms(cloud, sensor);
  const bool calibration_term = terms.calibration_term();
  summary.random_source = terms.random_source();
  const int n_theta = terms.calibration_parameters();
  Eigen::MatrixXd v_prop = Eigen::MatrixXd::Zero(K, K), v_a = Eigen::MatrixXd::Zero(K, K);
  Eigen::MatrixXd sens = Eigen::MatrixXd::Zero(K, n_theta);
  Eigen::Matrix<double, 3, Eigen::Dynamic> g(3, K), tangential(3, K), d_p_d_theta(3, n_theta);
  Eigen::VectorXd a(K);
  for (int j = 0; j < num_levels; ++j) {
    const double s2 = ev.levels[j].residual_variance_mm2;
    for (std::size_t t = 0; t < central[j].size(); ++t) {
      // Every point, also those the robust loss rejects: each could have been in or out.
      const std::size_t i = central[j][t];
      const Eigen::Vector3d& p = pts[i];
      for (int k = 0; k < K; ++k) {
        const HeightInfluence f = fit.height_influence(step_level[k], reference, j, t, p);
        a(k) = f.normal_coefficient;
        tangential.col(k) = f.tangential;
      }
      v_a += s2 * a * a.transpose();
      Eigen::Matrix3d cov_i;
      if (terms.random_covariance(i, &cov_i)) {
        // The M-estimator's sandwich for this point's noise (parallel_planes.h).
        const double wr = fit.random_weight(j, t, std::sqrt(fit.normal.dot(cov_i * fit.normal)));
        g = fit.normal * (wr * a.transpose()) + tangential;
        v_prop += g.transpose() * cov_i * g;
      }
      if (terms.calibration_jacobian(i, &d_p_d_theta)) {
        // The derivative (ψ'): the calibration error moves every point the same smooth way.
        g = fit.normal * (fit.slopes[j][t] * a.transpose()) + tangential;
        sens += g.transpose() * d_p_d_theta;
      }
    }
  }
  summary.stripe_mismatch_px = terms.finish("step evaluation", options.max_stripe_mismatch_px);
  if (summary.random_source == "none")
    summary.warnings.push_back(
        "the cloud has no per-point covariance (and no sigma_px with a calibration): the random "
        "term is the Type A estimate from the fit residuals only");
  const bool use_type_a = v_a.trace() >= v_prop.trace();
  summary.random_method = use_type_a ? "type_a" : "propagated";
  const Eigen::MatrixXd v_rand = use_type_a ? v_a : v_prop;
  double dof_rand = un::kInfiniteDof;
  if (use_type_a) dof_rand = *std::min_element(level_dof.begin(), level_dof.end());

  summary.calibration_term = calibration_term;
  if (!sensor)
    summary.warnings.push_back("no calibration given: the calibration term is not included");
  else if (!calibration_term)
    summary.warnings.push_back("the calibration '" + sensor->id +
                               "' has no covariance: the calibration term is not included");
  summary.thermal_term = options.temperature_c.has_value();
  if (!summary.thermal_term)
    summary.warnings.push_back("no artefact temperature given: the thermal expansion term is "
                               "not included");

  // 5. The GUM model.
  StepHeightModel model;
  model.steps = K;
  model.calibration_parameters = n_theta;
  model.thermal = summary.thermal_term;
  model.reference_temperature_c = certificate.reference_temperature_c;
  model.sensitivity = sens;
  for (int k = 0; k < K; ++k) model.fitted_mm.push_back(fit.height(step_level[k], reference));
  std::vector<std::string> input_names, output_names;
  un::InputSet inputs;
  {
    un::JointInput block;
    block.name = "fit";
    for (int k = 0; k < K; ++k) block.component_names.push_back("fit." + certificate.steps[k].name);
    block.estimates = Eigen::VectorXd::Zero(K);
    block.covariance = 0.5 * (v_rand + v_rand.transpose());
    block.dof = dof_rand;
    block.distribution = un::DistributionKind::kNormal;
    inputs.add(block);
    input_names = block.component_names;
  }
  if (calibration_term) {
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
  for (int k = 0; k < K; ++k) {
    const CertifiedValue& s = certificate.steps[k];
    inputs.add(un::normal_input("certificate." + s.name, s.calibrated_mm, s.standard_uncertainty_mm()));
    input_names.push_back("certificate." + s.name);
  }
  for (int k = 0; k < K; ++k) output_names.push_back("height." + certificate.steps[k].name);
  for (int k = 0; k < K; ++k) output_names.push_back("error." + certificate.steps[k].name);
  const un::Model gum_model(input_names, output_names, model);
  un::GumOptions gum_options;
  gum_options.coverage_probability = options.coverage_probability;
  ev.gum = un::propagate(gum_model, inputs, gum_options);
  for (const auto& w : ev.gum.summary.warnings) summary.warnings.push_back("GUM: " + w);

  // 6. Per step: values, components, E_n, verdicts.
  summary.valid = fit.converged;
  const double delta_t =
      model.thermal ? *options.temperature_c - certificate.reference_temperature_c : 0.0;
  const double factor = 1.0 - certificate.cte_per_k * delta_t;
  for (int k = 0; k < K; ++k) {
    const CertifiedValue& c = certificate.steps[k];
    const un::OutputBudget& bh = ev.gum.budgets[k];
    const un::OutputBudget& be = ev.gum.budgets[K + k];
    EvaluatedStep s;
    s.name = c.name;
    s.nominal_mm = c.nominal_mm;
    s.certified_mm = c.calibrated_mm;
    s.certified_expanded_uncertainty_mm = c.expanded_uncertainty_mm;
    s.certified_coverage_factor = c.coverage_factor;
    s.measured_height_mm = model.fitted_mm[k];
    s.height_mm = bh.estimate;
    s.u_height_mm = bh.standard_uncertainty;
    s.U_height_mm = bh.expanded_uncertainty;
    s.k_height = bh.coverage_factor;
    s.dof_height = bh.effective_dof;
    s.error_mm = be.estimate;
    s.u_error_mm = be.standard_uncertainty;
    s.U_error_mm = be.expanded_uncertainty;
    s.k_error = be.coverage_factor;
    s.dof_error = be.effective_dof;
    s.en = std::abs(s.error_mm) /
           std::hypot(s.U_height_mm, c.expanded_uncertainty_mm);
    s.u_random_propagated_mm = std::sqrt(v_prop(k, k)) * std::abs(factor);
    s.u_random_type_a_mm = std::sqrt(v_a(k, k)) * std::abs(factor);
    s.u_random_mm = std::sqrt(v_rand(k, k)) * std::abs(factor);
    if (calibration_term)
      s.u_calibration_mm =
          std::sqrt(std::max(0.0, (sens.row(k) * sensor->covariance * sens.row(k).transpose())(0, 0))) *
          std::abs(factor);
    if (model.thermal)
      s.u_thermal_mm = std::abs(s.measured_height_mm) *
                       std::hypot(certificate.cte_per_k * options.u_temperature_k,
                                  delta_t * certificate.u_cte_per_k);
    if (options.mpe_mm) {
      s.decision = decide_conformance(s.error_mm, s.U_error_mm,
                                      ToleranceZone::symmetric(*options.mpe_mm),
                                      options.decision_rule);
      if (!summary.valid) {
        s.decision->verdict = Verdict::kInconclusive;
        s.decision->reason = "the result is not valid (" + fit.termination + "): no verdict";
      }
      summary.verdict = summary.verdict ? combine_verdicts(*summary.verdict, s.decision->verdict)
                                        : s.decision->verdict;
    }
    ev.steps.push_back(s);
  }

  // 7. Linearity over the range (seed 003 eq 21).
  StepLinearity& lin = ev.linearity;
  if (num_levels < 3) {
    lin.reason = "needs at least 3 levels";
  } else {
    std::vector<double> x = {0.0}, y = {0.0};
    for (const auto& s : ev.steps) {
      x.push_back(s.certified_mm);
      y.push_back(s.height_mm);
    }
    const double n = static_cast<double>(x.size());
    double mx = 0, my = 0;
    for (std::size_t i = 0; i < x.size(); ++i) mx += x[i] / n, my += y[i] / n;
    double sxx = 0, sxy = 0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      sxx += (x[i] - mx) * (x[i] - mx);
      sxy += (x[i] - mx) * (y[i] - my);
    }
    lin.slope = sxy / sxx;
    lin.intercept_mm = my - lin.slope * mx;
    for (std::size_t i = 0; i < x.size(); ++i)
      lin.max_deviation_mm =
          std::max(lin.max_deviation_mm, std::abs(y[i] - (lin.intercept_mm + lin.slope * x[i])));
    lin.full_scale_mm = *std::max_element(x.begin(), x.end()) - *std::min_element(x.begin(), x.end());
    lin.linearity_percent = lin.max_deviation_mm / lin.full_scale_mm * 100.0;
    lin.computed = true;
  }
  summary.status = "ok";
  return ev;
}

namespace {

Json or_null(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

}  // namespace

Json to_json(const StepEvaluation& ev) {
  const StepEvaluationOptions& o = ev.options;
  Json options = {{"edge_band_fraction", o.edge_band_fraction},
                  {"fit", to_json(o.fit)},
                  {"min_points_per_level", o.min_points_per_level},
                  {"match_tolerance_um", o.match_tolerance_um},
                  {"match_tolerance_relative", o.match_tolerance_relative},
                  {"temperature_C", o.temperature_c ? Json(*o.temperature_c) : Json(nullptr)},
                  {"u_temperature_K", o.u_temperature_k},
                  {"coverage_probability", o.coverage_probability},
                  {"mpe_mm", o.mpe_mm ? Json(*o.mpe_mm) : Json(nullptr)},
                  {"decision_rule", to_string(o.decision_rule)},
                  {"max_stripe_mismatch_px", o.max_stripe_mismatch_px},
                  {"segmentation",
                   {{"level_bin_mm", o.segmentation.level_bin_mm},
                    {"min_level_gap_mm", o.segmentation.min_level_gap_mm},
                    {"min_level_fraction", o.segmentation.min_level_fraction},
                    {"ransac_iterations", o.segmentation.ransac_iterations},
                    {"ransac_threshold_mm", o.segmentation.ransac_threshold_mm},
                    {"seed", o.segmentation.seed}}}};
  Json levels = Json::array();
  for (const auto& l : ev.levels)
    levels.push_back({{"name", l.name},
                      {"reference", l.reference},
                      {"nominal_mm", l.nominal_mm},
                      {"points_in_level", l.points_in_level},
                      {"points_used", l.points_used},
                      {"points_down_weighted", l.fit.down_weighted},
                      {"points_rejected", l.fit.rejected},
                      {"width_mm", l.width_mm},
                      {"axis_start_mm", l.axis_start_mm},
                      {"edge_band_mm", l.edge_band_mm},
                      {"offset_mm", l.fit.offset_mm},
                      {"centroid_mm", to_json(l.fit.centroid)},
                      {"residual_rms_mm", l.fit.rms_mm},
                      {"residual_pv_mm", l.fit.pv_mm},
                      {"robust_scale_mm", l.fit.robust_scale_mm},
                      {"residual_variance_mm2", l.residual_variance_mm2}});
  Json steps = Json::array();
  for (const auto& s : ev.steps) {
    Json j = {{"name", s.name},
              {"nominal_mm", s.nominal_mm},
              {"certified_mm", s.certified_mm},
              {"certified_U_mm", s.certified_expanded_uncertainty_mm},
              {"certified_k", s.certified_coverage_factor},
              {"measured_height_mm", s.measured_height_mm},
              {"height_mm", s.height_mm},
              {"u_height_mm", s.u_height_mm},
              {"U_height_mm", s.U_height_mm},
              {"k_height", s.k_height},
              {"dof_height", or_null(s.dof_height)},
              {"error_mm", s.error_mm},
              {"u_error_mm", s.u_error_mm},
              {"U_error_mm", s.U_error_mm},
              {"k_error", s.k_error},
              {"dof_error", or_null(s.dof_error)},
              {"en", s.en},
              {"u_components_mm",
               {{"random", s.u_random_mm},
                {"random_propagated", s.u_random_propagated_mm},
                {"random_type_a", s.u_random_type_a_mm},
                {"calibration", s.u_calibration_mm},
                {"thermal", s.u_thermal_mm},
                {"certificate", s.certified_expanded_uncertainty_mm / s.certified_coverage_factor}}},
              {"decision", s.decision ? to_json(*s.decision) : Json(nullptr)}};
    steps.push_back(j);
  }
  const StepLinearity& l = ev.linearity;
  Json linearity = {{"computed", l.computed}};
  if (l.computed) {
    linearity.update({{"slope", l.slope},
                      {"intercept_mm", l.intercept_mm},
                      {"max_deviation_mm", l.max_deviation_mm},
                      {"full_scale_mm", l.full_scale_mm},
                      {"linearity_percent", l.linearity_percent}});
  } else {
    linearity["reason"] = l.reason;
  }
  const StepEvaluationSummary& s = ev.summary;
  Json summary = {{"status", s.status},
                  {"valid", s.valid},
                  {"verdict", s.verdict ? Json(to_string(*s.verdict)) : Json(nullptr)},
                  {"random_source", s.random_source},
                  {"random_method", s.random_method},
                  {"calibration_term", s.calibration_term},
                  {"thermal_term", s.thermal_term},
                  {"stripe_mismatch_px", s.stripe_mismatch_px >= 0 ? Json(s.stripe_mismatch_px)
                                                                   : Json(nullptr)},
                  {"up", to_json(s.up)},
                  {"step_axis", to_json(s.step_axis)},
                  {"fit_iterations", s.fit_iterations},
                  {"fit_converged", s.fit_converged},
                  {"fit_termination", s.fit_termination},
                  {"warnings", s.warnings}};
  return {{"certificate", {{"id", ev.certificate_id},
                           {"certificate_number", ev.certificate_number},
                           {"reference_level", ev.reference_level}}},
          {"calibration_id", ev.calibration_id.empty() ? Json(nullptr) : Json(ev.calibration_id)},
          {"options", options},
          {"summary", summary},
          {"levels", levels},
          {"steps", steps},
          {"linearity", linearity},
          {"gum", un::to_json(ev.gum)}};
}

}  // namespace tracemet
