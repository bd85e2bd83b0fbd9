add_library(tracemet_core
  error.cpp
  json_reader.cpp
  sha256.cpp
  file_util.cpp
  random.cpp
  length_unit.cpp
  utc_time.cpp)
target_include_directories(tracemet_core PUBLIC ${PROJECT_SOURCE_DIR}/lib)
target_link_libraries(tracemet_core PUBLIC nlohmann_json::nlohmann_json Eigen3::Eigen)
# SHA-256 from OpenSSL's libcrypto (no CMake package config on Debian: pkg-config).
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBCRYPTO REQUIRED IMPORTED_TARGET libcrypto)
target_link_libraries(tracemet_core PRIVATE PkgConfig::LIBCRYPTO)
target_compile_definitions(tracemet_core PUBLIC TRACEMET_VERSION="${TRACEMET_VERSION}")
