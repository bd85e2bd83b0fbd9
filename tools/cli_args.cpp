#include "tools/cli_args.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "core/error.h"
#include "core/sha256.h"

namespace tracemet::cli {

std::optional<std::string> ParsedArgs::get(const std::string& name) const {
  auto it = options.find(name);
  if (it == options.end()) return std::nullopt;
  return it->second;
}

std::string ParsedArgs::require(const std::string& command, const std::string& name) const {
  auto v = get(name);
  if (!v) throw UsageError(command + ": missing required option " + name);
  return *v;
}

ParsedArgs parse_args(const std::string& command, const std::vector<std::string>& args,
                      const std::set<std::string>& value_options,
                      const std::set<std::string>& flag_options) {
  ParsedArgs out;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a.rfind("--", 0) != 0 || a == "--") {
      out.positional.push_back(a);
      continue;
    }
    std::string name = a, value;
    bool has_inline_value = false;
    if (const auto eq = a.find('='); eq != std::string::npos) {
      name = a.substr(0, eq);
      value = a.substr(eq + 1);
      has_inline_value = true;
    }
    if (flag_options.count(name)) {
      if (has_inline_value) throw UsageError(command + ": option " + name + " takes no value");
      out.flags.insert(name);
    } else if (value_options.count(name)) {
      if (!has_inline_value) {
        if (i + 1 >= args.size()) throw UsageError(command + ": option " + name + " needs a value");
        value = args[++i];
      }
      if (out.options.count(name)) throw UsageError(command + ": option " + name + " given twice");
      out.options[name] = value;
    } else {
      throw UsageError(command + ": unknown option " + name + " (see 'tracemet help')");
    }
  }
  return out;
}

unsigned long long parse_unsigned(const std::string& command, const std::string& option,
                                  const std::string& value) {
  errno = 0;
  char* end = nullptr;
  const unsigned long long x = std::strtoull(value.c_str(), &end, 10);
  if (value.empty() || value[0] == '-' || *end != '\0' || errno == ERANGE)
    throw UsageError(command + ": " + option + " expects a non-negative integer, got '" + value + "'");
  return x;
}

double parse_number(const std::string& command, const std::string& option,
                    const std::string& value, double min_value, double max_value) {
  errno = 0;
  char* end = nullptr;
  const double x = std::strtod(value.c_str(), &end);
  if (value.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(x) || x < min_value ||
      x > max_value)
    throw UsageError(command + ": " + option + " expects a number in [" + std::to_string(min_value) +
                     ", " + std::to_string(max_value) + "], got '" + value + "'");
  return x;
}

namespace {

namespace fs = std::filesystem;

fs::path resolved(const std::string& p) {
  std::error_code ec;
  fs::path r = fs::weakly_canonical(fs::absolute(p, ec), ec);
  return ec ? fs::absolute(p) : r;
}

bool is_inside(const fs::path& inner, const fs::path& outer) {
  auto ia = inner.begin();
  for (auto ib = outer.begin(); ib != outer.end(); ++ib, ++ia)
    if (ia == inner.end() || *ia != *ib) return false;
  return true;
}

}  // namespace

void check_output_path(const std::string& command, const std::string& output,
                       const std::vector<std::string>& inputs,
                       const std::vector<std::string>& input_dirs) {
  const fs::path out = resolved(output);
  for (const auto& in : inputs)
    if (out == resolved(in))
      throw UsageError(command + ": the output " + output + " would overwrite the input " + in);
  for (const auto& dir : input_dirs)
    if (is_inside(out, resolved(dir)))
      throw UsageError(command + ": the output " + output +
                       " must not be written inside the input directory " + dir);
}

std::vector<std::string> split_commas(const std::string& s) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = s.find(',', start);
    out.push_back(s.substr(start, comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

nlohmann::json file_json(const std::string& path) {
  return {{"file", path}, {"sha256", sha256_file_hex(path)}};
}

}  // namespace tracemet::cli
