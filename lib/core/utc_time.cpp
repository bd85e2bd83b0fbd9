#include "core/utc_time.h"

#include <ctime>

namespace tracemet {

std::string utc_now_iso8601() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return buf;
}

bool is_utc_iso8601(const std::string& t) {
  // YYYY-MM-DDTHH:MM:SS then optional .digits then Z
  if (t.size() < 20 || t.back() != 'Z') return false;
  const std::string pattern = "dddd-dd-ddTdd:dd:dd";
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    const bool digit = t[i] >= '0' && t[i] <= '9';
    if (pattern[i] == 'd' ? !digit : t[i] != pattern[i]) return false;
  }
  if (t.size() > 20) {
    if (t[19] != '.' || t.size() < 22) return false;
    for (std::size_t i = 20; i + 1 < t.size(); ++i)
      if (t[i] < '0' || t[i] > '9') return false;
  }
  const int month = std::stoi(t.substr(5, 2)), day = std::stoi(t.substr(8, 2));
  const int hour = std::stoi(t.substr(11, 2)), minute = std::stoi(t.substr(14, 2));
  const int second = std::stoi(t.substr(17, 2));
  return month >= 1 && month <= 12 && day >= 1 && day <= 31 && hour < 24 && minute < 60 &&
         second <= 60;
}

}  // namespace tracemet
