// Strict JSON input: parse errors name file, line and column; object readers reject unknown
// members so that a typo in a config ("pich_mm") is an error naming the field, not a value
// silently left at its default.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

namespace tracemet {

using Json = nlohmann::json;

// Parses `text`; on failure throws InputError "<source_name>:<line>:<column>: <reason>".
[[nodiscard]] Json parse_json(const std::string& text, const std::string& source_name);

// The "schema" member of an object, or "" when absent or not a string (never throws).
[[nodiscard]] std::string schema_of(const Json& json);

// Reads and parses a JSON file. IoError if it cannot be read, InputError if it is not JSON.
[[nodiscard]] Json read_json_file(const std::string& path);

// Serialises with 2-space indentation and a final newline (the on-disk form of every JSON
// file tracemet writes). A non-finite number anywhere is a tracemet::Error ("internal"): JSON
// cannot hold it, and nlohmann would silently write null.
[[nodiscard]] std::string dump_json(const Json& json);

// Reads the members of one JSON object. Every accessor records the key as consumed; finish()
// throws InputError naming every member that nobody asked for. Errors name the location as
// "<where>.<key>", e.g. "config.json: laser.line_width_mm".
class JsonObjectReader {
 public:
  // Throws InputError if `object` is not a JSON object.
  JsonObjectReader(const Json& object, std::string where);

  [[nodiscard]] bool has(const std::string& key) const;

  // Required finite number / integer / string / boolean.
  [[nodiscard]] double number(const std::string& key);
  [[nodiscard]] long long integer(const std::string& key);
  [[nodiscard]] std::string string(const std::string& key);
  [[nodiscard]] bool boolean(const std::string& key);
  // Optional variants: the fallback when the key is absent (a present key must be valid).
  [[nodiscard]] double number_or(const std::string& key, double fallback);
  [[nodiscard]] long long integer_or(const std::string& key, long long fallback);
  [[nodiscard]] std::string string_or(const std::string& key, const std::string& fallback);
  [[nodiscard]] bool boolean_or(const std::string& key, bool fallback);

  // Array of finite numbers; `expected_size` < 0 accepts any length.
  [[nodiscard]] std::vector<double> numbers(const std::string& key, int expected_size = -1);
  [[nodiscard]] Eigen::Vector3d vector3(const std::string& key);
  // A 3-vector that must have unit length within `tolerance` (e.g. a plane normal).
  [[nodiscard]] Eigen::Vector3d unit_vector3(const std::string& key, double tolerance = 1e-6);
  // Array of arrays of finite numbers, all of one length (row-major); `rows` / `cols` < 0
  // accept any size. An empty array gives a 0 x 0 matrix.
  [[nodiscard]] Eigen::MatrixXd matrix(const std::string& key, int rows = -1, int cols = -1);
  // Array of strings.
  [[nodiscard]] std::vector<std::string> strings(const std::string& key);

  // Nested object, strictly read by the returned reader (call its finish()).
  [[nodiscard]] JsonObjectReader object(const std::string& key);
  // Raw access to a member (marks it consumed). Throws if absent.
  [[nodiscard]] const Json& raw(const std::string& key);

  // "<where>.<key>" for error messages about values that passed the type check.
  [[nodiscard]] std::string where(const std::string& key) const;
  [[nodiscard]] const std::string& where() const { return where_; }

  // Throws InputError "<where>: unknown field(s) 'a', 'b' (known: ...)" when members remain.
  void finish() const;

 private:
  const Json& member(const std::string& key);
  const Json& object_;
  std::string where_;
  std::set<std::string> consumed_;
};

[[nodiscard]] Json to_json(const Eigen::Vector3d& v);
// Row-major array of arrays (what JsonObjectReader::matrix reads).
[[nodiscard]] Json matrix_to_json(const Eigen::MatrixXd& m);

}  // namespace tracemet
