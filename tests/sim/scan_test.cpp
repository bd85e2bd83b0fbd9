// simulate_scan: a complete, hash-checked scan directory with ground truth, deterministic for a
// seed and independent of the thread count; never writes into an existing directory.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "acquire/sim/virtual_scanner.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/sha256.h"
#include "io/scan_dir.h"
#include "test_util.h"
#include "triangulate/sensor.h"

namespace tracemet::sim {
namespace {

namespace fs = std::filesystem;

// 12 frames of a 256-column ROI of the default system across the 20 µm step.
SimConfig small_scan_config() {
  SimConfig c = default_sim_config();
  c.roi.x += 384;
  c.roi.width = 256;
  c.stage.frames = 12;
  c.stage.start_mm = 0.45;
  return c;
}

TEST(SimulateScan, SameSeedGivesIdenticalFilesAndOtherSeedOtherFrames) {
  const SimConfig c = small_scan_config();
  const fs::path dir = test::scratch_dir();
  const std::uint64_t seed = test::seed_from_test_name();
  SimulateOptions one_thread;
  one_thread.threads = 1;
  one_thread.frames_per_batch = 5;
  const SimSummary a = simulate_scan(c, seed, dir / "a", one_thread);
  const SimSummary b = simulate_scan(c, seed, dir / "b");  // all cores, other batching
  const SimSummary o = simulate_scan(c, seed + 1, dir / "o");
  ASSERT_TRUE(a.completed);
  EXPECT_EQ(a.plan.frames, 12);
  EXPECT_EQ(a.scan_id, b.scan_id);  // scan.json identical, so every hash in it too
  EXPECT_EQ(read_file((dir / "a" / "scan.json").string()),
            read_file((dir / "b" / "scan.json").string()));
  EXPECT_NE(a.scan_id, o.scan_id);
  const ScanDirectory sa(dir / "a"), so(dir / "o");
  EXPECT_EQ(sa.frame_count(), 12);
  EXPECT_EQ(sa.manifest().file_sha256.at(frame_file_name(0)),
            ScanDirectory(dir / "b").manifest().file_sha256.at(frame_file_name(0)));
  EXPECT_NE(sa.manifest().file_sha256.at(frame_file_name(0)),
            so.manifest().file_sha256.at(frame_file_name(0)));
  EXPECT_EQ(a.calibration_id, o.calibration_id);  // same sensor
  EXPECT_EQ(a.saturated_pixels, 0);
  EXPECT_EQ(a.frames_without_stripe, 0);
  EXPECT_TRUE(a.warnings.empty());
}

TEST(SimulateScan, ManifestStageAndTruthDescribeTheScan) {
  const SimConfig c = small_scan_config();
  const fs::path dir = test::scratch_dir() / "scan";
  const std::uint64_t seed = test::seed_from_test_name();
  const SimSummary s = simulate_scan(c, seed, dir);
  const ScanDirectory scan(dir);  // checks every SHA-256 of the manifest
  const ScanManifest& m = scan.manifest();
  EXPECT_EQ(m.bit_depth, 8);
  EXPECT_EQ(m.roi.width, 256);
  EXPECT_EQ(m.roi.height, 160);
  EXPECT_EQ(m.operator_name, "virtual scanner");
  EXPECT_EQ(m.created_by, std::string("tracemet ") + TRACEMET_VERSION + " simulate");
  EXPECT_EQ(m.artefact_id, c.artefact.id);
  EXPECT_EQ(m.calibration_id, s.calibration_id);
  // All the signal-independent noise (read, background shot, quantisation: sim_config.h).
  const double g = c.photometry.dn_per_electron;
  EXPECT_DOUBLE_EQ(m.noise.read_noise_dn,
                   std::sqrt(std::pow(c.photometry.read_noise_electrons * g, 2) +
                             g * g * c.photometry.ambient_electrons + 1.0 / 12.0));
  EXPECT_DOUBLE_EQ(m.noise.dn_per_electron, c.photometry.dn_per_electron);
  EXPECT_TRUE(m.file_sha256.count("truth.json"));
  EXPECT_TRUE(m.file_sha256.count("stage.csv"));
  ASSERT_EQ(scan.stage().size(), 12u);
  for (int i = 0; i < 12; ++i) {
    EXPECT_DOUBLE_EQ(scan.stage()[i].position_mm, 0.45 + i * 0.01);
    EXPECT_DOUBLE_EQ(scan.stage()[i].time_s, i * 0.01);
  }
  const cv::Mat f0 = scan.load_frame(0);
  EXPECT_EQ(f0.cols, 256);
  EXPECT_EQ(f0.rows, 160);
  EXPECT_EQ(f0.type(), CV_8UC1);

  const Json truth = read_json_file((dir / "truth.json").string());
  EXPECT_EQ(truth["schema"], "tracemet.sim_truth/1");
  EXPECT_EQ(truth["seed"].get<std::uint64_t>(), seed);
  EXPECT_EQ(dump_json(truth["config"]), dump_json(to_json(c)));
  const Json& cal = truth["calibration"];
  EXPECT_EQ(cal["schema"], "tracemet.calibration/1");
  EXPECT_EQ(cal["id"].get<std::string>(), s.calibration_id);
  // The calibration object is the one documented in triangulate/sensor.h.
  const SheetOfLightSensor sensor = read_sensor_calibration((dir / "truth.json").string());
  EXPECT_EQ(sensor.id, s.calibration_id);
  EXPECT_EQ((sensor.laser_plane_in_cam.normal - c.laser.plane.normal).norm(), 0.0);
  EXPECT_EQ((sensor.stage_direction_in_cam - c.stage.direction).norm(), 0.0);
  EXPECT_EQ((sensor.camera.params - c.camera.params).norm(), 0.0);
  EXPECT_EQ(dump_json(cal), dump_json(to_json(sensor)));  // byte-identical to the lead's writer
  // Artefact truth: pose at reading 0, levels and jumps, blind corners.
  const Json& art = truth["artefact"];
  EXPECT_EQ(art["type"], "step_master");
  EXPECT_EQ(dump_json(art["cam_from_artefact"]), dump_json(to_json(c.cam_from_artefact)));
  ASSERT_EQ(art["levels"].size(), 5u);
  EXPECT_DOUBLE_EQ(art["levels"][4]["height_mm"].get<double>(), 0.47);
  EXPECT_DOUBLE_EQ(art["levels"][2]["x_min_mm"].get<double>(), 1.0);
  EXPECT_EQ(art["jumps_mm"].size(), 4u);
  ASSERT_EQ(art["edges"].size(), 4u);
  // D = H tan α for the 300 µm step (seed 000 eq 1).
  EXPECT_NEAR(art["edges"][3]["camera_hidden_width_mm"].get<double>(),
              0.3 * std::tan(29.9 * M_PI / 180), 0.003);
}

TEST(SimulateScan, ExistingDirectoryFailsWithNoPartialOutput) {
  const fs::path root = test::scratch_dir();
  const fs::path dir = root / "scan";
  fs::create_directories(dir);
  write_file_atomic((dir / "keep.txt").string(), "raw data");
  EXPECT_THROW((void)simulate_scan(small_scan_config(), 1, dir), IoError);
  EXPECT_EQ(read_file((dir / "keep.txt").string()), "raw data");
  int entries = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    (void)e;
    ++entries;
  }
  EXPECT_EQ(entries, 1);
  // Nothing staged next to it either.
  int siblings = 0;
  for (const auto& e : fs::directory_iterator(root)) {
    (void)e;
    ++siblings;
  }
  EXPECT_EQ(siblings, 1);
  // An invalid config fails before anything is created.
  SimConfig bad = small_scan_config();
  bad.bit_depth = 10;
  EXPECT_THROW((void)simulate_scan(bad, 1, root / "bad"), InputError);
  EXPECT_FALSE(fs::exists(root / "bad"));
}

}  // namespace
}  // namespace tracemet::sim
