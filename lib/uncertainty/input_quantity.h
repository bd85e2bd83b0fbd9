// Input quantities of a measurement model (JCGM 100 "GUM" clause 4; JCGM 101 §6.4 for the
// probability distributions used by the Monte Carlo method).
//
// An input is described by its estimate x, its standard uncertainty u(x) (same unit as x, 1σ),
// its degrees of freedom ν (infinite for a Type B evaluation known exactly, GUM G.4.2) and the
// distribution that the Monte Carlo method samples. The law of propagation uses only x, u and ν;
// the distribution matters only for Monte Carlo and for the second-order terms (which assume
// normal inputs, GUM 5.1.2 note).
//
// Failure modes: every constructor and validate() throws tracemet::InputError naming the input
// ("input 'd0': ...") and the field that is wrong.
#pragma once

#include <limits>
#include <string>
#include <vector>

namespace tracemet::uncertainty {

inline constexpr double kInfiniteDof = std::numeric_limits<double>::infinity();

// Shapes of JCGM 101 §6.4, all symmetric about the estimate and parametrised here by the
// standard uncertainty u so that GUM propagation and Monte Carlo see the same input:
//   kNormal        N(x, u²)                                  (6.4.7)
//   kRectangular   uniform on x ± a, a = √3·u                 (6.4.2)
//   kTriangular    symmetric triangle on x ± a, a = √6·u      (6.4.5)
//   kArcsine       U-shaped on x ± a, a = √2·u                (6.4.6)
//   kTrapezoidal   base x ± a, top x ± β·a, u² = a²(1+β²)/6   (6.4.4); β=0 triangle, β=1 rectangle
//   kStudentT      scaled and shifted t_ν(x, u²), u = s/√n the GUM Type A uncertainty (6.4.9).
//                  Note: the standard deviation of this t is u·√(ν/(ν−2)) (infinite for ν ≤ 2),
//                  larger than the GUM's u; Monte Carlo samples the t, the GUM uses u and ν.
enum class DistributionKind {
  kNormal,
  kRectangular,
  kTriangular,
  kArcsine,
  kTrapezoidal,
  kStudentT
};

struct Distribution {
  DistributionKind kind = DistributionKind::kNormal;
  double trapezoid_beta = 0.0;  // only for kTrapezoidal: ratio top/base width, in [0, 1]
};

// "normal", "rectangular", "triangular", "arcsine", "trapezoidal", "student_t".
[[nodiscard]] std::string to_string(DistributionKind kind);
// Accepts the names of to_string() and the aliases "uniform" (rectangular), "u_shaped" (arcsine)
// and "t" (student_t). Throws InputError "<where>: unknown distribution 'x' (known: ...)".
[[nodiscard]] DistributionKind parse_distribution(const std::string& name,
                                                  const std::string& where);

struct InputQuantity {
  std::string name;
  double estimate = 0.0;
  double standard_uncertainty = 0.0;  // u(x) ≥ 0, unit of the estimate
  double dof = kInfiniteDof;          // ν > 0; infinite = exactly known u (Type B default)
  Distribution distribution;

  // Throws InputError naming the input and field: empty name, non-finite estimate, negative or
  // non-finite u, ν ≤ 0 or NaN, Student t without a finite ν > 0, trapezoid β outside [0, 1].
  void validate() const;

  // Half-width a of the bounded shapes (see DistributionKind); 0 for normal and t.
  [[nodiscard]] double half_width() const;
};

// Factories from the numbers a certificate or an engineer usually states (half-widths for
// bounded distributions). Each returns a validated quantity.
[[nodiscard]] InputQuantity normal_input(const std::string& name, double estimate,
                                         double standard_uncertainty, double dof = kInfiniteDof);
[[nodiscard]] InputQuantity rectangular_input(const std::string& name, double estimate,
                                              double half_width, double dof = kInfiniteDof);
[[nodiscard]] InputQuantity triangular_input(const std::string& name, double estimate,
                                             double half_width, double dof = kInfiniteDof);
[[nodiscard]] InputQuantity arcsine_input(const std::string& name, double estimate,
                                          double half_width, double dof = kInfiniteDof);
[[nodiscard]] InputQuantity trapezoidal_input(const std::string& name, double estimate,
                                              double half_width, double beta,
                                              double dof = kInfiniteDof);
// Scaled and shifted t: estimate x̄, scale s/√n, ν (finite, > 0).
[[nodiscard]] InputQuantity student_t_input(const std::string& name, double estimate, double scale,
                                            double dof);

// Type A evaluation from repeated independent readings (GUM 4.2): estimate = mean q̄,
// u = s(q̄) = s/√n, ν = n − 1, distribution Student t (JCGM 101 6.4.9).
// Throws InputError with fewer than 2 readings or a non-finite reading (naming its index).
[[nodiscard]] InputQuantity from_observations(const std::string& name,
                                              const std::vector<double>& readings);

}  // namespace tracemet::uncertainty
