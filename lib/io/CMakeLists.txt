add_library(tracemet_io
  image_io.cpp stage_csv.cpp scan_dir.cpp calibration_set.cpp
  text_scan.cpp
  ply_format.cpp ply.cpp
  mesh_io.cpp stl.cpp ply_mesh.cpp obj.cpp off.cpp
  cloud_io.cpp pcd.cpp xyz.cpp)
target_link_libraries(tracemet_io
  PUBLIC tracemet_geometry tracemet_core opencv_core
  PRIVATE opencv_imgcodecs)
