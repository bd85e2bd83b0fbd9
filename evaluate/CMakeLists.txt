add_library(tracemet_evaluate step_height.cpp artefact_certificate.cpp decision.cpp
  parallel_planes.cpp step_evaluation.cpp
  # Master-piece frame chain (seed 001 §4.2): 3-2-1 datum frames and eq 23, with covariances.
  uncertain_transform.cpp datum_frame.cpp frame_chain.cpp)
target_include_directories(tracemet_evaluate PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tracemet_evaluate PUBLIC tracemet_triangulate tracemet_uncertainty
  tracemet_geometry tracemet_core)
