# lib/calib: calibration targets (certificates), target detection (OpenCV) and the camera
# calibration with covariance (OpenCV initial estimate, Ceres refinement), and the laser-plane
# calibration from laser images of the target (stripe extraction of lib/stripe).
find_package(Ceres 2 REQUIRED CONFIG)
add_library(tracemet_calib target.cpp detect.cpp pose.cpp reprojection_cost.cpp
  camera_refinement.cpp tilt_start.cpp intrinsics.cpp telecentric.cpp stage_direction.cpp
  laser_plane.cpp)
target_link_libraries(tracemet_calib
  PUBLIC tracemet_stripe tracemet_io tracemet_camera tracemet_geometry tracemet_core Eigen3::Eigen
         opencv_core
  PRIVATE Ceres::ceres opencv_imgproc opencv_imgcodecs opencv_calib3d opencv_features2d)
# Calibration of a whole image set on disk (tracemet calibrate).
target_sources(tracemet_calib PRIVATE calibrate_set.cpp)
