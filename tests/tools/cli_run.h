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

// "" when the JSON `file` validates against `schema` (JSON Schema 2020-12, Debian
// python3-jsonschema through /usr/bin/python3), else the validator's first messages. Writes
// its output next to `file`.
inline std::string json_schema_errors(const std::filesystem::path& schema,
                                      const std::filesystem::path& file) {
  auto q = [](const std::string& s) { return "'" + s + "'"; };
  const std::filesystem::path out = file.parent_path() / "schema-check.txt";
  const std::string cmd =
      "/usr/bin/python3 -c 'import json,sys,jsonschema; s=json.load(open(sys.argv[1])); "
      "jsonschema.Draft202012Validator.check_schema(s); "
      "errs=[e.json_path+\": \"+e.message for e in "
      "jsonschema.Draft202012Validator(s).iter_errors(json.load(open(sys.argv[2])))]; "
      "print(\"\\n\".join(errs[:20])); sys.exit(1 if errs else 0)' " +
      q(schema.string()) + " " + q(file.string()) + " >" + q(out.string()) + " 2>&1";
  const int status = std::system(cmd.c_str());
  return status == 0 ? std::string()
                     : read_file(out.string()) + " (exit status " + std::to_string(status) + ")";
}

}  // namespace tracemet::test
