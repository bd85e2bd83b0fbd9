// Minimal, strict command-line parsing for the tracemet subcommands: every option must be
// known, every value present; violations are UsageError (exit code 2).
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace tracemet::cli {

struct ParsedArgs {
  std::vector<std::string> positional;
  std::map<std::string, std::string> options;  // "--out" -> value
  std::set<std::string> flags;                 // "--force"

  [[nodiscard]] std::optional<std::string> get(const std::string& name) const;
  // UsageError "<command>: missing required option <name>".
  [[nodiscard]] std::string require(const std::string& command, const std::string& name) const;
};

// `value_options` take a value ("--out X" or "--out=X"); `flag_options` take none.
[[nodiscard]] ParsedArgs parse_args(const std::string& command, const std::vector<std::string>& args,
                                    const std::set<std::string>& value_options,
                                    const std::set<std::string>& flag_options = {});

// Parses a non-negative integer option value; UsageError naming the option otherwise.
[[nodiscard]] unsigned long long parse_unsigned(const std::string& command,
                                                const std::string& option,
                                                const std::string& value);

// Parses a finite number option value within [min_value, max_value]; UsageError naming the
// option otherwise.
[[nodiscard]] double parse_number(const std::string& command, const std::string& option,
                                  const std::string& value, double min_value, double max_value);

// UsageError unless `output` is a different file from every one of `inputs` and does not lie
// inside any of `input_dirs` (raw data is never modified, inputs never overwritten).
void check_output_path(const std::string& command, const std::string& output,
                       const std::vector<std::string>& inputs,
                       const std::vector<std::string>& input_dirs = {});

// "a,b,c" → {"a", "b", "c"} (an option that lists files, e.g. --cad).
[[nodiscard]] std::vector<std::string> split_commas(const std::string& s);

// {"file": path, "sha256": ...} of an input file, as the results record their inputs. IoError if
// it cannot be read.
[[nodiscard]] nlohmann::json file_json(const std::string& path);

}  // namespace tracemet::cli
