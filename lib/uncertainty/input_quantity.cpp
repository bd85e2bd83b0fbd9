#include "uncertainty/input_quantity.h"

#include <cmath>
#include <sstream>

#include "core/error.h"

namespace tracemet::uncertainty {

std::string to_string(DistributionKind kind) {
  switch (kind) {
    case DistributionKind::kNormal:
      return "normal";
    case DistributionKind::kRectangular:
      return "rectangular";
    case DistributionKind::kTriangular:
      return "triangular";
    case DistributionKind::kArcsine:
      return "arcsine";
    case DistributionKind::kTrapezoidal:
      return "trapezoidal";
    case DistributionKind::kStudentT:
      return "student_t";
  }
  return "unknown";
}

DistributionKind parse_distribution(const std::string& name, const std::string& where) {
  if (name == "normal" || name == "gaussian") return DistributionKind::kNormal;
  if (name == "rectangular" || name == "uniform") return DistributionKind::kRectangular;
  if (name == "triangular") return DistributionKind::kTriangular;
  if (name == "arcsine" || name == "u_shaped") return DistributionKind::kArcsine;
  if (name == "trapezoidal") return DistributionKind::kTrapezoidal;
  if (name == "student_t" || name == "t") return DistributionKind::kStudentT;
  throw InputError(where + ": unknown distribution '" + name +
                   "' (known: normal, rectangular, triangular, arcsine, trapezoidal, student_t)");
}

void InputQuantity::validate() const {
  const std::string where = "input '" + name + "'";
  require(!name.empty(), "input", "name must not be empty");
  require(std::isfinite(estimate), where, "estimate must be finite");
  require(std::isfinite(standard_uncertainty), where, "standard_uncertainty must be finite");
  if (standard_uncertainty < 0.0) {
    std::ostringstream s;
    s << "standard_uncertainty must be >= 0 (got " << standard_uncertainty << ")";
    throw InputError(where + ": " + s.str());
  }
  if (!(dof > 0.0)) {  // also rejects NaN
    std::ostringstream s;
    s << "dof must be > 0 or infinite (got " << dof << ")";
    throw InputError(where + ": " + s.str());
  }
  if (distribution.kind == DistributionKind::kStudentT)
    require(std::isfinite(dof), where,
            "a student_t input needs finite degrees of freedom dof > 0 (e.g. n - 1 readings)");
  if (distribution.kind == DistributionKind::kTrapezoidal)
    require(distribution.trapezoid_beta >= 0.0 && distribution.trapezoid_beta <= 1.0, where,
            "trapezoid_beta must be in [0, 1]");
}

double InputQuantity::half_width() const {
  const double u = standard_uncertainty;
  switch (distribution.kind) {
    case DistributionKind::kRectangular:
      return std::sqrt(3.0) * u;
    case DistributionKind::kTriangular:
      return std::sqrt(6.0) * u;
    case DistributionKind::kArcsine:
      return std::sqrt(2.0) * u;
    case DistributionKind::kTrapezoidal: {
      const double b = distribution.trapezoid_beta;
      return u * std::sqrt(6.0 / (1.0 + b * b));
    }
    case DistributionKind::kNormal:
    case DistributionKind::kStudentT:
      return 0.0;
  }
  return 0.0;
}

namespace {
InputQuantity make(const std::string& name, double estimate, double u, double dof,
                   DistributionKind kind, double beta = 0.0) {
  InputQuantity q;
  q.name = name;
  q.estimate = estimate;
  q.standard_uncertainty = u;
  q.dof = dof;
  q.distribution.kind = kind;
  q.distribution.trapezoid_beta = beta;
  q.validate();
  return q;
}
void check_half_width(const std::string& name, double half_width) {
  require(std::isfinite(half_width) && half_width >= 0.0, "input '" + name + "'",
          "half_width must be finite and >= 0");
}
}  // namespace

InputQuantity normal_input(const std::string& name, double estimate, double u, double dof) {
  return make(name, estimate, u, dof, DistributionKind::kNormal);
}
InputQuantity rectangular_input(const std::string& name, double estimate, double half_width,
                                double dof) {
  check_half_width(name, half_width);
  return make(name, estimate, half_width / std::sqrt(3.0), dof, DistributionKind::kRectangular);
}
InputQuantity triangular_input(const std::string& name, double estimate, double half_width,
                               double dof) {
  check_half_width(name, half_width);
  return make(name, estimate, half_width / std::sqrt(6.0), dof, DistributionKind::kTriangular);
}
InputQuantity arcsine_input(const std::string& name, double estimate, double half_width,
                            double dof) {
  check_half_width(name, half_width);
  return make(name, estimate, half_width / std::sqrt(2.0), dof, DistributionKind::kArcsine);
}
InputQuantity trapezoidal_input(const std::string& name, double estimate, double half_width,
                                double beta, double dof) {
  check_half_width(name, half_width);
  require(beta >= 0.0 && beta <= 1.0, "input '" + name + "'", "trapezoid_beta must be in [0, 1]");
  return make(name, estimate, half_width * std::sqrt((1.0 + beta * beta) / 6.0), dof,
              DistributionKind::kTrapezoidal, beta);
}
InputQuantity student_t_input(const std::string& name, double estimate, double scale, double dof) {
  return make(name, estimate, scale, dof, DistributionKind::kStudentT);
}

InputQuantity from_observations(const std::string& name, const std::vector<double>& readings) {
  const std::string where = "input '" + name + "'";
  const std::size_t n = readings.size();
  require(n >= 2, where,
          "a Type A evaluation needs at least 2 readings (got " + std::to_string(n) + ")");
  double mean = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    require(std::isfinite(readings[i]), where,
            "reading " + std::to_string(i) + " is not a finite number");
    mean += readings[i];
  }
  mean /= static_cast<double>(n);
  double sum_sq = 0.0;
  for (double r : readings) sum_sq += (r - mean) * (r - mean);
  const double s = std::sqrt(sum_sq / static_cast<double>(n - 1));  // GUM eq 4
  return student_t_input(name, mean, s / std::sqrt(static_cast<double>(n)),
                         static_cast<double>(n - 1));
}

}  // namespace tracemet::uncertainty
