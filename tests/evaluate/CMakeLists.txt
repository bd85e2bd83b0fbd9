tracemet_add_test(evaluate certificate_test LABELS unit LIBS tracemet_evaluate tracemet_sim)
tracemet_add_test(evaluate decision_test LABELS unit LIBS tracemet_evaluate)
# Checks from synthetic results: the linearity's simultaneous bound, sphere spacing outcomes.
tracemet_add_test(evaluate verification_checks_test LABELS unit LIBS tracemet_verification)
tracemet_add_test(evaluate parallel_planes_test LABELS unit LIBS tracemet_evaluate)
# Master-piece frame chain (seed 001 eq 23): 3-2-1 datum frames, eq 23 against robot errors,
# covariance honesty over 200 simulated campaigns (~4 s CPU).
tracemet_add_test(evaluate frame_chain_test LABELS unit LIBS tracemet_evaluate)
# 3-2-1 alignment from named datums: nominal frame, Jacobians, covariance over 60 scans (~2 s).
tracemet_add_test(evaluate datum_alignment_test LABELS unit LIBS tracemet_evaluate)
# Simulate + reconstruct + evaluate the default step master (~30 s); CLI bad-input cases.
tracemet_add_test(evaluate step_evaluation_test LABELS accuracy TIMEOUT 600
  LIBS tracemet_evaluate tracemet_sim tracemet_triangulate tracemet_io tracemet_core)
add_dependencies(test_evaluate_step_evaluation_test tracemet)
# Sphere fit on synthetic caps (covariance over 300 draws) and the simulated default ball bar
# (~20 s): sphere-spacing error, calibration term against a perturbed reconstruction.
tracemet_add_test(evaluate sphere_evaluation_test LABELS accuracy TIMEOUT 600
  LIBS tracemet_evaluate tracemet_sim tracemet_triangulate tracemet_io tracemet_core)
# Issue 5 uncertainty honesty: 200 simulated scans, each with its own calibration error drawn from
# a real calibration covariance (~20 min on two cores; label "slow", not in the default run).
tracemet_add_test(evaluate step_coverage_test LABELS slow TIMEOUT 5400
  LIBS tracemet_evaluate tracemet_sim tracemet_calib tracemet_triangulate tracemet_io tracemet_core)
# Flatness: minimum zone, degenerate input, outliers and the small Monte Carlo cases (unit);
# the statistical Monte Carlo checks re-evaluate the exact minimum zone ~8000 times (~3 min of
# CPU): label "slow", not in the default run.
tracemet_add_test(evaluate flatness_test LABELS unit LIBS tracemet_evaluate)
tracemet_add_test(evaluate flatness_mc_test LABELS slow TIMEOUT 1200 LIBS tracemet_evaluate)
# VDI/VDE 2634-2 flatness measurement error: the simulated flat's certificate against its
# surface, F and U(F) over 20 synthetic noisy flats (~3 s), verdicts, bad input.
tracemet_add_test(evaluate flatness_error_test LABELS unit LIBS tracemet_evaluate tracemet_sim)
# VDI/VDE 2634-2 probing form error: a known form's range, U(P_F) over 20 synthetic noisy caps
# (~2 s), budget, verdicts, bad input.
tracemet_add_test(evaluate probing_form_test LABELS unit LIBS tracemet_evaluate)
tracemet_add_test(evaluate mesh_distance_test LABELS unit LIBS tracemet_evaluate)
# Pseudo-normal signs at concave edges and corners, sharp edges and a welded seam (grid and tree).
tracemet_add_test(evaluate mesh_distance_concave_test LABELS unit LIBS tracemet_evaluate)
# ICP: noise-free recovery from 30° / 20 mm and the covariance check over 40 noisy scans.
tracemet_add_test(evaluate align_test LABELS unit LIBS tracemet_evaluate)
tracemet_add_test(evaluate deviation_test LABELS unit LIBS tracemet_evaluate opencv_imgcodecs)
# Real data (Stanford bunny range scans against the zippered mesh); skips when absent.
tracemet_add_test(evaluate align_realdata_test LABELS realdata LIBS tracemet_evaluate tracemet_io)
# `tracemet align` end to end and its bad inputs.
tracemet_add_test(evaluate align_cli_test LABELS integration LIBS tracemet_evaluate tracemet_io)
add_dependencies(test_evaluate_align_cli_test tracemet)
# Verification (issue 8): the SQLite history (two helper processes append to one file at once),
# control charts of the history and the verification plan reader.
add_executable(test_evaluate_history_append_helper history_append_helper.cpp)
target_link_libraries(test_evaluate_history_append_helper PRIVATE tracemet_verification)
tracemet_add_test(evaluate verification_history_test LABELS integration
  LIBS tracemet_verification PkgConfig::SQLITE3)
target_compile_definitions(test_evaluate_verification_history_test PRIVATE
  HISTORY_APPEND_HELPER="$<TARGET_FILE:test_evaluate_history_append_helper>")
add_dependencies(test_evaluate_verification_history_test test_evaluate_history_append_helper)
tracemet_add_test(evaluate control_chart_test LABELS unit LIBS tracemet_verification)
tracemet_add_test(evaluate verification_plan_test LABELS unit LIBS tracemet_verification tracemet_sim)
# Coverage, E_n quantiles/histogram and flags of `tracemet verify --validate-uncertainty`.
tracemet_add_test(evaluate uncertainty_validation_test LABELS unit LIBS tracemet_verification)
# Measurement program for the step evaluation's random term (not a ctest entry, not built by
# default: `cmake --build build --target step_fit_u_measure`; see its header).
add_executable(step_fit_u_measure EXCLUDE_FROM_ALL step_fit_u_measure.cpp)
target_link_libraries(step_fit_u_measure PRIVATE tracemet_evaluate tracemet_sim
  tracemet_triangulate tracemet_io tracemet_core)
target_compile_definitions(step_fit_u_measure PRIVATE TRACEMET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
