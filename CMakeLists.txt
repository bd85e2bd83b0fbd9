cmake_minimum_required(VERSION 3.20)
# C is enabled for the PCL adapters to come: PCL's VTK config needs MPI::MPI_C (PITFALLS.md).
project(tracemet VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(TRACEMET_BUILD_TESTS "Build the GoogleTest suites" ON)
option(TRACEMET_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(TRACEMET_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

add_compile_options(-Wall -Wextra)
if(TRACEMET_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Every dependency in config mode.
find_package(Eigen3 3.3 REQUIRED CONFIG)
find_package(nlohmann_json 3.9 REQUIRED CONFIG)
find_package(OpenCV 4 REQUIRED CONFIG COMPONENTS core imgproc imgcodecs calib3d)
find_package(CGAL 5 REQUIRED CONFIG)
find_package(Threads REQUIRED)

# Version string baked into every output file.
set(TRACEMET_VERSION ${PROJECT_VERSION})

add_subdirectory(lib/core)
add_subdirectory(lib/geometry)
add_subdirectory(lib/uncertainty)
add_subdirectory(lib/camera)
add_subdirectory(lib/io)
add_subdirectory(lib/stripe)
add_subdirectory(lib/triangulate)
add_subdirectory(lib/calib)
add_subdirectory(acquire)
add_subdirectory(evaluate)
add_subdirectory(reports)
add_subdirectory(tools)

if(TRACEMET_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED CONFIG)
  add_subdirectory(tests)
endif()
if(TRACEMET_BUILD_BENCH)
  find_package(benchmark REQUIRED CONFIG)
  add_subdirectory(bench)
endif()
