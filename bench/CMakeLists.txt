# Google Benchmark programs. Run e.g. build/bench/bench_stripe --benchmark_repetitions=5
# (see bench/README.md for the measured numbers and the machine).
add_executable(bench_stripe bench_stripe.cpp)
target_include_directories(bench_stripe PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(bench_stripe PRIVATE tracemet_stripe tracemet_core opencv_core
  opencv_imgproc benchmark::benchmark)
# Loops on 64-byte boundaries, so that the baselines' times do not depend on where the linker
# puts them: the OpenCV baseline's argmax loop (a few instructions, one data-dependent branch)
# took 15-45 % longer when it straddled a 64-byte boundary (2026-12-24: 866-1073 against
# 716-746 µs, the same machine code).
target_compile_options(bench_stripe PRIVATE -falign-loops=64)

add_executable(bench_calibrate bench_calibrate.cpp)
target_include_directories(bench_calibrate PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(bench_calibrate PRIVATE tracemet_sim tracemet_calib opencv_calib3d
  opencv_core benchmark::benchmark)

add_executable(bench_point_uncertainty bench_point_uncertainty.cpp)
target_include_directories(bench_point_uncertainty PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(bench_point_uncertainty PRIVATE tracemet_sim tracemet_triangulate
  tracemet_uncertainty benchmark::benchmark)

add_executable(bench_step_evaluation bench_step_evaluation.cpp)
target_include_directories(bench_step_evaluation PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(bench_step_evaluation PRIVATE TRACEMET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(bench_step_evaluation PRIVATE tracemet_sim tracemet_triangulate
  tracemet_evaluate benchmark::benchmark)

# `cmake --build <dir> --target bench` builds every benchmark program.
add_custom_target(bench DEPENDS bench_stripe bench_calibrate bench_point_uncertainty
  bench_step_evaluation)

# Report generation of a 10⁶-point scan against its reconstruction (bench/README.md
# "bench_report"); runs the tracemet program of this build tree to make its inputs.
add_executable(bench_report bench_report.cpp)
target_include_directories(bench_report PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(bench_report PRIVATE TRACEMET_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TRACEMET_BINARY_DIR="${PROJECT_BINARY_DIR}")
target_link_libraries(bench_report PRIVATE tracemet_reports tracemet_triangulate
  benchmark::benchmark)
add_dependencies(bench_report tracemet)
add_dependencies(bench bench_report)

# Minimum-zone flatness against CGAL::Width_3 (bench/README.md "bench_flatness").
add_executable(bench_flatness bench_flatness.cpp)
target_link_libraries(bench_flatness PRIVATE tracemet_evaluate benchmark::benchmark)
add_dependencies(bench bench_flatness)

# ICP against PCL's (bench/README.md "bench_align"). PCL only in pcl_icp.cpp, compiled with the
# definitions its config exports (PITFALLS.md: C++14-built PCL 1.13 and Eigen over-alignment).
find_package(MPI COMPONENTS C)
find_package(PCL 1.10 CONFIG COMPONENTS common kdtree search registration)
if(PCL_FOUND)
  add_library(tracemet_bench_pcl STATIC pcl_icp.cpp)
  target_include_directories(tracemet_bench_pcl PRIVATE ${PCL_INCLUDE_DIRS})
  target_compile_definitions(tracemet_bench_pcl PRIVATE ${PCL_DEFINITIONS}
    EIGEN_HAS_CXX17_OVERALIGN=0)
  target_link_libraries(tracemet_bench_pcl PUBLIC Eigen3::Eigen PRIVATE ${PCL_LIBRARIES})
  add_executable(bench_align bench_align.cpp)
  target_include_directories(bench_align PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(bench_align PRIVATE tracemet_evaluate tracemet_bench_pcl
    benchmark::benchmark)
  add_dependencies(bench bench_align)
else()
  message(STATUS "PCL not found: bench_align (ICP against PCL) is not built")
endif()
