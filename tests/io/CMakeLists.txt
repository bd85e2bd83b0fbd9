tracemet_add_test(io io_test LABELS unit LIBS tracemet_io opencv_core)
tracemet_add_test(io calibration_set_test LABELS unit LIBS tracemet_io)
tracemet_add_test(io mesh_io_test LABELS unit LIBS tracemet_io)
tracemet_add_test(io mesh_topology_test LABELS unit LIBS tracemet_io)
tracemet_add_test(io cloud_io_test LABELS unit LIBS tracemet_io)
# The Stanford bunny (../shared/data/stanford-bunny): skipped when the data is absent.
tracemet_add_test(io bunny_realdata_test LABELS realdata LIBS tracemet_io)
