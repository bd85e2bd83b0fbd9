#include "calib/calibrate_set.h"

#include <cmath>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "calib/camera_refinement.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/sha256.h"

namespace tracemet {

namespace {

// The image as 8-bit grey for the detector: deeper data scaled from the set's bit depth.
cv::Mat read_grey8(const std::string& path, const std::string& bytes, int bit_depth) {
  const std::vector<unsigned char> buf(bytes.begin(), bytes.end());
  cv::Mat img = cv::imdecode(buf, cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE);
  if (img.empty()) throw IoError(path + ": cannot decode the image");
  if (img.depth() == CV_8U) return img;
  if (img.depth() != CV_16U)
    throw InputError(path + ": expected an 8- or 16-bit grey image, got OpenCV depth " +
                     std::to_string(img.depth()));
  cv::Mat out;
  img.convertTo(out, CV_8U, 255.0 / (std::ldexp(1.0, bit_depth) - 1.0));
  return out;
}

}  // namespace

void check_set_target(const CalibrationSet& set, const Target& target) {
  if (!set.target_id.empty() && set.target_id != target.id)
    throw InputError(set.dir + "/calibset.json: the set was taken with target '" +
                     set.target_id + "', the certificate given is '" + target.id + "'");
}

CameraModel set_camera_model(const CalibrationSet& set, const SetCalibrationOptions& options) {
  if (options.model && !set.camera_model.empty() &&
      camera_model_from_string(set.camera_model, set.dir + "/calibset.json: camera_model") !=
          *options.model)
    throw InputError("camera model " + to_string(*options.model) + " requested, but " + set.dir +
                     "/calibset.json says " + set.camera_model);
  if (options.model) return *options.model;
  if (set.camera_model.empty())
    throw InputError(set.dir + ": no calibset.json names the camera model: give it "
                     "(pinhole, scheimpflug or telecentric)");
  return camera_model_from_string(set.camera_model, set.dir + "/calibset.json: camera_model");
}

TargetDetection detect_in_set(const CalibrationSet& set, const CalibrationImage& image,
                              const Target& target, const DetectOptions& options) {
  const std::string path = set.path_of(image);
  const std::string bytes = read_file(path);
  const cv::Mat grey = read_grey8(path, bytes, set.bit_depth);
  TargetDetection d = detect_target(grey, target, image.file, options);
  d.image_sha256 = sha256_hex(bytes);
  if (set.has_manifest) {
    if (grey.cols != set.roi.width || grey.rows != set.roi.height)
      throw InputError(path + ": image is " + std::to_string(grey.cols) + " x " +
                       std::to_string(grey.rows) + " px, calibset.json's ROI " +
                       std::to_string(set.roi.width) + " x " + std::to_string(set.roi.height));
    const Eigen::Vector2d offset(set.roi.x, set.roi.y);
    for (Eigen::Vector2d& uv : d.image_points_px) uv += offset;
    d.image_width = set.image_width;
    d.image_height = set.image_height;
  }
  return d;
}

SetCameraCalibration calibrate_camera_from_set(const CalibrationSet& set, const Target& target,
                                               const SetCalibrationOptions& options) {
  check_set_target(set, target);
  SetCameraCalibration out;
  out.model = set_camera_model(set, options);
  std::vector<TargetDetection> detections;
  std::vector<int> views;
  for (const CalibrationImage* img : set.of_kind("target")) {
    detections.push_back(detect_in_set(set, *img, target, options.detect));
    views.push_back(img->view);
  }
  if (detections.empty()) throw InputError(set.dir + ": the set has no target images");
  if (out.model == CameraModel::kTelecentric) {
    TelecentricCalibrationResult r = calibrate_telecentric(target, detections, options.telecentric);
    out.json = to_json(r);
    out.result = r;
  } else {
    CentralCalibrationOptions central = options.central;
    central.model = out.model;
    CentralCalibrationResult r = calibrate_central(target, detections, central);
    out.json = to_json(r);
    out.result = r;
  }
  // Views are reported in input order, minus the skipped ones: match them by image name.
  for (const CalibratedView& v : out.result.views) {
    for (std::size_t i = 0; i < detections.size(); ++i) {
      if (detections[i].image_name == v.image_name) {
        out.view_of.push_back(views[i]);
        break;
      }
    }
  }
  if (out.view_of.size() != out.result.views.size())
    throw NumericalError(set.dir + ": a calibrated view does not match any target image");
  return out;
}

SetSensorCalibration calibrate_sensor_from_set(const CalibrationSet& set, const Target& target,
                                               const SetCalibrationOptions& options) {
  SetSensorCalibration out;
  out.camera = calibrate_camera_from_set(set, target, options);
  const CameraCalibrationResult& cam = out.camera.result;

  // ---- Laser plane: each laser image with the calibrated pose of its view.
  LaserPlaneOptions laser_options = options.laser;
  if (set.has_manifest) {
    laser_options.stripe.bit_depth = set.bit_depth;
    laser_options.stripe.noise.read_noise_dn = set.noise.read_noise_dn;
    laser_options.stripe.noise.dn_per_electron = set.noise.dn_per_electron;
  }
  std::vector<LaserImageView> laser_views;
  std::vector<std::string> laser_skipped;
  for (const CalibrationImage* img : set.of_kind("laser")) {
    int calibrated = -1;
    for (std::size_t i = 0; i < out.camera.view_of.size(); ++i)
      if (out.camera.view_of[i] == img->view) calibrated = static_cast<int>(i);
    if (calibrated < 0) {  // its target view was skipped by the camera calibration
      laser_skipped.push_back("skipped " + img->file + ": the target view " +
                              std::to_string(img->view) + " of its pose was not calibrated");
      continue;
    }
    LaserImageView v = read_laser_image(set.path_of(*img), cam.views[calibrated].image_name,
                                        set.has_manifest ? set.roi : Roi{});
    v.name = img->file;
    laser_views.push_back(std::move(v));
  }
  if (laser_views.empty())
    throw InputError(set.dir + ": no laser image pairs with a calibrated target view");
  out.laser = calibrate_laser_plane(cam, laser_views, laser_options);
  out.laser.summary.warnings.insert(out.laser.summary.warnings.begin(), laser_skipped.begin(),
                                    laser_skipped.end());

  // ---- Stage direction: one series per manifest series, captures in index order.
  std::map<int, StageSeries> by_series;
  for (const CalibrationImage* img : set.of_kind("motion")) {
    StageSeries& s = by_series[img->series];
    if (s.name.empty()) s.name = "motion series " + std::to_string(img->series);
    StageCapture c;
    c.detection = detect_in_set(set, *img, target, options.detect);
    c.stage_reading_mm = img->stage_reading_mm;
    s.captures.push_back(std::move(c));
  }
  if (by_series.empty()) throw InputError(set.dir + ": the set has no motion images");
  std::vector<StageSeries> series;
  for (auto& [index, s] : by_series) series.push_back(std::move(s));
  out.stage = calibrate_stage_direction(cam, target, series, options.stage);

  // ---- The sensor file.
  SheetOfLightSensor& sensor = out.sensor;
  sensor.camera = cam.camera;
  sensor.laser_plane_in_cam = out.laser.plane_in_cam;
  sensor.stage_direction_in_cam = out.stage.direction_in_cam;
  const int n_cam = static_cast<int>(param_names(cam.camera.model).size());
  const int i_plane = laser_plane_parameter_index(cam.camera.model);
  const int i_stage = stage_parameter_index(cam.camera.model);
  sensor.covariance = Eigen::MatrixXd::Zero(i_stage + 3, i_stage + 3);
  sensor.covariance.topLeftCorner(n_cam, n_cam) = cam.camera_covariance;
  sensor.covariance.block<4, 4>(i_plane, i_plane) = out.laser.covariance_normal_d;
  sensor.covariance.block<3, 3>(i_stage, i_stage) = out.stage.direction_covariance;
  // Cross blocks, from the sensitivities each calibration step reports: the plane and the
  // stage direction both depend on the camera and on the target pitch s (one target for all
  // the set's images; var(s) = (u_pitch/pitch)²). With δplane = cov(plane, c)·Σ_c⁻¹δc + …
  // and δn_d = D_c·δc + D_s·δs + noise (stage_direction.h):
  //   cov(plane, c) = laser.covariance_normal_d_camera,
  //   cov(n_d, c)   = D_c·Σ_c + u_s²·D_s·g_cᵀ    (g_c: the camera's pitch gradient, 0 central),
  //   cov(plane, n_d) = cov(plane, c)·D_cᵀ + cov(plane, s)·D_sᵀ.
  // The image noise of the three steps is independent.
  {
    const Eigen::MatrixXd& cov_cam = cam.camera_covariance;
    const double u_s = target.pitch_mm > 0 ? target.u_pitch_mm / target.pitch_mm : 0.0;
    const Eigen::VectorXd g_cam = calib_detail::pitch_gradient_camera(cam.camera);
    const Eigen::MatrixXd& d_c = out.stage.direction_camera_jacobian;
    const Eigen::Vector3d& d_s = out.stage.direction_pitch_jacobian;
    const Eigen::MatrixXd& plane_cam = out.laser.covariance_normal_d_camera;
    const Eigen::Vector4d& plane_s = out.laser.covariance_normal_d_pitch;
    const Eigen::MatrixXd stage_cam = d_c * cov_cam + (u_s * u_s) * d_s * g_cam.transpose();
    const Eigen::Matrix<double, 4, 3> plane_stage =
        plane_cam * d_c.transpose() + plane_s * d_s.transpose();
    sensor.covariance.block(i_plane, 0, 4, n_cam) = plane_cam;
    sensor.covariance.block(0, i_plane, n_cam, 4) = plane_cam.transpose();
    sensor.covariance.block(i_stage, 0, 3, n_cam) = stage_cam;
    sensor.covariance.block(0, i_stage, n_cam, 3) = stage_cam.transpose();
    sensor.covariance.block<4, 3>(i_plane, i_stage) = plane_stage;
    sensor.covariance.block<3, 4>(i_stage, i_plane) = plane_stage.transpose();
  }
  // Symmetrise the rounding of the parts (the reader checks symmetry).
  sensor.covariance = 0.5 * (sensor.covariance + sensor.covariance.transpose()).eval();

  Json views = Json::array();
  for (const CalibratedView& v : cam.views)
    views.push_back({{"image", v.image_name}, {"sha256", v.image_sha256}, {"rms_px", v.rms_px}});
  Json laser_views_json = Json::array();
  for (const LaserPlaneViewResult& v : out.laser.views)
    laser_views_json.push_back(
        {{"image", v.name}, {"points", v.num_points}, {"rms_mm", v.rms_mm}});
  std::map<std::string, std::string> sha_of;
  for (const CalibrationImage& img : set.images) sha_of[img.file] = img.sha256;
  for (Json& v : laser_views_json) v["sha256"] = sha_of[v.at("image").get<std::string>()];
  Json motion_images = Json::array();
  for (const CalibrationImage* img : set.of_kind("motion"))
    motion_images.push_back({{"image", img->file},
                             {"sha256", img->sha256},
                             {"stage_reading_mm", img->stage_reading_mm}});
  Json warnings = Json::array();
  for (const std::vector<std::string>* w :
       std::initializer_list<const std::vector<std::string>*>{
           &cam.summary.warnings, &out.laser.summary.warnings, &out.stage.summary.warnings})
    for (const std::string& s : *w) warnings.push_back(s);
  sensor.provenance = {
      {"calibration_set", {{"dir", set.dir}, {"has_manifest", set.has_manifest}}},
      {"target",
       {{"id", target.id},
        {"certificate_number", target.certificate_number},
        {"pitch_mm", target.pitch_mm},
        {"u_pitch_mm", target.u_pitch_mm}}},
      {"camera",
       {{"id", out.camera.json.at("id")},
        {"rms_px", cam.rms_px},
        {"sigma_px", cam.sigma_px},
        {"num_views", cam.num_views()},
        {"num_points", cam.num_points},
        {"views", views}}},
      {"laser_plane",
       {{"rms_mm", out.laser.summary.rms_mm},
        {"num_views", out.laser.summary.num_views},
        {"num_points", out.laser.summary.num_points},
        {"u_normal_rad", out.laser.u_normal_rad()},
        {"u_d_mm", out.laser.u_d_mm()},
        {"depth_convention", out.laser.summary.depth_convention},
        {"views", laser_views_json}}},
      {"stage",
       {{"rms_px", out.stage.rms_px},
        {"sigma_px", out.stage.sigma_px},
        {"num_series", out.stage.num_series()},
        {"num_captures", out.stage.num_captures},
        {"depth_source", out.stage.depth_source},
        {"images", motion_images}}},
      {"cross_covariances",
       "first order between camera, laser plane and stage direction (shared camera and target "
       "pitch); the image noise of the three steps is independent"},
      {"warnings", warnings},
      {"software", std::string("tracemet ") + TRACEMET_VERSION}};
  Json content = to_json(sensor);
  content.erase("id");
  sensor.id = sha256_hex(dump_json(content)).substr(0, 16);
  sensor.provenance["date_utc"] = cam.date_utc;
  sensor.validate("calibration of " + set.dir);
  return out;
}

}  // namespace tracemet
