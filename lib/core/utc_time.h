// Wall-clock time stamps for provenance (calibration dates, report times).
#pragma once

#include <string>

namespace tracemet {

// The current UTC time, ISO 8601 to the second: "2026-12-15T14:00:00Z".
[[nodiscard]] std::string utc_now_iso8601();

}  // namespace tracemet
