// Runs the tracemet program from the build tree for the end-to-end tests: exit code, stdout,
// stderr (files in `scratch`), stdin closed.
#pragma once

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "core/file_util.h"
#include "test_util.h"

namespace tracemet::test {

struct RunResult {
  int exit_code = -1;
  std::string out, err;
};

inline std::filesystem::path tracemet_binary() {
  return binary_dir() / "tools" / "tracemet";
}

inline RunResult run_tracemet(const std::string& args, const std::filesystem::path& scratch) {
  const std::filesystem::path out = scratch / "stdout.txt", err = scratch / "stderr.txt";
  const std::string cmd = tracemet_binary().string() + " " + args + " >" + out.string() + " 2>" +
                          err.string() + " </dev/null";
  const int status = std::system(cmd.c_str());
  RunResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = read_file(out.string());
  r.err = read_file(err.string());
  return r;
}

}  // namespace tracemet::test
