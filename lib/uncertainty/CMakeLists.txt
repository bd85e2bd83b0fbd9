# lib/uncertainty: the GUM uncertainty engine (JCGM 100 law of propagation, budgets, effective
# degrees of freedom, coverage factors) and the Monte Carlo method of JCGM 101/102.
# Depends on lib/core only. Ceres is PUBLIC because model.h evaluates user functors with
# ceres::Jet (header-only use); Boost.Math (header-only) is PRIVATE: t and chi-squared quantiles.
find_package(Ceres 2 REQUIRED CONFIG)
find_package(Boost 1.71 REQUIRED CONFIG COMPONENTS headers)
add_library(tracemet_uncertainty
  input_quantity.cpp
  input_set.cpp
  model.cpp
  gum.cpp
  monte_carlo.cpp
  sampling.cpp
  uncertainty_json.cpp
  expression.cpp
  model_file.cpp)
target_link_libraries(tracemet_uncertainty
  PUBLIC tracemet_core Eigen3::Eigen Ceres::ceres
  PRIVATE Boost::headers)
