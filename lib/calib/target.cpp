#include "calib/target.h"

#include <cmath>
#include <sstream>

#include "core/error.h"

namespace tracemet {
namespace {

constexpr const char* kSchema = "tracemet.target_certificate/1";

std::string format_number(double x) {
  std::ostringstream os;
  os.precision(17);
  os << x;
  return os.str();
}

}  // namespace

std::string to_string(TargetType type) {
  switch (type) {
    case TargetType::kChessboard:
      return "chessboard";
    case TargetType::kSymmetricCircles:
      return "symmetric_circles";
    case TargetType::kAsymmetricCircles:
      return "asymmetric_circles";
  }
  throw Error("internal: unknown TargetType value " + std::to_string(static_cast<int>(type)));
}

TargetType target_type_from_string(const std::string& name, const std::string& where) {
  for (TargetType t :
       {TargetType::kChessboard, TargetType::kSymmetricCircles, TargetType::kAsymmetricCircles}) {
    if (name == to_string(t)) return t;
  }
  throw InputError(where + ": unknown target type '" + name +
                   "' (known: chessboard, symmetric_circles, asymmetric_circles)");
}

void Target::validate(const std::string& where) const {
  require(!id.empty(), where, "id must not be empty");
  require(rows >= 2, where, "rows must be >= 2, got " + std::to_string(rows));
  require(cols >= 2, where, "cols must be >= 2, got " + std::to_string(cols));
  require(std::isfinite(pitch_mm) && pitch_mm > 0, where,
          "pitch_mm must be finite and > 0, got " + format_number(pitch_mm));
  require(std::isfinite(u_pitch_mm) && u_pitch_mm >= 0, where,
          "u_pitch_mm must be finite and >= 0, got " + format_number(u_pitch_mm));
}

std::vector<Eigen::Vector3d> object_points(const Target& target) {
  std::vector<Eigen::Vector3d> points;
  points.reserve(static_cast<std::size_t>(target.num_points()));
  for (int i = 0; i < target.rows; ++i) {
    for (int j = 0; j < target.cols; ++j) {
      // Same formulas as OpenCV's calibration sample (samples/cpp/calibration.cpp).
      const double x = target.type == TargetType::kAsymmetricCircles ? (2 * j + i % 2) : j;
      points.emplace_back(x * target.pitch_mm, i * target.pitch_mm, 0.0);
    }
  }
  return points;
}

Target target_from_json(const Json& json, const std::string& where) {
  JsonObjectReader r(json, where);
  const std::string schema = r.string("schema");
  if (schema != kSchema)
    throw InputError(r.where("schema") + ": unsupported schema '" + schema + "' (expected " +
                     kSchema + ")");
  Target t;
  t.id = r.string("id");
  t.type = target_type_from_string(r.string("type"), r.where("type"));
  const long long rows = r.integer("rows");
  const long long cols = r.integer("cols");
  // Checked before the narrowing cast; validate() checks the lower bound.
  require(rows <= 10000 && cols <= 10000, where, "rows and cols must be <= 10000");
  t.rows = static_cast<int>(rows);
  t.cols = static_cast<int>(cols);
  t.pitch_mm = r.number("pitch_mm");
  t.u_pitch_mm = r.number("u_pitch_mm");
  t.issuer = r.string("issuer");
  t.date = r.string("date");
  t.certificate_number = r.string_or("certificate_number", "");
  t.note = r.string_or("note", "");
  r.finish();
  t.validate(where);
  return t;
}

Target read_target_certificate(const std::string& path) {
  return target_from_json(read_json_file(path), path);
}

Json to_json(const Target& t) {
  Json j{{"schema", kSchema},
         {"id", t.id},
         {"type", to_string(t.type)},
         {"rows", t.rows},
         {"cols", t.cols},
         {"pitch_mm", t.pitch_mm},
         {"u_pitch_mm", t.u_pitch_mm},
         {"issuer", t.issuer},
         {"date", t.date}};
  if (!t.certificate_number.empty()) j["certificate_number"] = t.certificate_number;
  if (!t.note.empty()) j["note"] = t.note;
  return j;
}

}  // namespace tracemet
