// Measurement models Y = f(X) with named inputs and outputs, differentiated automatically.
//
// A model is a functor templated on the scalar type, the Ceres AutoDiff convention:
//
//   struct EndGauge {
//     template <typename T> bool operator()(const T* x, T* y) const {
//       y[0] = x[0] + x[1] - x[0] * (x[2] * x[3] + x[4] * x[5]);
//       return true;  // false = cannot evaluate here (reported as NumericalError)
//     }
//   };
//   Model model({"l_s", "d", "delta_alpha", "theta", "alpha_s", "delta_theta"}, {"l"}, EndGauge{});
//
// x[i] is the input named input_names[i], y[k] the output named output_names[k]. The functor is
// evaluated with T = double, T = ceres::Jet<double, kJetStride> (first derivatives) and
// T = Jet2 (a Jet of Jets: second derivatives, for the optional second-order terms). Write
// constants as T(2.0): a Jet of Jets does not mix with a bare double in products.
// Inputs beyond kJetStride are differentiated in chunks of kJetStride (several evaluations).
//
// Jacobian layout (docs/conventions.md): rows = outputs, columns = inputs, in name order.
#pragma once

#include <ceres/jet.h>

#include <Eigen/Core>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace tracemet::uncertainty {

inline constexpr int kJetStride = 8;
using Jet1 = ceres::Jet<double, kJetStride>;

// Second-order jet: ceres::Jet<Jet1> plus a constructor from double, so that a functor's T(2.0)
// compiles for it as for double and Jet1 (ceres::Jet<Jet1>(2.0) would need an implicit
// double → Jet1 conversion, which Ceres makes explicit).
struct Jet2 : ceres::Jet<Jet1, kJetStride> {
  using Base = ceres::Jet<Jet1, kJetStride>;
  using Base::Base;
  Jet2() = default;
  explicit Jet2(double value) : Base(Jet1(value)) {}
  Jet2(const Base& base) : Base(base) {}  // NOLINT(google-explicit-constructor): Jet arithmetic
};

class Model {
 public:
  // Throws InputError for an empty or duplicated input/output name or no outputs.
  template <typename Functor>
  Model(std::vector<std::string> input_names, std::vector<std::string> output_names,
        Functor functor)
      : input_names_(std::move(input_names)),
        output_names_(std::move(output_names)),
        eval_double_([functor](const double* x, double* y) { return functor(x, y); }),
        eval_jet1_([functor](const Jet1* x, Jet1* y) { return functor(x, y); }),
        eval_jet2_([functor](const Jet2* x, Jet2* y) { return functor(x, y); }) {
    check_names();
  }

  [[nodiscard]] int num_inputs() const { return static_cast<int>(input_names_.size()); }
  [[nodiscard]] int num_outputs() const { return static_cast<int>(output_names_.size()); }
  [[nodiscard]] const std::vector<std::string>& input_names() const { return input_names_; }
  [[nodiscard]] const std::vector<std::string>& output_names() const { return output_names_; }

  // y = f(x), raw: returns the functor's flag, no finiteness check (the Monte Carlo hot path).
  bool evaluate_raw(const double* x, double* y) const { return eval_double_(x, y); }

  // y = f(x). Throws NumericalError naming the output if the functor returns false or an output
  // is NaN/inf ("model output 'l' is NaN at the input estimates").
  [[nodiscard]] Eigen::VectorXd evaluate(const Eigen::VectorXd& x,
                                         const std::string& at = "the input estimates") const;

  // ∂y/∂x by automatic differentiation (exact to rounding). Same failure modes as evaluate().
  [[nodiscard]] Eigen::MatrixXd jacobian_automatic(const Eigen::VectorXd& x) const;

  // ∂y/∂x by central differences with step h_i = ∛ε·max(|x_i|, scale_i) (scale_i: e.g. u(x_i);
  // 1 if both are 0). Truncation error O(h²): a cross-check, not the default.
  [[nodiscard]] Eigen::MatrixXd jacobian_central_difference(const Eigen::VectorXd& x,
                                                            const Eigen::VectorXd& scale) const;

  // Hessian ∂²y_k/∂x_i∂x_j of every output, by nested Jets (exact to rounding).
  [[nodiscard]] std::vector<Eigen::MatrixXd> hessians_automatic(const Eigen::VectorXd& x) const;

 private:
  void check_names() const;
  std::vector<std::string> input_names_;
  std::vector<std::string> output_names_;
  std::function<bool(const double*, double*)> eval_double_;
  std::function<bool(const Jet1*, Jet1*)> eval_jet1_;
  std::function<bool(const Jet2*, Jet2*)> eval_jet2_;
};

}  // namespace tracemet::uncertainty
