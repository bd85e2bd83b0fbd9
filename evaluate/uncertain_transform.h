// A rigid transform b_from_a with its 6×6 covariance, and the perturbation convention that the
// covariance refers to (used by evaluate/datum_frame.h and evaluate/frame_chain.h).
//
// Parametrisation (storage order of every 6-vector, 6×6 covariance and Jacobian column here):
//   δ = [ωx, ωy, ωz (rad), δtx, δty, δtz (mm)],
//   b_from_a = perturbed(b̂_from_a, δ):  R = Exp(ω)·R̂,  t = t̂ + δt,
// i.e. the rotation vector ω is LEFT-multiplied (a small rotation about the axes of frame b) and
// δt is the displacement of frame a's origin, in frame b, mm. So the translation block of the
// covariance is directly the covariance of a's origin as seen in b (what a CMM report states)
// and the rotation block that of a's axes, both in b's axes. Exp(ω) is Rodrigues' rotation by
// |ω| about ω/|ω| (the angle-axis vector of calib/pose.h, ceres::AngleAxis, cv::Rodrigues).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>

#include "core/json_reader.h"

namespace tracemet {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

struct UncertainTransform {
  Eigen::Isometry3d value = Eigen::Isometry3d::Identity();  // b_from_a (name the variable so)
  Matrix6d covariance = Matrix6d::Zero();                   // of δ above: rad², rad·mm, mm²
};

// b_from_a moved by δ (see above).
[[nodiscard]] Eigen::Isometry3d perturbed(const Eigen::Isometry3d& b_from_a, const Vector6d& delta);

// The δ with perturbed(reference, δ) = b_from_a: ω = Log(R·R_refᵀ) (|ω| <= π), δt = t − t_ref.
// The error of an estimate against its truth in the parametrisation of its covariance.
[[nodiscard]] Vector6d pose_difference(const Eigen::Isometry3d& b_from_a,
                                       const Eigen::Isometry3d& reference);

// The same difference with the rotation taken about `centre` (a point of frame b) instead of
// a's origin: to = [Exp(ω), centre − Exp(ω)·centre + δ] ∘ from. ICP (evaluate/align.h) states
// its pose covariance in this form about the scan centroid, where rotation and translation
// are uncorrelated.
[[nodiscard]] Vector6d pose_difference_about(const Eigen::Isometry3d& to,
                                             const Eigen::Isometry3d& from,
                                             const Eigen::Vector3d& centre);
// The covariance of a perturbation about `centre` (pose_difference_about) re-expressed in this
// header's convention (rotation about a's origin) for the transform `b_from_a`: to first order
// δt = δ + ω × (t − centre).
[[nodiscard]] Matrix6d covariance_about_origin(const Matrix6d& covariance_about_centre,
                                               const Eigen::Isometry3d& b_from_a,
                                               const Eigen::Vector3d& centre);

// First-order Jacobians of products and inverses in this parametrisation (rows: δ of the
// result, columns: δ of the factor):
//   C = A·B:  δ_C = product_jacobian_left(A, B)·δ_A + product_jacobian_right(A)·δ_B,
//             left = [[I, 0], [−[R_A t_B]×, I]], right = [[R_A, 0], [0, R_A]];
//   D = A⁻¹:  δ_D = inverse_jacobian(A)·δ_A = [[−R_Aᵀ, 0], [−R_Aᵀ [t_A]×, −R_Aᵀ]]·δ_A.
[[nodiscard]] Matrix6d product_jacobian_left(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b);
[[nodiscard]] Matrix6d product_jacobian_right(const Eigen::Isometry3d& a);
[[nodiscard]] Matrix6d inverse_jacobian(const Eigen::Isometry3d& a);
// c_from_a = c_from_b · b_from_a of two independent uncertain transforms, and the inverse, with
// their first-order covariances (the Jacobians above).
[[nodiscard]] UncertainTransform compose(const UncertainTransform& c_from_b,
                                         const UncertainTransform& b_from_a);
[[nodiscard]] UncertainTransform inverse(const UncertainTransform& b_from_a);

// Checks a transform given as input: finite, rotation orthonormal (every entry of RᵀR − I
// within `rotation_tolerance`) with det R = +1, covariance finite, symmetric and positive
// semi-definite (to rounding). Throws InputError "<where>: ..." naming what is wrong.
void check_uncertain_transform(const UncertainTransform& t, double rotation_tolerance,
                               const std::string& where);

// JSON form {"rotation": 3×3 row-major, "translation_mm": [3], "covariance_rad_mm": 6×6}
// (docs/frame_chain.md). The reader accepts a rotation within 1e-6 of orthonormal (values
// printed with 7 significant digits) and returns the nearest rotation (SVD); a larger
// deviation, a reflection, a missing or unknown member is an InputError naming the member.
// "covariance_rad_mm" may be omitted (zero covariance) only when `covariance_required` is false.
[[nodiscard]] UncertainTransform uncertain_transform_from_json(const Json& json,
                                                               const std::string& where,
                                                               bool covariance_required = true);
[[nodiscard]] Json to_json(const UncertainTransform& t);

}  // namespace tracemet
