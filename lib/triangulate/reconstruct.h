// Scan directory → point cloud: stripe extraction in every frame, triangulation of every
// stripe point, mosaic into the scan frame. Frames are processed in parallel (TBB); the
// output order and values do not depend on the number of threads.
#pragma once

#include <string>

#include "core/json_reader.h"
#include "geometry/point_cloud.h"
#include "io/scan_dir.h"
#include "stripe/stripe.h"
#include "triangulate/sensor.h"
#include "triangulate/triangulate.h"

namespace tracemet {

struct ReconstructOptions {
  StripeOptions stripe;               // method, prefilter, window...; noise/saturation are
                                      // taken from scan.json unless set explicitly
  bool noise_from_manifest = true;    // use scan.json sensor.noise for the stripe σ
  TriangulationOptions triangulation;
  int max_threads = 0;                // 0 = all cores
  // Per-point covariance (triangulate/point_uncertainty.h) stored in PointCloud::covariance_mm2
  // (the PLY's cxx..czz): the random part, stripe σ along v + stage reading u_d. false = off.
  bool point_covariance = true;
  // 1σ of a stage reading, mm, >= 0 (u_d; the stage's resolution/repeatability, e.g. seed 000:
  // 0.017 µm). Not in scan.json: it is a property of the stage, stated by the user.
  double stage_position_u_mm = 0.0;
  // Also the total covariance (random + calibration, PointCloud::total_covariance_mm2). Needs
  // a sensor with a covariance (InputError otherwise) and point_covariance.
  bool total_covariance = false;
  void validate() const;
};

struct ReconstructSummary {
  std::string status = "not run";     // "ok" once finished
  std::string scan_id;                // SHA-256 of scan.json
  std::string calibration_id;
  std::string extractor;              // stripe method name
  int frames = 0;
  int frames_without_stripe = 0;
  long long columns_searched = 0;
  long long stripe_points = 0;        // accepted by the extractor
  long long points = 0;               // triangulated into the cloud
  long long rejected_triangulation = 0;
  long long saturated_points = 0;
  double median_sigma_px = 0.0;
  bool point_covariance = false;         // covariance_mm2 filled
  bool total_covariance = false;         // total_covariance_mm2 filled
  double stage_position_u_mm = 0.0;      // u_d used
  // Median over the points of √(trace) of the random covariance (cxx + cyy + czz), mm; 0 if off.
  double median_point_sigma_mm = 0.0;
};

[[nodiscard]] Json to_json(const ReconstructSummary& summary);

// Throws InputError when the scan's ROI does not fit the calibrated sensor, IoError/InputError
// (naming the frame) for unreadable frames. The cloud's u, v are full-sensor pixels.
[[nodiscard]] PointCloud reconstruct_scan(const ScanDirectory& scan,
                                          const SheetOfLightSensor& sensor,
                                          const ReconstructOptions& options,
                                          ReconstructSummary* summary = nullptr);

}  // namespace tracemet
