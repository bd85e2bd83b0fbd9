add_library(tracemet_geometry plane.cpp sphere_fit.cpp triangle_mesh.cpp mesh_shapes.cpp mesh_topology.cpp
  spatial_order.cpp)
target_link_libraries(tracemet_geometry PUBLIC tracemet_core Eigen3::Eigen)
