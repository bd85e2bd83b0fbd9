// The printed surface of a planar calibration target as the virtual scanner renders it: a
// reflectance map of the target plate in the target frame (calib/target.h: origin at object
// point 0, x along the rows, y along the columns, z = 0 on the plate, mm).
//
// Layout (the features are exactly the object points of calib/target.h):
//   chessboard:  (rows + 1) x (cols + 1) squares of side pitch, covering
//                [-pitch, cols·pitch] x [-pitch, rows·pitch]; square (ix, iy) =
//                (floor(x/pitch), floor(y/pitch)) is black when ix + iy is even, so the
//                inner corners are the object points (j·pitch, i·pitch).
//   circles:     black discs of diameter circle_diameter_mm centred on the object points
//                (symmetric or asymmetric grid).
//   plate:       white, the bounding box of the pattern (squares, or circle centres ± radius)
//                grown by margin_mm on every side; outside the plate there is no target.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>

#include "calib/target.h"

namespace tracemet::sim {

struct CalibPatternOptions {
  // Circle targets: diameter of the printed discs, mm; 0 = 0.5 x pitch (the default; for an
  // asymmetric grid the nearest neighbours are sqrt(2)·pitch apart). Must be 0 for a
  // chessboard. Circles must not touch: diameter < pitch (symmetric) / sqrt(2)·pitch
  // (asymmetric).
  double circle_diameter_mm = 0.0;
  // White border of the plate around the pattern, mm; 0 = one pitch (OpenCV's detectors want
  // a quiet zone of about one square around the board).
  double margin_mm = 0.0;
  // Diffuse (Lambertian) reflectance of the white plate and of the black print, in [0, 1],
  // white > black.
  double white_reflectance = 0.9;
  double black_reflectance = 0.08;

  // InputError "<where>.<field>: ..." (or "<where>: <field>" at the top level) for out-of-range
  // values or a diameter that does not fit the target (needs the target: circle_diameter_mm given
  // for a chessboard is an error).
  void validate(const Target& target, const std::string& where) const;
};

class TargetPattern {
 public:
  // Validates both arguments (InputError).
  TargetPattern(const Target& target, const CalibPatternOptions& options);

  // Reflectance at (x, y) of the target frame: white, black, or -1 outside the plate.
  [[nodiscard]] double reflectance(double x, double y) const;
  // True when the reflectance is the same everywhere in the axis-aligned box
  // [x0, x1] x [y0, y1] (target frame, mm): no square edge, circle boundary or plate border
  // crosses it. Conservative: may say false for a uniform box, never true for an edge.
  [[nodiscard]] bool uniform(double x0, double y0, double x1, double y1) const;

  // Plate corners in the target frame (z = 0), counter-clockwise in (x, y).
  [[nodiscard]] std::array<Eigen::Vector3d, 4> plate_corners() const;
  // Corners of the printed pattern's bounding box (squares, or circle centres ± radius).
  [[nodiscard]] std::array<Eigen::Vector3d, 4> pattern_corners() const;
  [[nodiscard]] double circle_radius_mm() const { return radius_; }
  [[nodiscard]] double margin_mm() const { return margin_; }
  [[nodiscard]] const Target& target() const { return target_; }
  [[nodiscard]] const CalibPatternOptions& options() const { return options_; }

 private:
  Target target_;
  CalibPatternOptions options_;
  double pitch_ = 0.0;
  double radius_ = 0.0;  // circles only
  double margin_ = 0.0;
  // Pattern box (squares, or circle centres ± radius) and plate box, target frame, mm.
  double pat_x0_ = 0, pat_y0_ = 0, pat_x1_ = 0, pat_y1_ = 0;
  double plate_x0_ = 0, plate_y0_ = 0, plate_x1_ = 0, plate_y1_ = 0;
};

}  // namespace tracemet::sim
