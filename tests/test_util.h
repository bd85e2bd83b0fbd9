// Helpers shared by the test suites.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/random.h"

namespace tracemet::test {

// Seed derived from the running test's full name, so a failure is reproducible from its name
// alone (PoseLib/COLMAP practice).
inline std::uint64_t seed_from_test_name() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return seed_from_name(std::string(info->test_suite_name()) + "." + info->name());
}

// The build tree (ctest sets TRACEMET_BINARY_DIR; a test binary run by hand falls back to the
// current directory).
inline std::filesystem::path binary_dir() {
  const char* bin = std::getenv("TRACEMET_BINARY_DIR");
  return bin ? std::filesystem::path(bin) : std::filesystem::current_path();
}

// A fresh, empty scratch directory for the running test, under the build tree.
inline std::filesystem::path scratch_dir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::filesystem::path root = binary_dir() / "test-scratch";
  std::filesystem::path dir =
      root / (std::string(info->test_suite_name()) + "." + info->name());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// ../shared/data next to the project root, or empty when absent (tests then GTEST_SKIP).
inline std::filesystem::path shared_data_dir() {
  std::filesystem::path p = std::filesystem::path(TRACEMET_SOURCE_DIR) / ".." / "shared" / "data";
  std::error_code ec;
  return std::filesystem::is_directory(p, ec) ? p : std::filesystem::path();
}

// The message of the InputError that `f` throws; a test failure (and "") when it throws none.
inline std::string input_error_message(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected an InputError";
  return "";
}

// The sample standard deviation (divisor n − 1) of n >= 2 values, e.g. the scatter of a
// quantity over repeated simulated measurements.
inline double sample_stddev(const std::vector<double>& v) {
  double mean = 0.0, ss = 0.0;
  for (double x : v) mean += x / static_cast<double>(v.size());
  for (double x : v) ss += (x - mean) * (x - mean);
  return std::sqrt(ss / static_cast<double>(v.size() - 1));
}

}  // namespace tracemet::test
