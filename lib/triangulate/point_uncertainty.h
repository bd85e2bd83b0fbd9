// Covariance of reconstructed points (seed 000 eq 18-20, generalised to every camera model).
//
// Measurement model of one point, in the scan frame (mm):
//   P = p(u, v; θ_cam, n_p, d_p) − d·n_d/|n_d|
// where p is the camera-frame point on the laser plane n_p·p + d_p = 0 whose image is the stripe
// position (u, v) (triangulate_pixel: seed 000 eq 16 telecentric, seed 003 eq 20 central), and d
// the logged stage reading (seed 000 eq 17). The inputs and their terms:
//   stripe   (u, v), px: covariance of the stripe position; the column extractor gives
//            diag(0, σ²) with σ = StripePoint::sigma_px along v (seed 000: (0, 0.01) px).
//            Random, independent between points.
//   stage    d, mm: u_d = PointUncertaintyOptions::stage_position_u_mm, the reading error of the
//            stage (seed 000: 0.017 µm). Random between frames, shared by the points of a frame.
//   calib    θ = every sensor parameter in sensor_parameter_names() order (camera.*, laser_plane
//            nx, ny, nz, d_mm, stage dx, dy, dz) with the joint covariance sensor.covariance,
//            rank-deficient unit-vector blocks included. Systematic: the same error for all
//            points of a scan (and of every scan made with that calibration).
// The unit vectors n_p and n_d enter normalised (the Jacobian columns are projected with
// I − n·nᵀ), so only their tangential covariance matters; a radial covariance component, which a
// unit vector cannot have, is ignored rather than turned into a false scale error.
//
// Jacobian (implicit function theorem on F(p) = [project(p) − (u, v); n_p·p + d_p] = 0):
//   A = [∂uv/∂p; n_pᵀ] (3x3),  ∂p/∂(u, v) = A⁻¹[I₂; 0],  ∂p/∂θ_cam = −A⁻¹[∂uv/∂θ_cam; 0],
//   ∂p/∂n_p = −A⁻¹[0; pᵀ](I − n_p n_pᵀ),  ∂p/∂d_p = −A⁻¹[0; 1],  ∂P/∂d = −n_d,
//   ∂P/∂n_d = −d·(I − n_d n_dᵀ)
// with camera.h's analytic projection Jacobians. Covariance V(P) = J·V·Jᵀ per term. This is the
// hot path of reconstruction; lib/triangulate/point_model.h has the same model for the GUM
// engine (ceres::Jet), and tests/triangulate/point_uncertainty_test.cpp checks both agree.
//
// Two points (seed 000 eq 19-20): ΔP = P₁ − P₂ with the calibration terms fully correlated
// (J_θ = J_θ,1 − J_θ,2, so a common shift or an error of the magnification acts on the
// difference only), stripe terms independent, the stage term shared when both points come from
// the same frame (then d₁ − d₂ is exact). Distance D = |ΔP|, u²(D) = gᵀV(ΔP)g, g = ΔP/D.
#pragma once

#include <Eigen/Core>
#include <optional>

#include "triangulate/sensor.h"
#include "triangulate/triangulate.h"

namespace tracemet {

struct PointUncertaintyOptions {
  // u_d: 1σ of a stage reading, mm, >= 0 (encoder resolution, repeatability). Default 0.
  double stage_position_u_mm = 0.0;
  // Include the calibration term (needs sensor.covariance; an empty covariance gives a zero
  // calibration term and PointCovariance::calibration_known = false).
  bool calibration = true;
  TriangulationOptions triangulation;
  // InputError "point uncertainty options: <field> ..." for a negative or non-finite u_d.
  void validate() const;
};

// One stripe point as the reconstruction saw it.
struct PointObservation {
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();  // full-sensor pixel
  double stage_position_mm = 0.0;                   // logged reading d of its frame
  // Covariance of (u, v), px²; symmetric PSD.
  Eigen::Matrix2d uv_covariance_px2 = Eigen::Matrix2d::Zero();
  int frame = -1;  // frame index; two points of the same frame (>= 0) share the stage error

  // The column extractor's point: u exact (the column), σ along v.
  [[nodiscard]] static PointObservation from_stripe(const Eigen::Vector2d& uv_px,
                                                    double stage_position_mm, double sigma_v_px,
                                                    int frame = -1);
};

// ∂P/∂inputs at one point; rows x, y, z of the scan frame.
struct PointJacobian {
  Eigen::Vector3d p_in_scan = Eigen::Vector3d::Zero();
  Eigen::Matrix<double, 3, 2> d_p_d_uv;  // mm/px
  Eigen::Vector3d d_p_d_stage_position;  // = −n_d
  // Columns in sensor_parameter_names() order; empty unless asked for.
  Eigen::Matrix<double, 3, Eigen::Dynamic> d_p_d_sensor;
};

// Jacobian at a point already triangulated (p_in_cam from triangulate_pixel of the same pixel),
// so the reconstruction does not triangulate twice. nullopt where project() has no value at
// p_in_cam or A is singular (the ray lies in the laser plane).
[[nodiscard]] std::optional<PointJacobian> point_jacobian_at(const SheetOfLightSensor& sensor,
                                                             const Eigen::Vector3d& p_in_cam,
                                                             double stage_position_mm,
                                                             bool with_sensor_parameters);
// Triangulates `uv_px` first; nullopt where triangulate_pixel() fails.
[[nodiscard]] std::optional<PointJacobian> point_jacobian(const SheetOfLightSensor& sensor,
                                                          const Eigen::Vector2d& uv_px,
                                                          double stage_position_mm,
                                                          const TriangulationOptions& options,
                                                          bool with_sensor_parameters);

// The terms of V(P), mm², scan frame.
struct PointCovariance {
  Eigen::Vector3d p_in_scan = Eigen::Vector3d::Zero();
  Eigen::Matrix3d stripe = Eigen::Matrix3d::Zero();       // random
  Eigen::Matrix3d stage = Eigen::Matrix3d::Zero();        // random (per frame)
  Eigen::Matrix3d calibration = Eigen::Matrix3d::Zero();  // systematic, shared by all points
  bool calibration_known = false;  // sensor.covariance was given and options.calibration on
  [[nodiscard]] Eigen::Matrix3d random() const { return stripe + stage; }
  [[nodiscard]] Eigen::Matrix3d total() const { return stripe + stage + calibration; }
};

// nullopt where the point cannot be triangulated. InputError for invalid options or an
// observation covariance that is not symmetric PSD.
[[nodiscard]] std::optional<PointCovariance> point_covariance(
    const SheetOfLightSensor& sensor, const PointObservation& observation,
    const PointUncertaintyOptions& options = {});

// The random part only, from a point already triangulated: the reconstruction's hot path
// (no allocation). σ along v only (the column extractor); false where point_jacobian_at fails.
[[nodiscard]] bool random_point_covariance_at(const SheetOfLightSensor& sensor,
                                              const Eigen::Vector3d& p_in_cam,
                                              double sigma_v_px, double stage_position_u_mm,
                                              Eigen::Matrix3d* covariance_mm2);

// Seed 000 eq 19-20: the difference ΔP = P₁ − P₂ and the distance D = |ΔP| of two points.
struct PointPairUncertainty {
  Eigen::Vector3d difference_mm = Eigen::Vector3d::Zero();  // P₁ − P₂
  Eigen::Matrix3d random = Eigen::Matrix3d::Zero();         // stripe + stage, mm²
  Eigen::Matrix3d calibration = Eigen::Matrix3d::Zero();    // fully correlated between points
  bool calibration_known = false;
  double distance_mm = 0.0;
  double u_distance_random_mm = 0.0;
  double u_distance_calibration_mm = 0.0;
  [[nodiscard]] Eigen::Matrix3d covariance() const { return random + calibration; }
  [[nodiscard]] double u_distance_mm() const;  // √(u_random² + u_calibration²)
};

// InputError naming "point 1"/"point 2" when a point cannot be triangulated, NumericalError
// when the points coincide (D = 0 has no gradient), plus point_covariance()'s errors.
[[nodiscard]] PointPairUncertainty point_pair_uncertainty(
    const SheetOfLightSensor& sensor, const PointObservation& first,
    const PointObservation& second, const PointUncertaintyOptions& options = {});

}  // namespace tracemet
