tracemet_add_test(sim artefact_test LABELS unit LIBS tracemet_sim)
tracemet_add_test(sim config_test LABELS unit LIBS tracemet_sim)
tracemet_add_test(sim render_test LABELS unit LIBS tracemet_sim opencv_core)
tracemet_add_test(sim render_accuracy_test LABELS accuracy LIBS tracemet_sim)
tracemet_add_test(sim scan_test LABELS unit LIBS tracemet_sim tracemet_io tracemet_triangulate)
tracemet_add_test(sim calibration_views_test LABELS unit LIBS tracemet_sim tracemet_calib opencv_core)
tracemet_add_test(sim telecentric_calibration_test LABELS accuracy LIBS tracemet_sim tracemet_calib)
tracemet_add_test(sim stage_direction_calibration_test LABELS accuracy
  LIBS tracemet_sim tracemet_calib tracemet_triangulate)
tracemet_add_test(sim laser_plane_calibration_test LABELS accuracy LIBS tracemet_sim tracemet_calib)
tracemet_add_test(sim calibration_coverage_test LABELS slow TIMEOUT 3000
  LIBS tracemet_sim tracemet_calib tracemet_triangulate)
