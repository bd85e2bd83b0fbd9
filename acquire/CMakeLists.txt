# acquire: frame sources. sim/ is the virtual scanner (tracemet_sim).
find_package(TBB CONFIG REQUIRED)

# The CGAL AABB tree (slow to compile) lives alone in artefact_mesh.cpp, so that CGAL's flags
# and compile time stay out of every other translation unit. Mesh files are read by lib/io.
add_library(tracemet_sim_mesh STATIC sim/artefact_mesh.cpp)
target_include_directories(tracemet_sim_mesh PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tracemet_sim_mesh
  PUBLIC tracemet_geometry tracemet_core Eigen3::Eigen
  PRIVATE tracemet_io CGAL::CGAL)

add_library(tracemet_sim
  sim/artefact.cpp
  sim/artefact_step_master.cpp
  sim/artefact_flat.cpp
  sim/artefact_sphere.cpp
  sim/sim_config.cpp
  sim/renderer.cpp
  sim/virtual_scanner.cpp
  sim/calib_pattern.cpp
  sim/calib_renderer.cpp
  sim/calib_poses.cpp
  sim/calibration_views.cpp
  sim/sensor_fault.cpp)
target_include_directories(tracemet_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tracemet_sim
  PUBLIC tracemet_sim_mesh tracemet_sensor tracemet_calib tracemet_camera tracemet_io tracemet_geometry tracemet_core
         opencv_core Eigen3::Eigen
  PRIVATE TBB::tbb)

# Regenerates acquire/sim/configs/*.json from the presets (not built by default):
#   cmake --build <dir> --target tracemet_sim_write_configs && <dir>/acquire/tracemet_sim_write_configs acquire/sim/configs
add_executable(tracemet_sim_write_configs EXCLUDE_FROM_ALL sim/write_configs_main.cpp)
target_link_libraries(tracemet_sim_write_configs PRIVATE tracemet_sim)

# Regenerates acquire/sim/configs/calib_*.json from the calibration-set presets (not built by
# default): <dir>/acquire/tracemet_sim_write_calib_configs acquire/sim/configs
add_executable(tracemet_sim_write_calib_configs EXCLUDE_FROM_ALL sim/calib_write_configs_main.cpp)
target_link_libraries(tracemet_sim_write_calib_configs PRIVATE tracemet_sim)
