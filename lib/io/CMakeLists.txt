add_library(tracemet_io image_io.cpp stage_csv.cpp scan_dir.cpp ply.cpp calibration_set.cpp)
target_link_libraries(tracemet_io
  PUBLIC tracemet_geometry tracemet_core opencv_core
  PRIVATE opencv_imgcodecs)
