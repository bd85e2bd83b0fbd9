tracemet_add_test(evaluate certificate_test LABELS unit LIBS tracemet_evaluate tracemet_sim)
tracemet_add_test(evaluate decision_test LABELS unit LIBS tracemet_evaluate)
tracemet_add_test(evaluate parallel_planes_test LABELS unit LIBS tracemet_evaluate)
# Simulate + reconstruct + evaluate the default step master (~30 s); CLI bad-input cases.
tracemet_add_test(evaluate step_evaluation_test LABELS accuracy TIMEOUT 600
  LIBS tracemet_evaluate tracemet_sim tracemet_triangulate tracemet_io tracemet_core)
add_dependencies(test_evaluate_step_evaluation_test tracemet)
