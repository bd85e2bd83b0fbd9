// stage.csv: one row per frame, "frame,position_mm,time_s" (header required), frames 0..N-1
// in order, positions finite and strictly monotonic (either direction), times finite and
// non-decreasing. Errors name the file and the line.
#pragma once

#include <string>
#include <vector>

namespace tracemet {

struct StageSample {
  int frame = 0;
  double position_mm = 0.0;  // stage reading d_i along the calibrated direction n_d
  double time_s = 0.0;
};

// Parses and validates; `expected_frames` < 0 skips the row-count check. Throws InputError
// "<path>:<line>: ..." for a malformed row, NaN, a non-monotonic position, a wrong frame index,
// or fewer/more rows than expected_frames.
[[nodiscard]] std::vector<StageSample> parse_stage_csv(const std::string& text,
                                                       const std::string& path,
                                                       int expected_frames = -1);
[[nodiscard]] std::vector<StageSample> read_stage_csv(const std::string& path,
                                                      int expected_frames = -1);
[[nodiscard]] std::string format_stage_csv(const std::vector<StageSample>& samples);

}  // namespace tracemet
