#include "triangulate/reconstruct.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <exception>

#include "core/error.h"
#include "triangulate/point_uncertainty.h"

namespace tracemet {

void ReconstructOptions::validate() const {
  stripe.validate();
  triangulation.validate();
  require(max_threads >= 0, "reconstruct options", "max_threads must be >= 0");
  require(std::isfinite(stage_position_u_mm) && stage_position_u_mm >= 0, "reconstruct options",
          "stage_position_u_mm must be finite and >= 0 (1 sigma, mm)");
  require(!total_covariance || point_covariance, "reconstruct options",
          "total_covariance needs point_covariance");
}

Json to_json(const ReconstructSummary& s) {
  return {{"schema", "tracemet.reconstruct_summary/1"},
          {"status", s.status},
          {"scan_id", s.scan_id},
          {"calibration_id", s.calibration_id},
          {"extractor", s.extractor},
          {"frames", s.frames},
          {"frames_without_stripe", s.frames_without_stripe},
          {"columns_searched", s.columns_searched},
          {"stripe_points", s.stripe_points},
          {"points", s.points},
          {"rejected_triangulation", s.rejected_triangulation},
          {"saturated_points", s.saturated_points},
          {"median_sigma_px", s.median_sigma_px},
          {"point_covariance", s.point_covariance},
          {"total_covariance", s.total_covariance},
          {"stage_position_u_mm", s.stage_position_u_mm},
          {"median_point_sigma_mm", s.median_point_sigma_mm}};
}

namespace {

struct FrameResult {
  std::vector<Eigen::Vector3d> xyz;
  std::vector<float> u, v, sigma_px;
  std::vector<std::array<float, 6>> covariance, total_covariance;
  long long columns = 0;
  long long stripe_points = 0;
  long long rejected = 0;
  long long saturated = 0;
};

}  // namespace

PointCloud reconstruct_scan(const ScanDirectory& scan, const SheetOfLightSensor& sensor,
                            const ReconstructOptions& options, ReconstructSummary* summary) {
  options.validate();
  const ScanManifest& m = scan.manifest();
  const std::string scan_json = (scan.dir() / "scan.json").string();
  if (m.roi.x + m.roi.width > sensor.camera.width || m.roi.y + m.roi.height > sensor.camera.height)
    throw InputError(scan_json + ": sensor.roi (" + std::to_string(m.roi.x) + ", " +
                     std::to_string(m.roi.y) + ", " + std::to_string(m.roi.width) + "x" +
                     std::to_string(m.roi.height) + ") does not fit the calibrated sensor of " +
                     std::to_string(sensor.camera.width) + "x" +
                     std::to_string(sensor.camera.height) + " px");

  StripeOptions stripe = options.stripe;
  stripe.bit_depth = m.bit_depth;
  if (options.noise_from_manifest && (m.noise.read_noise_dn > 0 || m.noise.dn_per_electron > 0)) {
    stripe.noise.read_noise_dn = m.noise.read_noise_dn;
    stripe.noise.dn_per_electron = m.noise.dn_per_electron;
  }
  stripe.validate();
  if (options.total_covariance && sensor.covariance.size() == 0)
    throw InputError("reconstruct: total_covariance needs a calibration with a covariance; "
                     "calibration '" + sensor.id + "' has none (a simulator truth?)");

  const int n = scan.frame_count();
  std::vector<FrameResult> results(n);
  // A failing frame records its error; after the parallel loop the error of the lowest frame
  // index is rethrown, so the message does not depend on thread scheduling.
  std::vector<std::exception_ptr> errors(n);
  auto process = [&](int i) {
    try {
      const cv::Mat image = scan.load_frame(i);
      StripeSummary stripe_summary;
      const std::vector<StripePoint> found = extract_stripe(image, stripe, &stripe_summary);
      FrameResult& r = results[i];
      r.columns = stripe_summary.columns;
      r.stripe_points = static_cast<long long>(found.size());
      const double d = scan.stage()[i].position_mm;
      for (const StripePoint& sp : found) {
        const Eigen::Vector2d uv(sp.u + m.roi.x, sp.v + m.roi.y);
        const auto p_cam = triangulate_pixel(sensor, uv, options.triangulation);
        if (!p_cam) {
          ++r.rejected;
          continue;
        }
        if (options.point_covariance) {
          Eigen::Matrix3d random;
          if (!random_point_covariance_at(sensor, *p_cam, sp.sigma_px, options.stage_position_u_mm,
                                          &random)) {
            ++r.rejected;  // the ray lies (numerically) in the laser plane
            continue;
          }
          if (options.total_covariance) {
            const auto j = point_jacobian_at(sensor, *p_cam, d, true);
            if (!j) {
              ++r.rejected;
              continue;
            }
            r.total_covariance.push_back(pack_covariance(
                random + j->d_p_d_sensor * sensor.covariance * j->d_p_d_sensor.transpose()));
          }
          r.covariance.push_back(pack_covariance(random));
        }
        r.saturated += sp.saturated;
        r.xyz.push_back(scan_from_cam_at(sensor, *p_cam, d));
        r.u.push_back(static_cast<float>(uv.x()));
        r.v.push_back(static_cast<float>(uv.y()));
        r.sigma_px.push_back(static_cast<float>(sp.sigma_px));
      }
    } catch (...) {
      errors[i] = std::current_exception();
    }
  };
  // A local arena limits the threads of this call only (not the whole process).
  const int threads = options.max_threads > 0 ? options.max_threads
                                              : tbb::this_task_arena::max_concurrency();
  tbb::task_arena arena(std::max(1, threads));
  arena.execute([&] { tbb::parallel_for(0, n, process); });
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);

  PointCloud cloud;
  ReconstructSummary s;
  s.scan_id = scan.scan_id();
  s.calibration_id = sensor.id;
  s.extractor = to_string(stripe.method);
  s.frames = n;
  std::size_t total = 0;
  for (const auto& r : results) total += r.xyz.size();
  cloud.xyz.reserve(total);
  cloud.frame.reserve(total);
  cloud.u.reserve(total);
  cloud.v.reserve(total);
  cloud.sigma_px.reserve(total);
  if (options.point_covariance) cloud.covariance_mm2.reserve(total);
  if (options.total_covariance) cloud.total_covariance_mm2.reserve(total);
  for (int i = 0; i < n; ++i) {
    const FrameResult& r = results[i];
    s.columns_searched += r.columns;
    s.stripe_points += r.stripe_points;
    s.rejected_triangulation += r.rejected;
    s.saturated_points += r.saturated;
    if (r.xyz.empty()) ++s.frames_without_stripe;
    cloud.xyz.insert(cloud.xyz.end(), r.xyz.begin(), r.xyz.end());
    cloud.frame.insert(cloud.frame.end(), r.xyz.size(), i);
    cloud.u.insert(cloud.u.end(), r.u.begin(), r.u.end());
    cloud.v.insert(cloud.v.end(), r.v.begin(), r.v.end());
    cloud.sigma_px.insert(cloud.sigma_px.end(), r.sigma_px.begin(), r.sigma_px.end());
    cloud.covariance_mm2.insert(cloud.covariance_mm2.end(), r.covariance.begin(),
                                r.covariance.end());
    cloud.total_covariance_mm2.insert(cloud.total_covariance_mm2.end(),
                                      r.total_covariance.begin(), r.total_covariance.end());
  }
  s.points = static_cast<long long>(cloud.size());
  if (!cloud.sigma_px.empty()) {
    std::vector<float> sig = cloud.sigma_px;
    std::nth_element(sig.begin(), sig.begin() + sig.size() / 2, sig.end());
    s.median_sigma_px = sig[sig.size() / 2];
  }
  s.point_covariance = options.point_covariance;
  s.total_covariance = options.total_covariance;
  s.stage_position_u_mm = options.stage_position_u_mm;
  if (!cloud.covariance_mm2.empty()) {
    std::vector<double> sig;
    sig.reserve(cloud.covariance_mm2.size());
    for (const auto& c : cloud.covariance_mm2) sig.push_back(std::sqrt(c[0] + c[3] + c[5]));
    std::nth_element(sig.begin(), sig.begin() + sig.size() / 2, sig.end());
    s.median_point_sigma_mm = sig[sig.size() / 2];
  }
  s.status = "ok";
  if (summary) *summary = s;
  return cloud;
}

}  // namespace tracemet
