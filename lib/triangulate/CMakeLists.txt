find_package(TBB REQUIRED CONFIG)
# The sensor model (camera + laser plane + stage, with its JSON form) is its own small target so
# that the simulator can write calibrations without depending on stripe extraction.
add_library(tracemet_sensor sensor.cpp)
target_link_libraries(tracemet_sensor PUBLIC tracemet_camera tracemet_geometry tracemet_core)

# point_model.cpp instantiates the GUM engine's Jets (lib/uncertainty, PUBLIC: point_model.h
# returns uncertainty::Model).
add_library(tracemet_triangulate triangulate.cpp reconstruct.cpp point_uncertainty.cpp
  point_model.cpp)
target_link_libraries(tracemet_triangulate
  PUBLIC tracemet_sensor tracemet_stripe tracemet_io tracemet_uncertainty tracemet_camera
         tracemet_geometry tracemet_core
  PRIVATE TBB::tbb)
