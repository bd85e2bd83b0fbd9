add_executable(tracemet main.cpp cli_args.cpp cmd_simulate.cpp cmd_reconstruct.cpp cmd_steps.cpp
  cmd_calibrate.cpp cmd_budget.cpp cmd_evaluate.cpp cmd_align.cpp cmd_report.cpp cmd_verify.cpp)
target_include_directories(tracemet PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(tracemet PRIVATE tracemet_reports tracemet_verification tracemet_sim tracemet_calib tracemet_triangulate tracemet_evaluate
  tracemet_uncertainty tracemet_io tracemet_core)
