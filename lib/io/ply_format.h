// The PLY container, shared by the point-cloud reader (io/ply.h) and the mesh reader
// (io/mesh_io.h) so that both accept the same files and word their errors the same way:
// one header parser and one reader of the data section.
//
// Accepted: format ascii, binary_little_endian and binary_big_endian 1.0; any number of elements
// in any order; scalar and list properties of the eight PLY types (char/int8 ... double/float64);
// comment and obj_info lines; CRLF line ends in the header and in ASCII data. In ASCII data each
// record is one line (blank lines between records are tolerated), which catches a header that
// declares more or fewer properties than the data holds.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace tracemet::ply {

enum class ScalarType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };
enum class Encoding { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

[[nodiscard]] int scalar_size(ScalarType type);              // bytes in binary files
// The binary value of `type` at `p` (scalar_size(type) readable bytes) in `encoding` (not ASCII).
[[nodiscard]] double decode_scalar(const char* p, ScalarType type, Encoding encoding);
[[nodiscard]] std::string encoding_name(Encoding encoding);  // "ASCII", "binary little-endian", ...

struct Property {
  std::string name;
  ScalarType type = ScalarType::kFloat32;  // the value type, or a list's item type
  bool is_list = false;
  ScalarType count_type = ScalarType::kUint8;  // type of a list's length
};

struct Element {
  std::string name;
  std::size_t count = 0;  // records
  std::vector<Property> properties;
  // Index of the property called `property_name`, -1 when absent.
  [[nodiscard]] int property_index(std::string_view property_name) const;
};

struct Header {
  Encoding encoding = Encoding::kAscii;
  std::vector<Element> elements;  // in file order (the data section's order)
  std::size_t data_offset = 0;    // first byte after the end_header line
  int data_line = 1;              // line number of that byte (for ASCII messages)
  // The element called `element_name`, nullptr when absent.
  [[nodiscard]] const Element* find(std::string_view element_name) const;
};

// Parses the header of `bytes` (the whole file; `name` names it in messages). InputError
// "<name>: not a PLY file (no 'ply' magic)", "<name>: header line N: ..." (unknown keyword or
// type, malformed element/property line, unsupported format), "<name>: PLY header has no
// end_header", and "<name>: element E declares N records but the file is too short to hold
// them (truncated?)" when the counts cannot fit the bytes that follow — checked here, before
// any reader allocates for a count it read from the file.
[[nodiscard]] Header parse_header(const std::string& bytes, const std::string& name);

// Reads the data section record by record, elements in header order. Every error is an
// InputError naming the place: "<name>: line N: vertex 7: ..." (ASCII) or
// "<name>: byte offset B: vertex 7: ..." (binary; B is where the record starts).
class DataReader {
 public:
  // `bytes` and `header` must outlive the reader.
  DataReader(const std::string& bytes, const Header& header, std::string name);

  // Reads record `index` of `element` (the next one in the file). values[k] receives scalar
  // property k, or the length of list property k; the items of list property `keep_list`
  // (-1: none) go to `list_items`, other lists are skipped. Errors: truncated data, a value that
  // is not a number (ASCII), a line with too few or too many values (ASCII), a negative,
  // fractional or impossibly long list length.
  void read_record(const Element& element, std::size_t index, std::vector<double>& values,
                   int keep_list, std::vector<double>& list_items);

  // "<name>: line N: <element> <index>" or "<name>: byte offset B: <element> <index>" for the
  // record last read, for messages about its values (e.g. a non-finite coordinate).
  [[nodiscard]] std::string record_context() const;

 private:
  double read_value(ScalarType type);
  double decode(const char* p, ScalarType type) const;  // no bounds check
  std::string_view next_ascii_token();
  [[noreturn]] void fail(const std::string& what) const;

  const std::string& bytes_;
  Encoding encoding_;
  std::string name_;
  std::size_t pos_;
  int line_;  // ASCII: line of pos_
  // The record being read, for messages.
  std::size_t record_offset_ = 0;
  int record_line_ = 0;
  const std::string* record_element_ = nullptr;  // the header's element name
  std::size_t record_index_ = 0;
  // Binary: the element whose records were last read and their size when every property is a
  // scalar (0: it has lists).
  const Element* fixed_element_ = nullptr;
  std::size_t fixed_record_bytes_ = 0;
};

}  // namespace tracemet::ply
