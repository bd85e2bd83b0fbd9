// Planar calibration targets and their certificates.
//
// A target certificate (artefacts/targets/*.json, schema "tracemet.target_certificate/1"):
//   {"schema": "tracemet.target_certificate/1",
//    "id": "linelight_circles_7x7_37p5mm",          // unique, goes into every calibration
//    "type": "chessboard" | "symmetric_circles" | "asymmetric_circles",
//    "rows": 7, "cols": 7,                          // see the grid layout below
//    "pitch_mm": 37.5,                              // certified pitch
//    "u_pitch_mm": 0.01,                            // its standard uncertainty (k = 1), >= 0
//    "issuer": "...", "date": "YYYY-MM-DD",
//    "certificate_number": "...",                   // optional
//    "note": "..."}                                 // optional
// Every member except certificate_number and note is required; unknown members are an
// InputError naming them (JsonObjectReader), so "pich_mm" is a typo, not a default.
//
// Grid layout and point order (the order in which OpenCV's detectors return the points, so
// that object point k and detected image point k are the same feature):
//   chessboard:          rows x cols *inner* corners (OpenCV patternSize = (cols, rows));
//                        point k = i * cols + j at (j * pitch, i * pitch, 0).
//   symmetric_circles:   rows x cols circle centres, same formula, pitch = centre distance.
//   asymmetric_circles:  rows of `cols` circles each (OpenCV patternSize = (cols, rows)),
//                        alternate rows shifted by one pitch: point k = i * cols + j at
//                        ((2 j + i mod 2) * pitch, i * pitch, 0). pitch is OpenCV's
//                        "squareSize": the row spacing, half the distance between neighbours
//                        of one row (the diagonal neighbour is sqrt(2) * pitch away).
// The target frame has its origin at point 0, x along the rows (j), y along the columns (i),
// z = 0 on the target plane (z = x × y, so +z points away from a camera that sees point 0 at
// the top left with x to the right: the camera looks along +z of the target). mm.
//   OpenCV may start the numbering at another corner when the grid is symmetric under that
// rotation (180° for every grid, 90° for square grids): that is a rotation of the target
// frame about its normal, so it changes a view's pose, never the camera intrinsics. Steps that
// relate several views to one physical target frame (stage direction) must fix the corner.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/json_reader.h"

namespace tracemet {

enum class TargetType { kChessboard, kSymmetricCircles, kAsymmetricCircles };

// "chessboard" | "symmetric_circles" | "asymmetric_circles"
[[nodiscard]] std::string to_string(TargetType type);
// InputError naming `where` for an unknown name.
[[nodiscard]] TargetType target_type_from_string(const std::string& name, const std::string& where);

struct Target {
  std::string id;  // certificate id, recorded in every calibration made with the target
  TargetType type = TargetType::kChessboard;
  int rows = 0;           // see the grid layout above; >= 2 (chessboard inner corners >= 2)
  int cols = 0;           // >= 2
  double pitch_mm = 0;    // certified pitch, > 0
  double u_pitch_mm = 0;  // standard uncertainty of the pitch, >= 0
  std::string issuer;
  std::string date;                // of the certificate, as written in it
  std::string certificate_number;  // may be empty
  std::string note;                // may be empty

  [[nodiscard]] int num_points() const { return rows * cols; }
  // Throws InputError "<where>: ..." for rows/cols < 2, a non-positive or non-finite pitch,
  // a negative or non-finite uncertainty, or an empty id.
  void validate(const std::string& where) const;
};

// Object points in the target frame (mm, z = 0), in the detector order documented above.
[[nodiscard]] std::vector<Eigen::Vector3d> object_points(const Target& target);

// Strict reader of a certificate object; `where` (usually the file name) prefixes errors.
// A missing member is an InputError naming the file and the member
// ("targets/x.json: pitch_mm: required field is missing").
[[nodiscard]] Target target_from_json(const Json& json, const std::string& where);
// Reads a certificate file. IoError if unreadable, InputError if malformed (naming the file).
[[nodiscard]] Target read_target_certificate(const std::string& path);
[[nodiscard]] Json to_json(const Target& target);

}  // namespace tracemet
