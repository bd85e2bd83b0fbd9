tracemet_add_test(core core_test LABELS unit LIBS tracemet_core)
tracemet_add_test(core length_unit_test LABELS unit LIBS tracemet_core)
