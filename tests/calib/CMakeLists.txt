# lib/calib: targets and certificates, detection on rendered images, the central-camera
# calibration on synthetic views (unit) and on the real linelight-calib set (realdata).
# Tests that call the Ceres cost function directly link Ceres themselves (tracemet_calib
# keeps it private).
find_package(Ceres 2 REQUIRED CONFIG)
tracemet_add_test(calib intrinsics_test LABELS unit LIBS tracemet_calib)
tracemet_add_test(calib telecentric_test LABELS unit LIBS tracemet_calib)
tracemet_add_test(calib tilt_start_test LABELS unit LIBS tracemet_calib opencv_calib3d opencv_core)
tracemet_add_test(calib cost_test LABELS unit
  LIBS tracemet_calib Ceres::ceres opencv_calib3d opencv_core)
tracemet_add_test(calib target_test LABELS unit LIBS tracemet_calib)
tracemet_add_test(calib detect_test LABELS unit
  LIBS tracemet_calib opencv_imgproc opencv_imgcodecs opencv_core)
tracemet_add_test(calib realdata_test LABELS realdata
  LIBS tracemet_calib opencv_imgproc opencv_imgcodecs opencv_core)
tracemet_add_test(calib stage_direction_test LABELS unit LIBS tracemet_calib)
tracemet_add_test(calib laser_plane_test LABELS unit LIBS tracemet_calib)
