#include "io/ply_format.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include "core/error.h"
#include "io/byte_order.h"
#include "io/text_scan.h"

namespace tracemet::ply {
namespace {

bool parse_scalar_type(const std::string& s, ScalarType& type) {
  static const std::map<std::string, ScalarType> types = {
      {"char", ScalarType::kInt8},      {"int8", ScalarType::kInt8},
      {"uchar", ScalarType::kUint8},    {"uint8", ScalarType::kUint8},
      {"short", ScalarType::kInt16},    {"int16", ScalarType::kInt16},
      {"ushort", ScalarType::kUint16},  {"uint16", ScalarType::kUint16},
      {"int", ScalarType::kInt32},      {"int32", ScalarType::kInt32},
      {"uint", ScalarType::kUint32},    {"uint32", ScalarType::kUint32},
      {"float", ScalarType::kFloat32},  {"float32", ScalarType::kFloat32},
      {"double", ScalarType::kFloat64}, {"float64", ScalarType::kFloat64}};
  const auto it = types.find(s);
  if (it == types.end()) return false;
  type = it->second;
  return true;
}

template <typename T>
double load(const char* p, Encoding encoding) {
  return static_cast<double>(encoding == Encoding::kBinaryBigEndian ? load_be<T>(p)
                                                                    : load_le<T>(p));
}

bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

}  // namespace

int scalar_size(ScalarType type) {
  switch (type) {
    case ScalarType::kInt8:
    case ScalarType::kUint8:
      return 1;
    case ScalarType::kInt16:
    case ScalarType::kUint16:
      return 2;
    case ScalarType::kInt32:
    case ScalarType::kUint32:
    case ScalarType::kFloat32:
      return 4;
    case ScalarType::kFloat64:
      return 8;
  }
  return 1;
}

std::string encoding_name(Encoding encoding) {
  switch (encoding) {
    case Encoding::kAscii:
      return "ASCII";
    case Encoding::kBinaryLittleEndian:
      return "binary little-endian";
    case Encoding::kBinaryBigEndian:
      return "binary big-endian";
  }
  return "?";
}

int Element::property_index(std::string_view property_name) const {
  for (std::size_t k = 0; k < properties.size(); ++k)
    if (properties[k].name == property_name) return static_cast<int>(k);
  return -1;
}

const Element* Header::find(std::string_view element_name) const {
  for (const Element& e : elements)
    if (e.name == element_name) return &e;
  return nullptr;
}

Header parse_header(const std::string& bytes, const std::string& name) {
  LineReader lines(bytes);
  std::string_view line;
  if (!lines.next(line) || line != "ply")
    throw InputError(name + ": not a PLY file (no 'ply' magic)");
  Header header;
  bool have_format = false, end_seen = false;
  while (lines.next(line)) {
    const std::string where = name + ": header line " + std::to_string(lines.line_number());
    std::istringstream is{std::string(line)};
    std::string word;
    is >> word;
    if (word.empty() || word == "comment" || word == "obj_info") continue;
    if (word == "end_header") {
      end_seen = true;
      break;
    }
    if (word == "format") {
      std::string format;
      is >> format;
      if (format == "ascii") {
        header.encoding = Encoding::kAscii;
      } else if (format == "binary_little_endian") {
        header.encoding = Encoding::kBinaryLittleEndian;
      } else if (format == "binary_big_endian") {
        header.encoding = Encoding::kBinaryBigEndian;
      } else {
        throw InputError(where + ": PLY format '" + format +
                         "' is not supported (ascii, binary_little_endian, binary_big_endian)");
      }
      have_format = true;
    } else if (word == "element") {
      Element e;
      long long count = -1;
      is >> e.name >> count;
      if (e.name.empty() || count < 0) throw InputError(where + ": malformed element line");
      e.count = static_cast<std::size_t>(count);
      header.elements.push_back(e);
    } else if (word == "property") {
      if (header.elements.empty()) throw InputError(where + ": property before any element");
      Property p;
      std::string type;
      is >> type;
      if (type == "list") {
        std::string count_type, item_type;
        is >> count_type >> item_type >> p.name;
        p.is_list = true;
        if (!parse_scalar_type(count_type, p.count_type))
          throw InputError(where + ": unknown PLY type '" + count_type + "'");
        type = item_type;
      } else {
        is >> p.name;
      }
      if (!parse_scalar_type(type, p.type))
        throw InputError(where + ": unknown PLY type '" + type + "'");
      if (p.name.empty()) throw InputError(where + ": malformed property line (no name)");
      header.elements.back().properties.push_back(p);
    } else {
      throw InputError(where + ": unexpected '" + word + "' in the PLY header");
    }
  }
  if (!end_seen) throw InputError(name + ": PLY header has no end_header");
  if (!have_format) throw InputError(name + ": PLY header has no format line");
  header.data_offset = lines.offset();
  header.data_line = lines.line_number() + 1;

  // Never trust a header count: each record needs at least its fixed-size bytes (binary) or
  // two characters per property (ASCII: a digit and a separator).
  const bool ascii = header.encoding == Encoding::kAscii;
  std::size_t remaining = bytes.size() - std::min(bytes.size(), header.data_offset);
  for (const Element& e : header.elements) {
    std::size_t min_record = 0;
    for (const Property& p : e.properties)
      min_record +=
          ascii ? 2 : static_cast<std::size_t>(scalar_size(p.is_list ? p.count_type : p.type));
    if (min_record == 0) continue;
    if (e.count > remaining / min_record)
      throw InputError(name + ": element " + e.name + " declares " + std::to_string(e.count) +
                       " records but the file is too short to hold them (truncated?)");
    remaining -= e.count * min_record;
  }
  return header;
}

DataReader::DataReader(const std::string& bytes, const Header& header, std::string name)
    : bytes_(bytes),
      encoding_(header.encoding),
      name_(std::move(name)),
      pos_(std::min(header.data_offset, bytes.size())),
      line_(header.data_line) {}

std::string DataReader::record_context() const {
  const std::string place = encoding_ == Encoding::kAscii
                                ? "line " + std::to_string(record_line_)
                                : "byte offset " + std::to_string(record_offset_);
  return name_ + ": " + place + ": " + (record_element_ ? *record_element_ : std::string()) + " " +
         std::to_string(record_index_);
}

void DataReader::fail(const std::string& what) const {
  throw InputError(record_context() + ": " + what);
}

std::string_view DataReader::next_ascii_token() {
  while (pos_ < bytes_.size() && is_blank(bytes_[pos_])) ++pos_;
  if (pos_ >= bytes_.size() || bytes_[pos_] == '\n')
    fail(
        "the line ends before the record does (the header declares more properties than the "
        "line has values)");
  const std::size_t start = pos_;
  while (pos_ < bytes_.size() && !is_blank(bytes_[pos_]) && bytes_[pos_] != '\n') ++pos_;
  return std::string_view(bytes_).substr(start, pos_ - start);
}

double DataReader::read_value(ScalarType type) {
  if (encoding_ == Encoding::kAscii) {
    const std::string_view token = next_ascii_token();
    const auto value = parse_double(token);
    if (!value) fail("'" + std::string(token) + "' is not a number");
    return *value;
  }
  const std::size_t n = static_cast<std::size_t>(scalar_size(type));
  if (n > bytes_.size() - pos_)
    fail("file is truncated (" + std::to_string(bytes_.size() - pos_) +
         " bytes left, the record needs more)");
  const char* p = bytes_.data() + pos_;
  pos_ += n;
  return decode(p, type);
}

double DataReader::decode(const char* p, ScalarType type) const {
  return decode_scalar(p, type, encoding_);
}

double decode_scalar(const char* p, ScalarType type, Encoding encoding_) {
  switch (type) {
    case ScalarType::kInt8:
      return load<std::int8_t>(p, encoding_);
    case ScalarType::kUint8:
      return load<std::uint8_t>(p, encoding_);
    case ScalarType::kInt16:
      return load<std::int16_t>(p, encoding_);
    case ScalarType::kUint16:
      return load<std::uint16_t>(p, encoding_);
    case ScalarType::kInt32:
      return load<std::int32_t>(p, encoding_);
    case ScalarType::kUint32:
      return load<std::uint32_t>(p, encoding_);
    case ScalarType::kFloat32:
      return load<float>(p, encoding_);
    case ScalarType::kFloat64:
      return load<double>(p, encoding_);
  }
  return 0.0;
}

void DataReader::read_record(const Element& element, std::size_t index, std::vector<double>& values,
                             int keep_list, std::vector<double>& list_items) {
  const bool ascii = encoding_ == Encoding::kAscii;
  if (ascii) {
    // Blank lines between records are tolerated.
    while (pos_ < bytes_.size() && (is_blank(bytes_[pos_]) || bytes_[pos_] == '\n')) {
      if (bytes_[pos_] == '\n') ++line_;
      ++pos_;
    }
  }
  record_offset_ = pos_;
  record_line_ = line_;
  record_element_ = &element.name;
  record_index_ = index;
  if (!ascii) {
    // Records of scalars only have one size: one bounds check for the whole record.
    if (&element != fixed_element_) {
      fixed_element_ = &element;
      fixed_record_bytes_ = 0;
      for (const Property& p : element.properties) {
        if (p.is_list) {
          fixed_record_bytes_ = 0;
          break;
        }
        fixed_record_bytes_ += static_cast<std::size_t>(scalar_size(p.type));
      }
    }
    if (fixed_record_bytes_ > 0) {
      if (fixed_record_bytes_ > bytes_.size() - pos_)
        fail("file is truncated (" + std::to_string(bytes_.size() - pos_) +
             " bytes left, the record needs " + std::to_string(fixed_record_bytes_) + ")");
      values.resize(element.properties.size());
      list_items.clear();
      const char* p = bytes_.data() + pos_;
      for (std::size_t k = 0; k < element.properties.size(); ++k) {
        const ScalarType type = element.properties[k].type;
        values[k] = decode(p, type);
        p += scalar_size(type);
      }
      pos_ += fixed_record_bytes_;
      return;
    }
  }
  if (ascii && pos_ >= bytes_.size() && !element.properties.empty())
    fail("file ends before this record (truncated?)");
  values.resize(element.properties.size());
  list_items.clear();
  for (std::size_t k = 0; k < element.properties.size(); ++k) {
    const Property& p = element.properties[k];
    if (!p.is_list) {
      values[k] = read_value(p.type);
      continue;
    }
    const double length = read_value(p.count_type);
    // Bounded by what the rest of the file can hold, so a corrupt length cannot allocate.
    // (ASCII: each item is at least a digit, all but the last followed by a separator.)
    const std::size_t left = bytes_.size() - pos_;
    const std::size_t item_bytes = static_cast<std::size_t>(scalar_size(p.type));
    const double max_length = static_cast<double>(ascii ? (left + 1) / 2 : left / item_bytes);
    if (!(length >= 0.0) || length != std::floor(length) || length > max_length)
      fail("invalid list length " + std::to_string(length) + " for property " + p.name +
           " (truncated or corrupt file?)");
    const std::size_t n = static_cast<std::size_t>(length);
    const bool keep = static_cast<int>(k) == keep_list;
    if (!ascii && !keep) {
      pos_ += n * item_bytes;  // in bounds: checked above
    } else {
      for (std::size_t j = 0; j < n; ++j) {
        const double item = read_value(p.type);
        if (keep) list_items.push_back(item);
      }
    }
    values[k] = length;
  }
  if (ascii) {
    while (pos_ < bytes_.size() && is_blank(bytes_[pos_])) ++pos_;
    if (pos_ < bytes_.size() && bytes_[pos_] != '\n')
      fail("the line has more values than the header declares properties");
  }
}

}  // namespace tracemet::ply
