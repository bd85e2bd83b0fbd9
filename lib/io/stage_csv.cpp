#include "io/stage_csv.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "core/error.h"
#include "core/file_util.h"

namespace tracemet {
namespace {

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> split_commas(const std::string& line) {
  std::vector<std::string> out;
  std::string field;
  std::istringstream is(line);
  while (std::getline(is, field, ',')) out.push_back(trim(field));
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

double parse_double(const std::string& text, const std::string& where) {
  if (text.empty()) throw InputError(where + ": empty value");
  errno = 0;
  char* end = nullptr;
  const double x = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size() || errno == ERANGE)
    throw InputError(where + ": '" + text + "' is not a number");
  if (!std::isfinite(x)) throw InputError(where + ": '" + text + "' is not finite");
  return x;
}

}  // namespace

std::vector<StageSample> parse_stage_csv(const std::string& text, const std::string& path,
                                         int expected_frames) {
  std::vector<StageSample> samples;
  std::istringstream is(text);
  std::string line;
  int line_number = 0;
  bool header_seen = false;
  while (std::getline(is, line)) {
    ++line_number;
    const std::string stripped = trim(line);
    if (stripped.empty() || stripped[0] == '#') continue;
    const std::string where = path + ":" + std::to_string(line_number);
    const auto fields = split_commas(stripped);
    if (!header_seen) {
      if (fields.size() != 3 || fields[0] != "frame" || fields[1] != "position_mm" ||
          fields[2] != "time_s")
        throw InputError(where + ": expected the header 'frame,position_mm,time_s', got '" +
                         stripped + "'");
      header_seen = true;
      continue;
    }
    if (fields.size() != 3)
      throw InputError(where + ": expected 3 fields (frame,position_mm,time_s), got " +
                       std::to_string(fields.size()));
    StageSample s;
    const double frame = parse_double(fields[0], where + ": frame");
    if (frame != std::floor(frame) || frame < 0 || frame > 1e9)
      throw InputError(where + ": frame '" + fields[0] + "' is not a frame index");
    s.frame = static_cast<int>(frame);
    s.position_mm = parse_double(fields[1], where + ": position_mm");
    s.time_s = parse_double(fields[2], where + ": time_s");
    const int expected_index = static_cast<int>(samples.size());
    if (s.frame != expected_index)
      throw InputError(where + ": frame " + std::to_string(s.frame) + " out of order, expected " +
                       std::to_string(expected_index));
    if (samples.size() >= 2) {
      const double previous_step = samples.back().position_mm - samples[samples.size() - 2].position_mm;
      const double step = s.position_mm - samples.back().position_mm;
      if (step == 0.0 || (step > 0) != (previous_step > 0))
        throw InputError(where + ": position_mm " + fields[1] +
                         " breaks the monotonic stage motion (previous " +
                         std::to_string(samples.back().position_mm) + ")");
    } else if (samples.size() == 1 && s.position_mm == samples.back().position_mm) {
      throw InputError(where + ": position_mm " + fields[1] +
                       " repeats the previous position; positions must be strictly monotonic");
    }
    if (!samples.empty() && s.time_s < samples.back().time_s)
      throw InputError(where + ": time_s " + fields[2] + " goes backwards");
    samples.push_back(s);
  }
  if (!header_seen) throw InputError(path + ": empty stage log (no header)");
  if (expected_frames >= 0 && static_cast<int>(samples.size()) != expected_frames)
    throw InputError(path + ": has " + std::to_string(samples.size()) + " rows but the scan has " +
                     std::to_string(expected_frames) + " frames");
  return samples;
}

std::vector<StageSample> read_stage_csv(const std::string& path, int expected_frames) {
  return parse_stage_csv(read_file(path), path, expected_frames);
}

std::string format_stage_csv(const std::vector<StageSample>& samples) {
  std::string out = "frame,position_mm,time_s\n";
  char buf[96];
  for (const auto& s : samples) {
    // %.17g round-trips doubles exactly.
    std::snprintf(buf, sizeof buf, "%d,%.17g,%.17g\n", s.frame, s.position_mm, s.time_s);
    out += buf;
  }
  return out;
}

}  // namespace tracemet
