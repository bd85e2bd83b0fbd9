add_library(tracemet_camera camera.cpp)
target_link_libraries(tracemet_camera PUBLIC tracemet_geometry tracemet_core Eigen3::Eigen)
