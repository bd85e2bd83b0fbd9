#include "evaluate/probing_form.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "core/random.h"
#include "uncertainty/sampling.h"

namespace tracemet {

void ProbingFormOptions::validate() const {
  const std::string w = "probing form options: ";
  require(std::isfinite(outlier_fraction) && outlier_fraction >= 0.0 && outlier_fraction < 0.5,
          w + "outlier_fraction", "must be in [0, 0.5)");
  require(monte_carlo_trials == 0 || monte_carlo_trials >= 20, w + "monte_carlo_trials",
          "must be 0 (no uncertainty: never a pass) or >= 20 (1/(1 - 0.95), JCGM 101 7.2.2)");
  require(threads >= 0, w + "threads", "must be >= 0");
  require(coverage_probability > 0.0 && coverage_probability < 1.0, w + "coverage_probability",
          "must be in (0, 1)");
}

namespace {

using Points = std::vector<Eigen::Vector3d>;

struct FormFit {
  SphereFit fit;
  double min_mm = 0.0, max_mm = 0.0;
  bool converged = false;  // both fits
};

// Fit all points from `start`, remove the `drop` largest |e|, refit the rest from the first fit.
FormFit form_fit(const Points& points, const std::vector<std::size_t>& all, const Sphere& start,
                 std::size_t drop, std::vector<std::size_t>* removed) {
  FormFit f;
  f.fit = fit_sphere(points, all, start);
  f.converged = f.fit.converged;
  if (drop > 0) {
    std::vector<std::pair<double, std::size_t>> r(f.fit.indices.size());
    for (std::size_t k = 0; k < r.size(); ++k)
      r[k] = {std::abs(f.fit.residuals_mm[k]), f.fit.indices[k]};
    f.fit = fit_sphere(points, keep_all_but_largest(std::move(r), drop, removed), f.fit.sphere);
    f.converged = f.converged && f.fit.converged;
  }
  const auto [lo, hi] = std::minmax_element(f.fit.residuals_mm.begin(), f.fit.residuals_mm.end());
  f.min_mm = *lo;
  f.max_mm = *hi;
  return f;
}

}  // namespace

ProbingFormResult evaluate_probing_form(const Points& points,
                                        const std::vector<Eigen::Matrix3d>& covariances,
                                        const Sphere& start, const CertifiedValue& certified_form,
                                        const ProbingFormOptions& options,
                                        const std::vector<std::size_t>& vertex_ids,
                                        const ProbingFormCalibration* calibration) {
  options.validate();
  const std::string w = "probing form: ";
  const std::size_t n = points.size();
  if (!covariances.empty() && covariances.size() != n)
    throw InputError(w + std::to_string(covariances.size()) + " covariances for " +
                     std::to_string(n) + " points");
  if (!vertex_ids.empty() && vertex_ids.size() != n)
    throw InputError(w + std::to_string(vertex_ids.size()) + " vertex ids for " +
                     std::to_string(n) + " points");
  if (calibration) {
    const auto n_theta = calibration->covariance.rows();
    if (calibration->point_jacobians.size() != n || calibration->covariance.cols() != n_theta ||
        std::any_of(calibration->point_jacobians.begin(), calibration->point_jacobians.end(),
                    [&](const auto& j) { return j.cols() != n_theta; }))
      throw InputError(w + "the calibration has " + std::to_string(calibration->point_jacobians.size()) +
                       " point Jacobians for " + std::to_string(n) + " points, or their " +
                       "parameters do not match its " + std::to_string(n_theta) + " x " +
                       std::to_string(calibration->covariance.cols()) + " covariance");
  }
  auto point_name = [&](std::size_t i) {
    return vertex_ids.empty() ? "point " + std::to_string(i)
                              : "cloud vertex " + std::to_string(vertex_ids[i]);
  };
  for (std::size_t i = 0; i < n; ++i)
    if (!points[i].allFinite()) throw InputError(w + point_name(i) + " has a non-finite coordinate");

  ProbingFormResult r;
  r.options = options;
  r.points_given = n;
  std::vector<std::size_t> all(n);
  for (std::size_t i = 0; i < n; ++i) all[i] = i;
  const std::size_t drop = largest_fraction_count(options.outlier_fraction, n);
  FormFit measured = form_fit(points, all, start, drop, &r.removed);
  r.fit = std::move(measured.fit);
  r.points_used = r.fit.indices.size();
  r.points_removed = r.removed.size();
  r.residual_min_mm = measured.min_mm;
  r.residual_max_mm = measured.max_mm;
  r.value_mm = measured.max_mm - measured.min_mm;
  r.rms_mm = r.fit.rms_mm;

  r.certified_form_mm = certified_form.calibrated_mm;
  r.certified_expanded_uncertainty_mm = certified_form.expanded_uncertainty_mm;
  r.certified_coverage_factor = certified_form.coverage_factor;
  const double u_cert = certified_form.standard_uncertainty_mm();
  r.u_artefact_mm = std::sqrt((r.certified_form_mm * r.certified_form_mm + u_cert * u_cert) / 3.0);

  r.seed = options.seed;
  if (n < kMinProbingFormPoints) {
    r.status = "not evaluated: the sphere has " + std::to_string(n) + " points, fewer than " +
               std::to_string(kMinProbingFormPoints) +
               " (P_F of a few points is the range of single extremes, not of a surface)";
  } else if (options.monte_carlo_trials == 0) {
    r.status = "not evaluated: monte_carlo_trials = 0";
  } else if (covariances.empty()) {
    r.status = "not evaluated: the points have no covariance (PLY cxx..czz, or sigma_px with a "
               "calibration)";
  } else {
    std::vector<Eigen::Matrix3d> factor(n);
    for (std::size_t i = 0; i < n; ++i)
      factor[i] = uncertainty::point_covariance_factor(covariances[i], w + point_name(i));
    const int m = options.monte_carlo_trials;
    std::vector<char> converged(m, 1);
    // The trials of P_F with every point at points[i] + shift(i, rng): one stream per trial
    // (`stream` offsets the calibration trials' streams from the noise trials').
    auto trials_of = [&](int stream, auto prepare, auto shift) {
      std::vector<double> values(m);
      run_trials(m, options.threads, [&](int begin, int end) {
        Points q(n);
        for (int t = begin; t != end; ++t) {
          Rng rng(trial_seed(options.seed, stream + t));
          const auto state = prepare(rng);
          for (std::size_t i = 0; i < n; ++i) q[i] = points[i] + shift(i, rng, state);
          try {
            const FormFit f = form_fit(q, all, r.fit.sphere, drop, nullptr);
            values[t] = f.max_mm - f.min_mm;
            if (!f.converged) converged[t] = 0;
          } catch (const NumericalError& e) {
            throw NumericalError(w + "Monte Carlo trial " + std::to_string(stream + t) +
                                 " (seed " + std::to_string(options.seed) + "): " + e.what());
          }
        }
      });
      return values;
    };
    r.monte_carlo = summarise_trials(
        r.value_mm,
        trials_of(
            0, [](Rng&) { return 0; },
            [&](std::size_t i, Rng& rng, int) {
              const double z0 = rng.normal(), z1 = rng.normal(), z2 = rng.normal();
              return Eigen::Vector3d(factor[i] * Eigen::Vector3d(z0, z1, z2));
            }),
        options.coverage_probability);
    r.u_random_mm = r.monte_carlo.u_mm;
    if (calibration) {
      const Eigen::MatrixXd theta_factor = uncertainty::covariance_factor(calibration->covariance);
      r.calibration_monte_carlo = summarise_trials(
          r.value_mm,
          trials_of(
              m,
              [&](Rng& rng) {
                Eigen::VectorXd z(theta_factor.cols());
                for (Eigen::Index k = 0; k < z.size(); ++k) z[k] = rng.normal();
                return Eigen::VectorXd(theta_factor * z);
              },
              [&](std::size_t i, Rng&, const Eigen::VectorXd& delta) {
                return Eigen::Vector3d(calibration->point_jacobians[i] * delta);
              }),
          options.coverage_probability);
      r.u_calibration_mm = r.calibration_monte_carlo.u_mm;
      r.calibration_evaluated = true;
    }
    r.trials = m;
    r.trials_not_converged = static_cast<int>(std::count(converged.begin(), converged.end(), 0));
    r.evaluated = true;
    r.status = "ok";
  }
  r.valid = r.evaluated && measured.converged && r.trials_not_converged == 0;
  if (r.evaluated && !measured.converged)
    r.status = "the sphere fit did not converge in " + std::to_string(r.fit.iterations) +
               " iterations";
  else if (r.evaluated && r.trials_not_converged > 0)
    r.status = std::to_string(r.trials_not_converged) + " of " + std::to_string(r.trials) +
               " Monte Carlo trials' fits did not converge";
  r.u_value_mm = std::sqrt(r.u_random_mm * r.u_random_mm + r.u_artefact_mm * r.u_artefact_mm +
                           r.u_calibration_mm * r.u_calibration_mm);
  r.U_value_mm = r.k_value * r.u_value_mm;
  return r;
}

void finish_probing_form(ProbingFormResult& r, std::optional<double> mpe_mm, DecisionRule rule) {
  require(!mpe_mm || (std::isfinite(*mpe_mm) && *mpe_mm > 0.0), "probing form: mpe_mm",
          "must be > 0");
  r.mpe_mm = mpe_mm;
  r.decision.reset();
  if (!mpe_mm) return;
  r.decision = decide_upper_limit(r.value_mm, r.U_value_mm, *mpe_mm, rule);
  if (!r.valid) {
    r.decision->verdict = Verdict::kInconclusive;
    r.decision->reason = "P_F is not valid (" + r.status + "): no verdict";
  }
}

Json to_json(const ProbingFormResult& r) {
  char percent[32];
  std::snprintf(percent, sizeof percent, "%.3g", 100.0 * r.options.outlier_fraction);
  const TrialSummary& mc = r.monte_carlo;
  return {
      {"quantity", "probing_form_error"},
      {"definition",
       std::string("P_F = range of the radial deviations from the least-squares sphere (free "
                   "radius) of the sphere's points, after removing the largest ") +
           percent + " % |deviations| (VDI/VDE 2634-2) and refitting once"},
      {"value_mm", r.value_mm},
      {"value_um", r.value_mm * 1e3},
      {"u_value_mm", r.u_value_mm},
      {"U_value_mm", r.U_value_mm},
      {"k_value", r.k_value},
      {"valid", r.valid},
      {"status", r.status},
      {"u_components_mm",
       {{"random", r.u_random_mm}, {"artefact", r.u_artefact_mm}, {"calibration", r.u_calibration_mm}}},
      {"monte_carlo",
       {{"evaluated", r.evaluated},
        {"trials", r.trials},
        {"trials_not_converged", r.trials_not_converged},
        {"seed", r.seed},
        {"coverage_probability", r.options.coverage_probability},
        {"mc_mean_mm", mc.mc_mean_mm},
        {"coverage_interval_mm", Json::array({mc.interval_low_mm, mc.interval_high_mm})},
        {"noise_bias_mm", mc.noise_bias_mm}}},
      {"calibration_monte_carlo",
       r.calibration_evaluated
           ? Json({{"trials", r.trials},
                   {"mc_mean_mm", r.calibration_monte_carlo.mc_mean_mm},
                   {"coverage_interval_mm", Json::array({r.calibration_monte_carlo.interval_low_mm,
                                                         r.calibration_monte_carlo.interval_high_mm})}})
           : Json(nullptr)},
      {"residual_min_mm", r.residual_min_mm},
      {"residual_max_mm", r.residual_max_mm},
      {"rms_mm", r.rms_mm},
      {"points_given", r.points_given},
      {"points_used", r.points_used},
      {"points_removed", r.points_removed},
      {"outlier_fraction", r.options.outlier_fraction},
      {"certified_mm", r.certified_form_mm},
      {"certified_U_mm", r.certified_expanded_uncertainty_mm},
      {"certified_k", r.certified_coverage_factor},
      {"mpe_mm", r.mpe_mm ? Json(*r.mpe_mm) : Json(nullptr)},
      {"decision", r.decision ? to_json(*r.decision) : Json(nullptr)}};
}

}  // namespace tracemet
