// Line and token scanning shared by the text readers of lib/io (ASCII STL, OBJ, OFF, PCD,
// XYZ, ASCII PLY), so that they all tolerate CRLF and parse numbers the same way:
// locale-independent (std::from_chars), whole token or nothing.
#pragma once

#include <cstddef>
#include <optional>
#include <string_view>
#include <vector>

namespace tracemet {

// Splits text into lines at '\n', dropping a trailing '\r' (CRLF files), numbered from 1.
class LineReader {
 public:
  explicit LineReader(std::string_view text) : text_(text) {}
  // The next line (without its end-of-line), false at the end of the text.
  bool next(std::string_view& line);
  // Number of the line last returned by next() (1-based; 0 before the first).
  [[nodiscard]] int line_number() const { return line_number_; }
  // Byte offset of the first character not yet returned.
  [[nodiscard]] std::size_t offset() const { return pos_; }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  int line_number_ = 0;
};

// Splits `line` at any character of `separators`, skipping empty fields (so runs of blanks or
// ", " count once). `fields` is cleared first.
void split_fields(std::string_view line, std::vector<std::string_view>& fields,
                  std::string_view separators = " \t\r\f\v");

// The whole token as a number ("1e-3", "+2", "nan" and "inf" included: callers check
// finiteness where it matters); nullopt for anything else ("1.5mm", "", "1,5").
[[nodiscard]] std::optional<double> parse_double(std::string_view token);
// The whole token as a decimal integer (optional sign); nullopt otherwise or on overflow.
[[nodiscard]] std::optional<long long> parse_integer(std::string_view token);

// `line` up to the first '#' (comment), for the formats that allow trailing comments.
[[nodiscard]] std::string_view strip_comment(std::string_view line);

}  // namespace tracemet
