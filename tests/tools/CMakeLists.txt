# End-to-end tests through the tracemet program and the libraries behind it.
tracemet_add_test(tools cli_test LABELS integration
  LIBS tracemet_sim tracemet_triangulate tracemet_io tracemet_core)
add_dependencies(test_tools_cli_test tracemet)
tracemet_add_test(tools accuracy_test LABELS accuracy TIMEOUT 1200
  LIBS tracemet_sim tracemet_triangulate tracemet_evaluate tracemet_io tracemet_core)
tracemet_add_test(tools calibrate_test LABELS accuracy TIMEOUT 1200
  LIBS tracemet_triangulate tracemet_io tracemet_core opencv_core)
add_dependencies(test_tools_calibrate_test tracemet)
# tracemet budget: the GUM H.1 model file, Monte Carlo, JCGM 101 9.2 and bad model files.
tracemet_add_test(tools budget_test LABELS integration LIBS tracemet_core)
add_dependencies(test_tools_budget_test tracemet)
# tracemet budget --scan: per-point and point-pair budgets of a small simulated scan against the
# direct path of lib/triangulate/point_uncertainty.h, Monte Carlo, and bad input.
tracemet_add_test(tools budget_scan_test LABELS integration
  LIBS tracemet_sim tracemet_triangulate tracemet_io tracemet_core)
add_dependencies(test_tools_budget_scan_test tracemet)
# tracemet verify (issue 8): the default plan on the nominal simulated system and with each of
# the three simulated sensor faults, two concurrent runs on one history, bad input (~5 min; JSON
# Schema validation by Debian python3-jsonschema).
tracemet_add_test(tools verify_cli_test LABELS integration TIMEOUT 1800
  LIBS tracemet_verification tracemet_core)
add_dependencies(test_tools_verify_cli_test tracemet)
# Issue 8: ten runs of a slowly drifting simulated ball bar into one history; the control chart
# must flag the drift before the MPE is exceeded (~4 min).
tracemet_add_test(tools verify_drift_test LABELS integration TIMEOUT 1500
  LIBS tracemet_verification tracemet_core)
add_dependencies(test_tools_verify_drift_test tracemet)
# tracemet verify --validate-uncertainty (issue 8): 10 repeats of the default plan, the
# mechanics and bad input (~2 min on two idle cores, longer on a shared machine).
tracemet_add_test(tools validate_uncertainty_cli_test LABELS integration TIMEOUT 1800
  LIBS tracemet_core)
add_dependencies(test_tools_validate_uncertainty_cli_test tracemet)
# Its acceptance (label "slow", not in the default run; ~30 min on two cores): 200 repeats of
# the default plan, the coverage of every step_error check in [0.93, 0.98].
tracemet_add_test(tools validate_uncertainty_slow_test LABELS slow TIMEOUT 7200
  LIBS tracemet_core)
add_dependencies(test_tools_validate_uncertainty_slow_test tracemet)
