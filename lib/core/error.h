// Error policy of tracemet (DESIGN.md "Error policy"), written once and used everywhere.
//
// Library code never aborts and never prints: it throws a subclass of tracemet::Error whose
// message says what was wrong, where (file, line, field, frame) and, where useful, what to do.
// The CLI catches tracemet::Error, prints "error: <what()>" on stderr and exits with
// exit_code(). The codes are documented in docs/formats.md.
#pragma once

#include <stdexcept>
#include <string>

namespace tracemet {

enum class ExitCode : int {
  kOk = 0,
  kFailure = 1,         // a measurement ran but its verdict is "fail" (later issues)
  kUsage = 2,           // bad command line
  kInvalidInput = 3,    // bad input file: format, field, value, consistency
  kNumerical = 4,       // degenerate geometry or no convergence on valid input
  kIo = 5,              // a file could not be read or written (missing, permission, disk)
  // `tracemet verify`: no check failed, but some are inconclusive (U too large to prove
  // conformity): distinct from 1 so that a nightly job can tell "drifted out" from "unproven".
  kInconclusive = 6,
  kInternal = 70,       // a bug in tracemet: please report
};

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
  [[nodiscard]] virtual ExitCode exit_code() const { return ExitCode::kInternal; }
};

// The command line itself is wrong (unknown option, missing argument).
class UsageError : public Error {
 public:
  using Error::Error;
  [[nodiscard]] ExitCode exit_code() const override { return ExitCode::kUsage; }
};

// An input file or value is malformed or inconsistent. The message names the file and the
// line, field or frame.
class InputError : public Error {
 public:
  using Error::Error;
  [[nodiscard]] ExitCode exit_code() const override { return ExitCode::kInvalidInput; }
};

// A file could not be opened, read, written or renamed.
class IoError : public Error {
 public:
  using Error::Error;
  [[nodiscard]] ExitCode exit_code() const override { return ExitCode::kIo; }
};

// Valid input, but the computation is degenerate or did not converge.
class NumericalError : public Error {
 public:
  using Error::Error;
  [[nodiscard]] ExitCode exit_code() const override { return ExitCode::kNumerical; }
};

// Throws InputError("<context>: <what>") unless `condition` holds. For validate() methods.
void require(bool condition, const std::string& context, const std::string& what);

}  // namespace tracemet
