# Per-scan reports (issue 7): the report model (JSON, schema in reports/schema/), the HTML
# rendering with inline SVG figures and embedded PNGs, and the PDF through headless Chromium.
set(build_info_cpp ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp)
add_custom_target(tracemet_build_info
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUTPUT=${build_info_cpp}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/build_info.cmake
  BYPRODUCTS ${build_info_cpp}
  COMMENT "git commit for report provenance")

add_library(tracemet_reports report_model.cpp html_report.cpp svg_plot.cpp figures.cpp
  pdf_render.cpp verification_html.cpp uncertainty_validation_html.cpp ${build_info_cpp})
add_dependencies(tracemet_reports tracemet_build_info)
target_include_directories(tracemet_reports PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tracemet_reports PUBLIC tracemet_evaluate tracemet_io tracemet_core
  PRIVATE opencv_imgproc opencv_imgcodecs)
