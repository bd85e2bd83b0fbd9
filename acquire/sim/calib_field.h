// Field names in error messages of the calibration-set configuration, in the style of
// JsonObjectReader::where(): "cfg.json: pattern.margin_mm".
#pragma once

#include <string>

namespace tracemet::sim {

// `where` + the member `key`: "<where>: key" at the top level, "<where>.key" below it.
inline std::string calib_field(const std::string& where, const std::string& key) {
  return where.find(": ") == std::string::npos ? where + ": " + key : where + "." + key;
}

}  // namespace tracemet::sim
