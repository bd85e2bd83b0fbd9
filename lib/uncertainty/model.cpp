#include "uncertainty/model.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "core/error.h"

namespace tracemet::uncertainty {

void Model::check_names() const {
  require(!output_names_.empty(), "model", "has no outputs");
  std::set<std::string> seen;
  for (const auto& n : input_names_) {
    require(!n.empty(), "model", "an input name is empty");
    require(seen.insert(n).second, "model", "input '" + n + "' is listed twice");
  }
  for (const auto& n : output_names_) {
    require(!n.empty(), "model", "an output name is empty");
    require(seen.insert(n).second, "model", "output '" + n + "' repeats a name");
  }
}

namespace {
[[noreturn]] void throw_not_finite(const std::string& output, double value, const std::string& at) {
  throw NumericalError("model output '" + output + "' is " + (std::isnan(value) ? "NaN" : "inf") +
                       " at " + at +
                       "; check the model's domain (division by zero, sqrt or "
                       "log of a negative number) and the input estimates");
}
[[noreturn]] void throw_failed(const std::string& at) {
  throw NumericalError("model could not be evaluated (its functor returned false) at " + at);
}
}  // namespace

Eigen::VectorXd Model::evaluate(const Eigen::VectorXd& x, const std::string& at) const {
  require(x.size() == num_inputs(), "model", "evaluated with the wrong number of inputs");
  Eigen::VectorXd y(num_outputs());
  if (!eval_double_(x.data(), y.data())) throw_failed(at);
  for (int k = 0; k < num_outputs(); ++k)
    if (!std::isfinite(y(k))) throw_not_finite(output_names_[k], y(k), at);
  return y;
}

Eigen::MatrixXd Model::jacobian_automatic(const Eigen::VectorXd& x) const {
  const int n = num_inputs(), m = num_outputs();
  require(x.size() == n, "model", "evaluated with the wrong number of inputs");
  Eigen::MatrixXd jacobian = Eigen::MatrixXd::Zero(m, n);
  std::vector<Jet1> xj(n), yj(m);
  const std::string at = "the input estimates (automatic differentiation)";
  // One evaluation per chunk of kJetStride inputs (as ceres::DynamicAutoDiffCostFunction).
  for (int start = 0; start < std::max(n, 1); start += kJetStride) {
    for (int i = 0; i < n; ++i)
      xj[i] = (i >= start && i < start + kJetStride) ? Jet1(x(i), i - start) : Jet1(x(i));
    if (!eval_jet1_(xj.data(), yj.data())) throw_failed(at);
    for (int k = 0; k < m; ++k) {
      if (!std::isfinite(yj[k].a)) throw_not_finite(output_names_[k], yj[k].a, at);
      for (int i = start; i < std::min(n, start + kJetStride); ++i) {
        const double d = yj[k].v[i - start];
        if (!std::isfinite(d))
          throw NumericalError("model output '" + output_names_[k] +
                               "' has a non-finite derivative with respect to '" + input_names_[i] +
                               "' at the input estimates (e.g. sqrt at 0)");
        jacobian(k, i) = d;
      }
    }
  }
  return jacobian;
}

Eigen::MatrixXd Model::jacobian_central_difference(const Eigen::VectorXd& x,
                                                   const Eigen::VectorXd& scale) const {
  const int n = num_inputs(), m = num_outputs();
  require(x.size() == n && scale.size() == n, "model", "wrong number of inputs or step scales");
  const double cbrt_eps = std::cbrt(std::numeric_limits<double>::epsilon());
  Eigen::MatrixXd jacobian(m, n);
  Eigen::VectorXd xp = x, xm = x;
  for (int i = 0; i < n; ++i) {
    double h = cbrt_eps * std::max(std::abs(x(i)), std::abs(scale(i)));
    if (h == 0.0) h = cbrt_eps;
    xp(i) = x(i) + h;
    xm(i) = x(i) - h;
    const double step = xp(i) - xm(i);  // the step actually representable
    const std::string at = "a finite-difference step of '" + input_names_[i] + "'";
    const Eigen::VectorXd yp = evaluate(xp, at), ym = evaluate(xm, at);
    jacobian.col(i) = (yp - ym) / step;
    xp(i) = x(i);
    xm(i) = x(i);
  }
  return jacobian;
}

std::vector<Eigen::MatrixXd> Model::hessians_automatic(const Eigen::VectorXd& x) const {
  const int n = num_inputs(), m = num_outputs();
  require(x.size() == n, "model", "evaluated with the wrong number of inputs");
  std::vector<Eigen::MatrixXd> hessians(m, Eigen::MatrixXd::Zero(n, n));
  std::vector<Jet2> xj(n), yj(m);
  const std::string at = "the input estimates (second derivatives)";
  // Outer Jet seeds inputs of chunk `a`, inner Jet those of chunk `b`:
  // y.v[r].v[c] = ∂²y/∂x_{a+r}∂x_{b+c}.
  for (int a = 0; a < n; a += kJetStride) {
    for (int b = 0; b < n; b += kJetStride) {
      for (int i = 0; i < n; ++i) {
        const Jet1 inner = (i >= b && i < b + kJetStride) ? Jet1(x(i), i - b) : Jet1(x(i));
        xj[i] = (i >= a && i < a + kJetStride) ? Jet2(inner, i - a) : Jet2(inner);
      }
      if (!eval_jet2_(xj.data(), yj.data())) throw_failed(at);
      for (int k = 0; k < m; ++k) {
        if (!std::isfinite(yj[k].a.a)) throw_not_finite(output_names_[k], yj[k].a.a, at);
        for (int r = a; r < std::min(n, a + kJetStride); ++r)
          for (int c = b; c < std::min(n, b + kJetStride); ++c) {
            const double d = yj[k].v[r - a].v[c - b];
            if (!std::isfinite(d))
              throw NumericalError("model output '" + output_names_[k] +
                                   "' has a non-finite second derivative with respect to '" +
                                   input_names_[r] + "' and '" + input_names_[c] + "'");
            hessians[k](r, c) = d;
          }
      }
    }
  }
  return hessians;
}

}  // namespace tracemet::uncertainty
