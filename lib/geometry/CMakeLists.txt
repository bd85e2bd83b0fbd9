add_library(tracemet_geometry plane.cpp)
target_link_libraries(tracemet_geometry PUBLIC tracemet_core Eigen3::Eigen)
