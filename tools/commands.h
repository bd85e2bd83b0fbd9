// The subcommands of the tracemet program. Each takes its arguments (after the command name)
// and returns the process exit code; errors are thrown as tracemet::Error and mapped to exit
// codes by main().
#pragma once

#include <string>
#include <vector>

namespace tracemet::cli {

int run_simulate(const std::vector<std::string>& args);
int run_reconstruct(const std::vector<std::string>& args);
int run_steps(const std::vector<std::string>& args);
int run_calibrate(const std::vector<std::string>& args);
int run_budget(const std::vector<std::string>& args);
int run_evaluate(const std::vector<std::string>& args);
int run_align(const std::vector<std::string>& args);
int run_report(const std::vector<std::string>& args);
int run_scan(const std::vector<std::string>& args);
int run_verify(const std::vector<std::string>& args);

}  // namespace tracemet::cli
