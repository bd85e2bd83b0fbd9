// UTC timestamps in the one text form tracemet writes and reads: ISO 8601 with a "Z".
#pragma once

#include <string>

namespace tracemet {

// The current time as "YYYY-MM-DDTHH:MM:SSZ" (UTC, whole seconds).
[[nodiscard]] std::string utc_now_iso8601();
// True for "YYYY-MM-DDTHH:MM:SS[.f...]Z" with month 1-12, day 1-31, hour < 24, minute < 60,
// second <= 60 (leap second). Offsets other than Z and local times are rejected.
[[nodiscard]] bool is_utc_iso8601(const std::string& text);

}  // namespace tracemet
