tracemet_add_test(core core_test LABELS unit LIBS tracemet_core)
