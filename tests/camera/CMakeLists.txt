tracemet_add_test(camera camera_test LABELS unit LIBS tracemet_camera opencv_calib3d opencv_core)
