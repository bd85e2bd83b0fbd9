#include "core/json_reader.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "core/error.h"
#include "core/file_util.h"

namespace tracemet {

Json parse_json(const std::string& text, const std::string& source_name) {
  try {
    return Json::parse(text);
  } catch (const Json::out_of_range& e) {
    // e.g. a number beyond the range of double (1e400)
    throw InputError(source_name + ": a value is out of range (" + e.what() + ")");
  } catch (const Json::parse_error& e) {
    // Convert the byte offset into line:column so the user can find the spot.
    const std::size_t offset = std::min<std::size_t>(e.byte == 0 ? 0 : e.byte - 1, text.size());
    std::size_t line = 1, column = 1;
    for (std::size_t i = 0; i < offset; ++i) {
      if (text[i] == '\n') {
        ++line;
        column = 1;
      } else {
        ++column;
      }
    }
    std::string reason = e.what();
    const auto pos = reason.find("parse error");
    if (pos != std::string::npos) reason = reason.substr(pos);
    throw InputError(source_name + ":" + std::to_string(line) + ":" + std::to_string(column) +
                     ": invalid JSON (" + reason + ")");
  } catch (const Json::exception& e) {
    throw InputError(source_name + ": invalid JSON (" + e.what() + ")");
  }
}

Json read_json_file(const std::string& path) { return parse_json(read_file(path), path); }

namespace {
// nlohmann writes NaN and infinity as null: a result must never silently lose a value.
void check_finite(const Json& j, const std::string& path) {
  if (j.is_number_float() && !std::isfinite(j.get<double>()))
    throw Error("internal: non-finite number at " + (path.empty() ? "/" : path) +
                " cannot be written as JSON");
  if (j.is_object())
    for (auto it = j.begin(); it != j.end(); ++it) check_finite(it.value(), path + "/" + it.key());
  if (j.is_array())
    for (std::size_t i = 0; i < j.size(); ++i) check_finite(j[i], path + "/" + std::to_string(i));
}
}  // namespace

std::string schema_of(const Json& json) {
  if (!json.is_object()) return "";
  const auto it = json.find("schema");
  if (it == json.end() || !it->is_string()) return "";
  return it->get<std::string>();
}

std::string dump_json(const Json& json) {
  check_finite(json, "");
  try {
    return json.dump(2) + "\n";
  } catch (const Json::type_error& e) {
    throw Error(std::string("internal: cannot serialise JSON: ") + e.what());
  }
}

JsonObjectReader::JsonObjectReader(const Json& object, std::string where)
    : object_(object), where_(std::move(where)) {
  if (!object_.is_object()) throw InputError(where_ + ": expected a JSON object");
}

bool JsonObjectReader::has(const std::string& key) const { return object_.contains(key); }

std::string JsonObjectReader::where(const std::string& key) const {
  // "file.json" + "camera" -> "file.json: camera"; "file.json: camera" + "m" -> ".m"
  if (where_.find(": ") == std::string::npos) return where_ + ": " + key;
  return where_ + "." + key;
}

const Json& JsonObjectReader::member(const std::string& key) {
  consumed_.insert(key);
  auto it = object_.find(key);
  if (it == object_.end()) throw InputError(where(key) + ": required field is missing");
  return *it;
}

const Json& JsonObjectReader::raw(const std::string& key) { return member(key); }

double JsonObjectReader::number(const std::string& key) {
  const Json& v = member(key);
  if (!v.is_number()) throw InputError(where(key) + ": expected a number, got " + v.dump());
  const double x = v.get<double>();
  if (!std::isfinite(x)) throw InputError(where(key) + ": must be finite");
  return x;
}

long long JsonObjectReader::integer(const std::string& key) {
  const Json& v = member(key);
  if (!v.is_number_integer())
    throw InputError(where(key) + ": expected an integer, got " + v.dump());
  return v.get<long long>();
}

std::string JsonObjectReader::string(const std::string& key) {
  const Json& v = member(key);
  if (!v.is_string()) throw InputError(where(key) + ": expected a string, got " + v.dump());
  return v.get<std::string>();
}

bool JsonObjectReader::boolean(const std::string& key) {
  const Json& v = member(key);
  if (!v.is_boolean()) throw InputError(where(key) + ": expected true or false, got " + v.dump());
  return v.get<bool>();
}

double JsonObjectReader::number_or(const std::string& key, double fallback) {
  if (!has(key)) {
    consumed_.insert(key);
    return fallback;
  }
  return number(key);
}

long long JsonObjectReader::integer_or(const std::string& key, long long fallback) {
  if (!has(key)) {
    consumed_.insert(key);
    return fallback;
  }
  return integer(key);
}

std::string JsonObjectReader::string_or(const std::string& key, const std::string& fallback) {
  if (!has(key)) {
    consumed_.insert(key);
    return fallback;
  }
  return string(key);
}

bool JsonObjectReader::boolean_or(const std::string& key, bool fallback) {
  if (!has(key)) {
    consumed_.insert(key);
    return fallback;
  }
  return boolean(key);
}

std::vector<double> JsonObjectReader::numbers(const std::string& key, int expected_size) {
  const Json& v = member(key);
  if (!v.is_array()) throw InputError(where(key) + ": expected an array of numbers");
  if (expected_size >= 0 && static_cast<int>(v.size()) != expected_size)
    throw InputError(where(key) + ": expected " + std::to_string(expected_size) +
                     " numbers, got " + std::to_string(v.size()));
  std::vector<double> out;
  out.reserve(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_number() || !std::isfinite(v[i].get<double>()))
      throw InputError(where(key) + "[" + std::to_string(i) + "]: expected a finite number");
    out.push_back(v[i].get<double>());
  }
  return out;
}

Eigen::MatrixXd JsonObjectReader::matrix(const std::string& key, int rows, int cols) {
  const Json& v = member(key);
  if (!v.is_array()) throw InputError(where(key) + ": expected an array of rows");
  const int n = static_cast<int>(v.size());
  if (rows >= 0 && n != rows)
    throw InputError(where(key) + ": expected " + std::to_string(rows) + " rows, got " +
                     std::to_string(n));
  if (n == 0) return Eigen::MatrixXd(0, 0);
  const int m = v[0].is_array() ? static_cast<int>(v[0].size()) : -1;
  if (m < 0 || (cols >= 0 && m != cols))
    throw InputError(where(key) + "[0]: expected an array of " +
                     (cols >= 0 ? std::to_string(cols) : std::string("n")) + " numbers");
  Eigen::MatrixXd out(n, m);
  for (int i = 0; i < n; ++i) {
    const std::string at = where(key) + "[" + std::to_string(i) + "]";
    if (!v[i].is_array() || static_cast<int>(v[i].size()) != m)
      throw InputError(at + ": expected an array of " + std::to_string(m) + " numbers");
    for (int j = 0; j < m; ++j) {
      if (!v[i][j].is_number() || !std::isfinite(v[i][j].get<double>()))
        throw InputError(at + "[" + std::to_string(j) + "]: expected a finite number");
      out(i, j) = v[i][j].get<double>();
    }
  }
  return out;
}

std::vector<std::string> JsonObjectReader::strings(const std::string& key) {
  const Json& v = member(key);
  if (!v.is_array()) throw InputError(where(key) + ": expected an array of strings");
  std::vector<std::string> out;
  out.reserve(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_string())
      throw InputError(where(key) + "[" + std::to_string(i) + "]: expected a string");
    out.push_back(v[i].get<std::string>());
  }
  return out;
}

Json matrix_to_json(const Eigen::MatrixXd& m) {
  Json rows = Json::array();
  for (int i = 0; i < m.rows(); ++i) {
    Json row = Json::array();
    for (int j = 0; j < m.cols(); ++j) row.push_back(m(i, j));
    rows.push_back(row);
  }
  return rows;
}

Eigen::Vector3d JsonObjectReader::vector3(const std::string& key) {
  const auto v = numbers(key, 3);
  return {v[0], v[1], v[2]};
}

Eigen::Vector3d JsonObjectReader::unit_vector3(const std::string& key, double tolerance) {
  const Eigen::Vector3d v = vector3(key);
  if (std::abs(v.norm() - 1.0) > tolerance) {
    std::ostringstream os;
    os.precision(12);
    os << where(key) << ": must be a unit vector (|n| = " << v.norm()
       << ", allowed deviation " << tolerance << ")";
    throw InputError(os.str());
  }
  return v;
}

JsonObjectReader JsonObjectReader::object(const std::string& key) {
  return JsonObjectReader(member(key), where(key));
}

void JsonObjectReader::finish() const {
  std::string unknown, known;
  for (auto it = object_.begin(); it != object_.end(); ++it) {
    if (!consumed_.count(it.key())) unknown += (unknown.empty() ? "'" : ", '") + it.key() + "'";
  }
  if (unknown.empty()) return;
  for (const auto& k : consumed_) known += (known.empty() ? "" : ", ") + k;
  throw InputError(where_ + ": unknown field(s) " + unknown + " (known here: " + known + ")");
}

Json to_json(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

}  // namespace tracemet
