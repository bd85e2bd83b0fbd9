#include "geometry/sphere_fit.h"

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "core/error.h"

namespace tracemet {

void SphereFitOptions::validate() const {
  require(max_iterations >= 1, "sphere fit options: max_iterations", "must be >= 1");
  require(std::isfinite(step_tolerance_mm) && step_tolerance_mm > 0.0,
          "sphere fit options: step_tolerance_mm", "must be > 0");
}

void SphereDetectionOptions::validate() const {
  const std::string w = "sphere detection options: ";
  require(std::isfinite(nominal_radius_mm) && nominal_radius_mm > 0.0, w + "nominal_radius_mm",
          "must be > 0");
  require(radius_tolerance_relative > 0.0 && radius_tolerance_relative < 1.0,
          w + "radius_tolerance_relative", "must be in (0, 1)");
  require(std::isfinite(inlier_distance_mm) && inlier_distance_mm > 0.0, w + "inlier_distance_mm",
          "must be > 0");
  require(trials >= 1, w + "trials", "must be >= 1");
  require(min_inliers >= 4, w + "min_inliers", "must be >= 4");
  require(max_scored_points >= 4, w + "max_scored_points", "must be >= 4");
  require(refinements >= 1, w + "refinements", "must be >= 1");
  fit.validate();
}

std::optional<Sphere> fit_sphere_algebraic(const std::vector<Eigen::Vector3d>& points,
                                           const std::vector<std::size_t>& indices) {
  if (indices.size() < 4) return std::nullopt;
  // Centred on the mean for conditioning: |q|² = 2c'·q + k, q = p − m, c = c' + m.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (std::size_t i : indices) mean += points[i];
  mean /= static_cast<double>(indices.size());
  Eigen::Matrix4d a = Eigen::Matrix4d::Zero();
  Eigen::Vector4d b = Eigen::Vector4d::Zero();
  for (std::size_t i : indices) {
    const Eigen::Vector3d q = points[i] - mean;
    const Eigen::Vector4d row(2.0 * q.x(), 2.0 * q.y(), 2.0 * q.z(), 1.0);
    a += row * row.transpose();
    b += row * q.squaredNorm();
  }
  const Eigen::FullPivLU<Eigen::Matrix4d> lu(a);
  if (lu.rank() < 4) return std::nullopt;
  const Eigen::Vector4d x = lu.solve(b);
  const double r2 = x[3] + x.head<3>().squaredNorm();
  if (!(r2 > 0.0) || !x.allFinite()) return std::nullopt;
  return Sphere{x.head<3>() + mean, std::sqrt(r2)};
}

Eigen::Matrix<double, 4, 3> SphereFit::parameter_gradient(const std::vector<Eigen::Vector3d>& points,
                                                          std::size_t k) const {
  const Eigen::Vector3d n = (points[indices[k]] - sphere.centre).normalized();
  Eigen::Vector4d j;
  j << n, 1.0;
  return normal_matrix_inverse * j * n.transpose();
}

SphereFit fit_sphere(const std::vector<Eigen::Vector3d>& points, std::vector<std::size_t> indices,
                     const Sphere& start, const SphereFitOptions& options) {
  options.validate();
  if (indices.size() < 4)
    throw NumericalError("sphere fit: " + std::to_string(indices.size()) +
                         " points, at least 4 are needed");
  SphereFit fit;
  fit.indices = std::move(indices);
  fit.sphere = start;
  const std::size_t n = fit.indices.size();
  Eigen::Matrix4d normal = Eigen::Matrix4d::Zero();
  for (int it = 0; it < options.max_iterations; ++it) {
    normal.setZero();
    Eigen::Vector4d gradient = Eigen::Vector4d::Zero();
    for (std::size_t i : fit.indices) {
      const Eigen::Vector3d d = points[i] - fit.sphere.centre;
      const double dist = d.norm();
      if (!(dist > 0.0)) throw NumericalError("sphere fit: a point lies on the centre");
      Eigen::Vector4d j;
      j << -d / dist, -1.0;
      normal += j * j.transpose();
      gradient += j * (dist - fit.sphere.radius);
    }
    const Eigen::LDLT<Eigen::Matrix4d> ldlt(normal);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 1e-12 * normal.trace()))
      throw NumericalError("sphere fit: the " + std::to_string(n) +
                           " points do not determine a sphere (they lie on a plane or a line)");
    const Eigen::Vector4d step = -ldlt.solve(gradient);
    fit.sphere.centre += step.head<3>();
    fit.sphere.radius += step[3];
    fit.iterations = it + 1;
    if (step.cwiseAbs().maxCoeff() < options.step_tolerance_mm) {
      fit.converged = true;
      break;
    }
  }
  // N at the final estimate, and the residuals.
  normal.setZero();
  fit.residuals_mm.resize(n);
  double sum2 = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const Eigen::Vector3d d = points[fit.indices[k]] - fit.sphere.centre;
    const double dist = d.norm();
    Eigen::Vector4d j;
    j << -d / dist, -1.0;
    normal += j * j.transpose();
    fit.residuals_mm[k] = dist - fit.sphere.radius;
    sum2 += fit.residuals_mm[k] * fit.residuals_mm[k];
  }
  fit.normal_matrix_inverse = normal.inverse();
  fit.rms_mm = std::sqrt(sum2 / static_cast<double>(n));
  fit.residual_variance_mm2 = n > 4 ? sum2 / static_cast<double>(n - 4) : 0.0;
  return fit;
}

namespace {

std::vector<std::size_t> inliers_of(const std::vector<Eigen::Vector3d>& points,
                                    const std::vector<std::size_t>& candidates, const Sphere& s,
                                    double distance) {
  std::vector<std::size_t> out;
  for (std::size_t i : candidates)
    if (std::abs((points[i] - s.centre).norm() - s.radius) <= distance) out.push_back(i);
  return out;
}

}  // namespace

std::vector<SphereFit> detect_spheres(const std::vector<Eigen::Vector3d>& points, int count,
                                      const SphereDetectionOptions& options) {
  options.validate();
  std::vector<SphereFit> found;
  std::vector<std::size_t> remaining(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) remaining[i] = i;
  std::mt19937_64 rng(options.seed);
  const double r_nominal = options.nominal_radius_mm;
  const double r_tolerance = options.radius_tolerance_relative * r_nominal;
  for (int s = 0; s < count && remaining.size() >= options.min_inliers; ++s) {
    // Score on a regular subsample of the remaining points (the order of a scan is spatial, so
    // every k-th point covers the whole cloud).
    const std::size_t stride = std::max<std::size_t>(1, remaining.size() / options.max_scored_points);
    std::vector<std::size_t> scored;
    for (std::size_t k = 0; k < remaining.size(); k += stride) scored.push_back(remaining[k]);
    std::uniform_int_distribution<std::size_t> pick(0, scored.size() - 1);
    std::optional<Sphere> best;
    std::size_t best_score = 0;
    for (int t = 0; t < options.trials; ++t) {
      std::vector<std::size_t> sample;
      while (sample.size() < 4) {
        const std::size_t i = scored[pick(rng)];
        if (std::find(sample.begin(), sample.end(), i) == sample.end()) sample.push_back(i);
      }
      const std::optional<Sphere> candidate = fit_sphere_algebraic(points, sample);
      if (!candidate || std::abs(candidate->radius - r_nominal) > r_tolerance) continue;
      std::size_t score = 0;
      for (std::size_t i : scored)
        if (std::abs((points[i] - candidate->centre).norm() - candidate->radius) <=
            options.inlier_distance_mm)
          ++score;
      if (score > best_score) {
        best_score = score;
        best = candidate;
      }
    }
    if (!best) break;
    std::vector<std::size_t> inliers =
        inliers_of(points, remaining, *best, options.inlier_distance_mm);
    if (inliers.size() < options.min_inliers) break;
    SphereFit fit;
    for (int k = 0; k < options.refinements; ++k) {
      fit = fit_sphere(points, inliers, k == 0 ? *best : fit.sphere, options.fit);
      std::vector<std::size_t> again =
          inliers_of(points, remaining, fit.sphere, options.inlier_distance_mm);
      if (again == fit.indices) break;
      inliers = std::move(again);
      if (inliers.size() < options.min_inliers) break;
    }
    if (fit.indices.size() < options.min_inliers ||
        std::abs(fit.sphere.radius - r_nominal) > r_tolerance)
      break;
    std::vector<std::size_t> rest;
    std::set_difference(remaining.begin(), remaining.end(), fit.indices.begin(), fit.indices.end(),
                        std::back_inserter(rest));
    remaining = std::move(rest);
    found.push_back(std::move(fit));
  }
  return found;
}

}  // namespace tracemet
