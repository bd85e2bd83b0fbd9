// Accuracy of the rendered stripe: on a noise-free 16-bit frame of a plane, the column-wise
// gray-weighted centroid (seed 000 eq 14) lies where the projection of the laser-sheet/surface
// intersection line says, for the telecentric, pinhole and Scheimpflug presets.
#include <gtest/gtest.h>

#include <cmath>

#include "acquire/sim/renderer.h"
#include "acquire/sim/sim_config.h"
#include "test_util.h"

namespace tracemet::sim {
namespace {

// Residual of the centroid against the true line: area sampling with 8 sub-rows of a Gaussian
// of 1σ ≈ 0.55 px plus the pixel box, sampled at integer rows, biases a centroid by < 1e-3 px
// (Poisson summation: exp(-2π²σ_eff²) ≈ 6e-4); 16-bit quantisation of a 35000 DN peak adds
// ~1e-5 px. 0.02 px is the bound.
constexpr double kCentroidTolPx = 0.02;

// v of the image of the line p0 + λ·dir (camera frame) at column u, by Newton on λ.
double line_row_at_column(const Camera& cam, const Eigen::Vector3d& p0, const Eigen::Vector3d& dir,
                          double u) {
  double lambda = 0.0;
  for (int it = 0; it < 50; ++it) {
    const auto uv = project(cam, p0 + lambda * dir);
    const auto uv2 = project(cam, p0 + (lambda + 1e-3) * dir);
    const double du = (uv2->x() - uv->x()) / 1e-3;
    const double step = (u - uv->x()) / du;
    lambda += step;
    if (std::abs(step * du) < 1e-12) break;
  }
  return project(cam, p0 + lambda * dir)->y();
}

void check_centroids(SimConfig c, const std::string& name) {
  // A plane (no bow / the flat top of level 2), no noise, no ambient light, 16 bit.
  c.bit_depth = 16;
  c.photometry = preset_sim_config("flat_noise_free_16bit").photometry;
  c.photometry.peak_electrons = 9000;  // well below the 16000 e- full well
  const auto artefact = make_artefact(c.artefact);
  const FrameRenderer renderer(c, *artefact);
  double reading = 0.0;
  double height = 0.0;
  if (c.artefact.type == ArtefactType::kStepMaster) {
    height = 0.070;  // level 2, x in [1.0, 1.5]: put the sheet at x = 1.25
    reading = reading_through(c, {1.25, 0.0, height});
  }
  Rng rng(test::seed_from_test_name());
  const RenderedFrame f = renderer.render(reading, rng);
  ASSERT_EQ(f.image.type(), CV_16UC1);
  ASSERT_EQ(f.saturated_pixels, 0);

  // The true line in the camera frame at this reading: sheet ∩ surface plane z_art = height.
  Eigen::Isometry3d cam_from_artefact = c.cam_from_artefact;
  cam_from_artefact.translation() += reading * c.stage.direction;
  const Eigen::Vector3d n_s = cam_from_artefact.linear().col(2);
  const double d_s = -n_s.dot(cam_from_artefact * Eigen::Vector3d(0, 0, height));
  const Eigen::Vector3d n_l = c.laser.plane.normal;
  const double d_l = c.laser.plane.d;
  const Eigen::Vector3d dir = n_l.cross(n_s).normalized();
  // Point on both planes closest to the origin.
  Eigen::Matrix3d a;
  a.row(0) = n_l.transpose();
  a.row(1) = n_s.transpose();
  a.row(2) = dir.transpose();
  const Eigen::Vector3d p0 = a.inverse() * Eigen::Vector3d(-d_l, -d_s, 0.0);

  double max_err = 0.0, sum_err = 0.0;
  int n = 0;
  for (int col = 8; col < c.roi.width - 8; col += 7) {
    int peak = 0;
    for (int r = 0; r < f.image.rows; ++r)
      if (f.image.at<std::uint16_t>(r, col) > f.image.at<std::uint16_t>(peak, col)) peak = r;
    double sw = 0, swr = 0;
    for (int r = std::max(0, peak - 5); r <= std::min(f.image.rows - 1, peak + 5); ++r) {
      const double w = f.image.at<std::uint16_t>(r, col);
      sw += w;
      swr += w * r;
    }
    ASSERT_GT(sw, 0) << name << " column " << col;
    const double v_centroid = c.roi.y + swr / sw;
    const double v_true = line_row_at_column(c.camera, p0, dir, c.roi.x + col);
    const double err = v_centroid - v_true;
    max_err = std::max(max_err, std::abs(err));
    sum_err += err;
    ++n;
  }
  EXPECT_LT(max_err, kCentroidTolPx) << name;
  std::cout << name << ": centroid vs true line over " << n << " columns: max |err| " << max_err
            << " px, mean " << sum_err / n << " px\n";
}

TEST(RenderAccuracy, FlatStripeCentroidMatchesProjectedLineTelecentric) {
  SimConfig c = preset_sim_config("flat_noise_free_16bit");
  c.artefact.flat.bow_mm = 0.0;
  check_centroids(c, "telecentric flat");
}

TEST(RenderAccuracy, StepLevelStripeCentroidMatchesProjectedLinePinhole) {
  check_centroids(preset_sim_config("pinhole_step_master"), "pinhole level 2");
}

TEST(RenderAccuracy, StepLevelStripeCentroidMatchesProjectedLineScheimpflug) {
  check_centroids(preset_sim_config("scheimpflug_step_master"), "scheimpflug level 2");
}

}  // namespace
}  // namespace tracemet::sim
