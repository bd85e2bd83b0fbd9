tracemet_add_test(io io_test LABELS unit LIBS tracemet_io opencv_core)
tracemet_add_test(io calibration_set_test LABELS unit LIBS tracemet_io)
