# Google Benchmark programs. Run e.g. build/bench/bench_stripe --benchmark_repetitions=5
# (see bench/README.md for the measured numbers and the machine).
add_executable(bench_stripe bench_stripe.cpp)
target_link_libraries(bench_stripe PRIVATE tracemet_stripe tracemet_core opencv_core
  opencv_imgproc benchmark::benchmark)

# `cmake --build <dir> --target bench` builds every benchmark program.
add_custom_target(bench DEPENDS bench_stripe)
