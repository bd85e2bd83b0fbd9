// JCGM 100:2008 Annex H.1 (end gauge) as an engine model, shared by the engine and model-file
// tests (the same inputs and model as docs/examples/gum_h1_end_gauge.json).
#pragma once

#include <string>
#include <vector>

#include "uncertainty/input_quantity.h"
#include "uncertainty/input_set.h"

namespace tracemet::uncertainty::test {

constexpr double kNm = 1e-6;  // 1 nm in mm (tracemet lengths are mm)

// --- JCGM 100 Annex H.1: calibration of an end gauge --------------------------------------------
// Inputs (H.1.3): l_s = 50.000 623 mm, u = 25 nm, ν = 18 (H.1.3.1); d = d0 + d1 + d2 with
// d0 = 215 nm, u = 5.8 nm, ν = 24 (mean of repeated observations), d1 = 0, u = 3.9 nm, ν = 5
// (comparator random effects), d2 = 0, u = 6.7 nm, ν = 8 (comparator systematic effects)
// (H.1.3.2); α_s = 11.5e-6 /°C rectangular ±2e-6 /°C, ν = ∞ (H.1.3.3); θ = θ̄ + Δ with
// θ̄ = −0.1 °C, u = 0.2 °C and Δ arcsine ±0.5 °C (H.1.3.4); δα rectangular ±1e-6 /°C, ν = 50
// (H.1.3.5); δθ rectangular ±0.05 °C, ν = 2 (H.1.3.6).
inline const std::vector<std::string> kEndGaugeInputs = {
    "l_s", "d0", "d1", "d2", "alpha_s", "theta_bar", "Delta", "delta_alpha", "delta_theta"};

inline InputSet end_gauge_inputs() {
  InputSet s;
  s.add(normal_input("l_s", 50.000623, 25 * kNm, 18));
  s.add(normal_input("d0", 215 * kNm, 5.8 * kNm, 24));
  s.add(normal_input("d1", 0.0, 3.9 * kNm, 5));
  s.add(normal_input("d2", 0.0, 6.7 * kNm, 8));
  s.add(rectangular_input("alpha_s", 11.5e-6, 2e-6));
  s.add(normal_input("theta_bar", -0.1, 0.2));
  s.add(arcsine_input("Delta", 0.0, 0.5));
  s.add(rectangular_input("delta_alpha", 0.0, 1e-6, 50));
  s.add(rectangular_input("delta_theta", 0.0, 0.05, 2));
  return s;
}

// GUM eq H.3 (linearised): l = l_s + d − l_s(δα·θ + α_s·δθ).
struct EndGaugeLinear {
  template <typename T>
  bool operator()(const T* x, T* y) const {
    const T& l_s = x[0];
    const T d = x[1] + x[2] + x[3];
    const T theta = x[5] + x[6];
    y[0] = l_s + d - l_s * (x[7] * theta + x[4] * x[8]);
    return true;
  }
};

}  // namespace tracemet::uncertainty::test
