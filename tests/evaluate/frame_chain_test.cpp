// Master-piece frame chain (evaluate/frame_chain.h, seed 001 §4.2 eq 23) and the 3-2-1 datum
// frames it is fed with (evaluate/datum_frame.h).
//
// The simulated cell: a robot holds the part in front of a fixed laser-triangulation sensor
// (LTS) and presents one element per robot position. Each element is a box corner (three faces,
// points with normal noise σ = 2 µm per axis). The robot has large absolute pose errors
// (1–2 mm, 5 mrad at the flange, different per position, identical for master and production)
// and good repeatability (5 µm, 20 µrad per axis at the element, new at every visit). The
// master's element frames are known from a simulated CMM (1 µm, 5 µrad); the production part's
// elements deviate from the master's by known transforms (0.05 mm, 0.5 mrad) and it sits in the
// gripper 0.3 mm / 1 mrad away from where the master sat.
// Every golden value is the simulation's truth (the transforms the simulation was built from),
// never a value computed by the code under test.
#include "evaluate/frame_chain.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/random.h"
#include "evaluate/datum_frame.h"
#include "test_util.h"

namespace tracemet {
namespace {

constexpr double kNoiseMm = 0.002;  // point noise, 1σ per axis
constexpr int kPointsPerFace = 1500;
constexpr double kFaceMm = 10.0;  // face edge; points in [kEdgeMarginMm, kFaceMm]
constexpr double kEdgeMarginMm = 0.5;
constexpr double kRepeatRotRad = 20e-6;  // robot repeatability at the element, 1σ per axis
constexpr double kRepeatTransMm = 0.005;
constexpr double kCmmRotRad = 5e-6;  // CMM certificate, 1σ per axis
constexpr double kCmmTransMm = 0.001;
constexpr double kAbsRotRad = 5e-3;  // robot absolute error at the flange (angle)
constexpr double kAbsTransMinMm = 1.0, kAbsTransMaxMm = 2.0;
constexpr int kElements = 4;
constexpr double kHalfPi = 1.57079632679489661923;

Eigen::Isometry3d pose(const Eigen::Vector3d& rotation_vector, const Eigen::Vector3d& t) {
  Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
  const double a = rotation_vector.norm();
  if (a > 0) p.linear() = Eigen::AngleAxisd(a, rotation_vector / a).toRotationMatrix();
  p.translation() = t;
  return p;
}

Eigen::Vector3d random_unit(Rng& rng) {
  Eigen::Vector3d v(rng.normal(), rng.normal(), rng.normal());
  return v.normalized();
}

Vector6d random_delta(Rng& rng, double sigma_rot, double sigma_trans) {
  Vector6d d;
  for (int k = 0; k < 3; ++k) d(k) = sigma_rot * rng.normal();
  for (int k = 3; k < 6; ++k) d(k) = sigma_trans * rng.normal();
  return d;
}

Matrix6d diagonal_covariance(double sigma_rot, double sigma_trans) {
  Vector6d v;
  v << Eigen::Vector3d::Constant(sigma_rot * sigma_rot),
      Eigen::Vector3d::Constant(sigma_trans * sigma_trans);
  return v.asDiagonal();
}

// The three faces of a box corner whose 3-2-1 frame is the element frame: material in x, y, z
// <= 0; primary face z = 0 (normal +z), secondary x = 0 (+x), tertiary y = 0 (+y). Points in
// the LTS frame.
std::array<DatumCloud, 3> scan_corner(const Eigen::Isometry3d& lts_from_element, Rng& rng,
                                      double noise_mm, int per_face = kPointsPerFace) {
  std::array<DatumCloud, 3> faces = {DatumCloud{"A", {}, {}}, DatumCloud{"B", {}, {}}, DatumCloud{"C", {}, {}}};
  for (int f = 0; f < 3; ++f)
    for (int k = 0; k < per_face; ++k) {
      const double u = -(kEdgeMarginMm + (kFaceMm - kEdgeMarginMm) * rng.uniform());
      const double v = -(kEdgeMarginMm + (kFaceMm - kEdgeMarginMm) * rng.uniform());
      const Eigen::Vector3d p_in_element = f == 0   ? Eigen::Vector3d(u, v, 0)
                                           : f == 1 ? Eigen::Vector3d(0, u, v)
                                                    : Eigen::Vector3d(u, 0, v);
      const Eigen::Vector3d noise(rng.normal(), rng.normal(), rng.normal());
      faces[f].points.push_back(lts_from_element * p_in_element + noise_mm * noise);
    }
  return faces;
}

UncertainTransform fit_corner(const std::array<DatumCloud, 3>& faces) {
  return fit_datum_frame_321(faces[0], faces[1], faces[2]).cloud_from_datum;
}

// Where each robot position shows its element to the sensor: the corner 250 mm in front of the
// LTS with its (1,1,1) diagonal towards the sensor, so that all three faces are seen.
Eigen::Isometry3d view_pose(int i) {
  const Eigen::Quaterniond towards_sensor = Eigen::Quaterniond::FromTwoVectors(
      Eigen::Vector3d(1, 1, 1).normalized(), -Eigen::Vector3d::UnitZ());
  Eigen::Isometry3d v = Eigen::Isometry3d::Identity();
  v.linear() =
      (Eigen::AngleAxisd(0.4 * i, Eigen::Vector3d::UnitZ()) * towards_sensor).toRotationMatrix();
  v.translation() = Eigen::Vector3d(3.0 * i, -2.0 * i, 250.0 + 5.0 * i);
  return v;
}

// The simulated cell and one master + production measurement campaign.
struct Cell {
  // Truth.
  std::vector<Eigen::Isometry3d> part_from_element_master, part_from_element_prod;
  Eigen::Isometry3d lts_from_rob, flange_from_part_master, flange_from_part_prod;
  std::vector<Eigen::Isometry3d> rob_from_flange_nominal, rob_from_flange_actual;
  std::vector<Eigen::Isometry3d> part_from_lts_prod;  // truth at each production visit
  std::vector<Eigen::Isometry3d> lts_from_element_prod_visit;
  // What the code under test is given.
  MasterPart master;
  std::vector<ElementScan> master_scans, production_scans;
  // Intermediate truth for the datum frames (master visits, then production visits).
  std::vector<Eigen::Isometry3d> scanned_truth;
  std::vector<UncertainTransform> scanned_fit;
};

Cell simulate(std::uint64_t seed, double noise_mm = kNoiseMm) {
  Rng rng(seed);
  Cell c;
  // Element 0 materialises the part frame (its CMM frame is the part frame, exactly).
  c.part_from_element_master = {
      Eigen::Isometry3d::Identity(), pose({0.2, -0.4, 1.1}, {120, 10, -15}),
      pose({1.3, 0.2, -0.3}, {-20, 140, 25}), pose({-0.5, 0.9, 0.4}, {85, 95, -60})};
  c.part_from_element_prod.push_back(c.part_from_element_master[0]);
  for (int n = 1; n < kElements; ++n) {
    Vector6d dev;
    dev << 0.5e-3 * random_unit(rng), 0.05 * random_unit(rng);
    c.part_from_element_prod.push_back(perturbed(c.part_from_element_master[n], dev));
  }
  c.lts_from_rob = pose({0.3, -2.9, 0.2}, {650, -120, 900});
  c.flange_from_part_master = pose({0.1, -0.2, 0.3}, {5, -3, 250});
  c.flange_from_part_prod =
      c.flange_from_part_master * pose(1e-3 * random_unit(rng), 0.3 * random_unit(rng));
  // Robot positions: nominally the master element i appears at view_pose(i).
  for (int i = 0; i < kElements; ++i) {
    const Eigen::Isometry3d nominal = c.lts_from_rob.inverse() * view_pose(i) *
                                      c.part_from_element_master[i].inverse() *
                                      c.flange_from_part_master.inverse();
    const double trans = kAbsTransMinMm + (kAbsTransMaxMm - kAbsTransMinMm) * rng.uniform();
    c.rob_from_flange_nominal.push_back(nominal);
    c.rob_from_flange_actual.push_back(
        nominal * pose(kAbsRotRad * random_unit(rng), trans * random_unit(rng)));
  }
  // CMM certificate of the master.
  c.master.id = "sim-master";
  c.master.measured_by = "simulated CMM";
  c.master.date = "2024-01-01";
  for (int n = 0; n < kElements; ++n) {
    CertifiedElementFrame e;
    e.element_id = "E" + std::to_string(n);
    e.part_from_element.value = c.part_from_element_master[n];
    if (n > 0) {
      e.part_from_element.value =
          perturbed(c.part_from_element_master[n], random_delta(rng, kCmmRotRad, kCmmTransMm));
      e.part_from_element.covariance = diagonal_covariance(kCmmRotRad, kCmmTransMm);
    }
    c.master.elements.push_back(e);
  }
  // One visit per position and part: scan, fit.
  for (int production = 0; production < 2; ++production)
    for (int i = 0; i < kElements; ++i) {
      const Eigen::Isometry3d& flange_from_part =
          production ? c.flange_from_part_prod : c.flange_from_part_master;
      const Eigen::Isometry3d& part_from_element =
          production ? c.part_from_element_prod[i] : c.part_from_element_master[i];
      const Eigen::Isometry3d lts_from_part_abs =
          c.lts_from_rob * c.rob_from_flange_actual[i] * flange_from_part;
      const Eigen::Isometry3d at_abs = lts_from_part_abs * part_from_element;
      const Eigen::Isometry3d visit =
          perturbed(at_abs, random_delta(rng, kRepeatRotRad, kRepeatTransMm));
      const UncertainTransform fit = fit_corner(scan_corner(visit, rng, noise_mm));
      c.scanned_truth.push_back(visit);
      c.scanned_fit.push_back(fit);
      ElementScan s{i, "E" + std::to_string(i), fit};
      (production ? c.production_scans : c.master_scans).push_back(s);
      if (production) {
        c.lts_from_element_prod_visit.push_back(visit);
        // The visit moved the whole part by visit·at_abs⁻¹.
        c.part_from_lts_prod.push_back((visit * at_abs.inverse() * lts_from_part_abs).inverse());
      }
    }
  return c;
}

FrameChainOptions chain_options() {
  FrameChainOptions o;
  o.repeatability_rotation_rad = kRepeatRotRad;
  o.repeatability_translation_mm = kRepeatTransMm;
  return o;
}

// The naive chain: production element = (nominal robot pose chain)⁻¹ · lts_from_element.
Eigen::Isometry3d naive_part_from_element(const Cell& c, int i) {
  const Eigen::Isometry3d lts_from_part_nominal =
      c.lts_from_rob * c.rob_from_flange_nominal[i] * c.flange_from_part_master;
  return lts_from_part_nominal.inverse() * c.production_scans[i].lts_from_element.value;
}

// Named tolerances of eq 23 (5σ per component), from the error sources: four visits (master
// and production at position 0 and at position i), each with the repeatability and a 3-2-1 fit,
// plus the CMM. Fit σ of a plane tilt: σ_noise / (√N · s), s = std of a coordinate uniform over
// the face; the rotation about the primary normal comes from the secondary plane's tilt alike.
// The translation adds the position-0 rotation errors times the lever from element 0 to the
// element (< 200 mm here).
const double kFitRotRad =
    kNoiseMm / (std::sqrt(double(kPointsPerFace)) * (kFaceMm - kEdgeMarginMm) / std::sqrt(12.0));
// The origin: plane offsets at the centroids and the tilts over the ~10 mm from the face
// centroids to the corner.
const double kFitTransMm =
    std::hypot(kNoiseMm / std::sqrt(double(kPointsPerFace)), 10.0 * kFitRotRad);
const double kSigmaRotRad = std::sqrt(
    4 * (kFitRotRad * kFitRotRad + kRepeatRotRad * kRepeatRotRad) + kCmmRotRad * kCmmRotRad);
const double kSigmaTransMm = std::sqrt(
    4 * (kFitTransMm * kFitTransMm + kRepeatTransMm * kRepeatTransMm) + kCmmTransMm * kCmmTransMm +
    std::pow(200.0 * std::sqrt(2.0) * std::hypot(kFitRotRad, kRepeatRotRad), 2));
const double kEq23RotTolRad = 5 * kSigmaRotRad;
// How much worse the naive chain (nominal robot poses) must be, on the RMS element position.
// Expected ratio: naive ≈ |t_abs + ω_abs × lever| ≈ 1.5 mm ⊕ 5 mrad × ~250 mm ≈ 2 mm, eq 23 ≈
// √3 × (4 visits ⊕ position-0 rotation × lever) ≈ √3 × 11 µm ≈ 19 µm, so ~100 with these
// figures (and ~50 in rotation: 5 mrad against √3·2·(20 µrad ⊕ fit)); asserted with a factor 2
// of margin. With the repeatability seed 001 measured (< 6 µm max distance, ~2 µm per axis) the
// gain is ~250.
constexpr double kNaiveWorseFactor = 50.0;
const double kEq23TransTolMm = 5 * kSigmaTransMm;

// ---------------------------------------------------------------------------------------------
// Datum frames

TEST(DatumFrame, NoiseFreeCornerIsRecoveredTo1e9) {
  // Coordinates ~250 mm: 1e-9 mm / rad is ~1e4 ulps of rounding margin.
  constexpr double kExactTol = 1e-9;
  Rng rng(test::seed_from_test_name());
  const Eigen::Isometry3d truth = view_pose(2) * pose(0.1 * random_unit(rng), random_unit(rng));
  const DatumFrame frame = [&] {
    const auto faces = scan_corner(truth, rng, 0.0, 300);
    return fit_datum_frame_321(faces[0], faces[1], faces[2]);
  }();
  const Vector6d err = pose_difference(frame.cloud_from_datum.value, truth);
  EXPECT_LT(err.head<3>().norm(), kExactTol);
  EXPECT_LT(err.tail<3>().norm(), kExactTol);
  EXPECT_LT(frame.cloud_from_datum.covariance.cwiseAbs().maxCoeff(), 1e-20);
  EXPECT_EQ(frame.summary.status, "ok");
  ASSERT_EQ(frame.summary.planes.size(), 3u);
  EXPECT_EQ(frame.summary.planes[1].name, "B");
  EXPECT_EQ(to_json(frame.summary)["planes"][2]["role"], "tertiary");
  EXPECT_NO_THROW((void)dump_json(to_json(DatumFrameOptions{})));
  // The faces are orthogonal by construction.
  EXPECT_NEAR(frame.summary.primary_secondary_angle_rad, kHalfPi, kExactTol);
  EXPECT_NEAR(frame.summary.tertiary_angle_rad, kHalfPi, kExactTol);
}

TEST(DatumFrame, RobustFitIgnoresGrossOutliers) {
  // 2 % of the primary face's points 0.2 mm off (spatter): Tukey weights reject them.
  Rng rng(test::seed_from_test_name());
  const Eigen::Isometry3d truth = view_pose(1);
  auto faces = scan_corner(truth, rng, kNoiseMm);
  const Eigen::Vector3d up = truth.linear().col(2);
  for (std::size_t k = 0; k < faces[0].points.size(); k += 50) faces[0].points[k] += 0.2 * up;
  const DatumFrame frame = fit_datum_frame_321(faces[0], faces[1], faces[2]);
  const Vector6d err = pose_difference(frame.cloud_from_datum.value, truth);
  const Matrix6d& cov = frame.cloud_from_datum.covariance;
  for (int k = 0; k < 6; ++k) EXPECT_LT(std::abs(err(k)), 5 * std::sqrt(cov(k, k))) << k;
  EXPECT_GE(frame.summary.planes[0].rejected, faces[0].points.size() / 50);
}

// Expects an InputError whose message contains every needle.
void expect_input_error(const std::function<void()>& f, const std::vector<std::string>& needles) {
  try {
    f();
    ADD_FAILURE() << "no error; expected one mentioning '" << needles.front() << "'";
  } catch (const InputError& e) {
    for (const auto& n : needles)
      EXPECT_NE(std::string(e.what()).find(n), std::string::npos) << e.what();
  }
}

TEST(DatumFrame, DegenerateDatumsNameTheDatum) {
  Rng rng(test::seed_from_test_name());
  const Eigen::Isometry3d truth = view_pose(0);
  const auto faces = scan_corner(truth, rng, kNoiseMm);
  // Secondary = the primary face shifted 1 mm along its normal: parallel planes.
  DatumCloud parallel{"B-parallel", {}, {}};
  for (const auto& p : faces[0].points) parallel.points.push_back(p + truth.linear().col(2));
  expect_input_error([&] { (void)fit_datum_frame_321(faces[0], parallel, faces[2]); },
                     {"secondary datum 'B-parallel'", "nearly parallel", "primary datum 'A'"});
  // Tertiary whose normal lies in the plane of the other two (normal (1, 0, 1)/√2 in the
  // element frame): the three planes share a line, no origin.
  DatumCloud slanted{"C-slanted", {}, {}};
  for (int k = 0; k < 400; ++k) {
    const double u = 10 * rng.uniform(), v = 10 * rng.uniform();
    const Eigen::Vector3d p = Eigen::Vector3d(-u, -v, u) + Eigen::Vector3d(0, 0, -20);
    slanted.points.push_back(truth * p);
  }
  expect_input_error([&] { (void)fit_datum_frame_321(faces[0], faces[1], slanted); },
                     {"tertiary datum 'C-slanted'", "line where"});
  // Too few points.
  DatumCloud sparse{"A-sparse", {faces[0].points.begin(), faces[0].points.begin() + 12}, {}};
  expect_input_error([&] { (void)fit_datum_frame_321(sparse, faces[1], faces[2]); },
                     {"primary datum 'A-sparse'", "12 points", "min_points"});
  DatumFrameOptions bad;
  bad.min_angle_rad = 0;
  expect_input_error([&] { (void)fit_datum_frame_321(faces[0], faces[1], faces[2], bad); },
                     {"min_angle_rad"});
}

// ---------------------------------------------------------------------------------------------
// The chain

TEST(FrameChain, CovarianceIsTheFirstOrderPropagationOfEveryInput) {
  // The analytic product Jacobians against central differences over all 72 input parameters
  // (4 certified frames, 4 master and 4 production scans), repeatability off.
  constexpr double kStep = 1e-6;
  constexpr double kRelTol = 1e-5;
  Rng rng(test::seed_from_test_name());
  Cell c = simulate(rng.next_u64(), 0.0);
  std::vector<UncertainTransform*> inputs;
  for (auto& e : c.master.elements) inputs.push_back(&e.part_from_element);
  for (auto& s : c.master_scans) inputs.push_back(&s.lts_from_element);
  for (auto& s : c.production_scans) inputs.push_back(&s.lts_from_element);
  for (UncertainTransform* t : inputs) {
    Matrix6d a;
    for (int k = 0; k < 36; ++k) a(k) = rng.normal();
    t->covariance = 1e-6 * a * a.transpose();
  }
  const FrameChainResult base =
      chain_production_elements(c.master, c.master_scans, c.production_scans);
  for (int e = 0; e < kElements; ++e) {
    for (int which = 0; which < 2; ++which) {
      Matrix6d expected = Matrix6d::Zero();
      for (UncertainTransform* t : inputs) {
        Matrix6d jac;
        const UncertainTransform saved = *t;
        for (int k = 0; k < 6; ++k) {
          std::array<Vector6d, 2> side;
          for (int s = 0; s < 2; ++s) {
            t->value = perturbed(saved.value, (s == 0 ? kStep : -kStep) * Vector6d::Unit(k));
            const FrameChainResult r =
                chain_production_elements(c.master, c.master_scans, c.production_scans);
            const auto& out =
                which == 0 ? r.elements[e].part_from_element : r.elements[e].part_from_lts;
            const auto& ref =
                which == 0 ? base.elements[e].part_from_element : base.elements[e].part_from_lts;
            side[s] = pose_difference(out.value, ref.value);
          }
          jac.col(k) = (side[0] - side[1]) / (2 * kStep);
        }
        *t = saved;
        expected += jac * saved.covariance * jac.transpose();
      }
      const Matrix6d& got = which == 0 ? base.elements[e].part_from_element.covariance
                                       : base.elements[e].part_from_lts.covariance;
      EXPECT_LT((got - expected).norm(), kRelTol * expected.norm())
          << "element " << e << " " << which;
    }
  }
  // At position 0 the measurement terms cancel: the result is the certified C(0) exactly.
  EXPECT_LT(pose_difference(base.elements[0].part_from_element.value,
                            c.master.elements[0].part_from_element.value)
                .norm(),
            1e-12);
  EXPECT_LT((base.elements[0].part_from_element.covariance -
             c.master.elements[0].part_from_element.covariance)
                .norm(),
            1e-15);
}

TEST(FrameChain, Eq23RecoversProductionElementsDespiteRobotErrors) {
  const Cell c = simulate(test::seed_from_test_name());
  const FrameChainResult r =
      chain_production_elements(c.master, c.master_scans, c.production_scans, chain_options());
  ASSERT_EQ(r.elements.size(), std::size_t(kElements));
  EXPECT_EQ(r.summary.status, "ok");
  EXPECT_EQ(r.summary.part_frame_element, "E0");
  EXPECT_TRUE(r.summary.warnings.empty());
  const Json report = to_json(r);  // what goes into the JSON report: finite, complete
  EXPECT_EQ(report["elements"].size(), std::size_t(kElements));
  EXPECT_EQ(report["summary"]["part_frame_element"], "E0");
  EXPECT_NO_THROW((void)dump_json(report));
  EXPECT_NO_THROW((void)dump_json(to_json(chain_options())));
  double eq23_sq = 0, naive_sq = 0;
  for (int n = 1; n < kElements; ++n) {
    const ChainedElement& e = r.elements[n];
    EXPECT_EQ(e.element_id, "E" + std::to_string(n));
    const Vector6d err = pose_difference(e.part_from_element.value, c.part_from_element_prod[n]);
    for (int k = 0; k < 3; ++k) EXPECT_LT(std::abs(err(k)), kEq23RotTolRad) << n;
    for (int k = 3; k < 6; ++k) EXPECT_LT(std::abs(err(k)), kEq23TransTolMm) << n;
    // The deviation from the master (0.05 mm, 0.5 mrad) is seen: the recovered deviation has
    // the known one's direction.
    const Vector6d dev_true =
        pose_difference(c.part_from_element_prod[n], c.part_from_element_master[n]);
    const Vector6d dev_seen =
        pose_difference(e.part_from_element.value, c.master.elements[n].part_from_element.value);
    EXPECT_GT(dev_seen.head<3>().normalized().dot(dev_true.head<3>().normalized()), 0.9);
    EXPECT_GT(dev_seen.tail<3>().normalized().dot(dev_true.tail<3>().normalized()), 0.9);
    // part_from_lts maps the production cloud: its corner point lands where the truth maps it.
    const Eigen::Vector3d corner_in_lts = c.lts_from_element_prod_visit[n].translation();
    EXPECT_LT((e.part_from_lts.value * corner_in_lts - c.part_from_lts_prod[n] * corner_in_lts)
                  .cwiseAbs()
                  .maxCoeff(),
              kEq23TransTolMm);
    eq23_sq += err.tail<3>().squaredNorm();
    const Vector6d naive =
        pose_difference(naive_part_from_element(c, n), c.part_from_element_prod[n]);
    naive_sq += naive.tail<3>().squaredNorm();
    // The naive chain is off by about the robot's absolute error.
    EXPECT_GT(naive.tail<3>().norm(), 0.5);
    EXPECT_GT(naive.head<3>().norm(), 1e-3);
  }
  const double ratio = std::sqrt(naive_sq / eq23_sq);
  std::cout << "eq 23 RMS element position error " << 1e3 * std::sqrt(eq23_sq / 3)
            << " um, naive chain " << std::sqrt(naive_sq / 3) << " mm, ratio " << ratio << "\n";
  EXPECT_GT(ratio, kNaiveWorseFactor);
}

TEST(FrameChain, ReportedCovarianceIsHonestOver200Seeds) {
  // Normalised errors (error / reported σ, per component) of the datum frames, of eq 23's
  // production element frames and of part_from_lts over 200 simulated campaigns: their std must
  // be in [0.7, 1.4] and >= 99 % must be within 3σ (normal: 99.73 %).
  constexpr int kSeeds = 200;
  const std::uint64_t base_seed = test::seed_from_test_name();
  std::array<std::vector<double>, 3> z;  // datum frames, part_from_element, part_from_lts
  double eq23_sq = 0, naive_sq = 0, eq23_rot_sq = 0, naive_rot_sq = 0;
  auto add = [](std::vector<double>& out, const Vector6d& err, const Matrix6d& cov) {
    for (int k = 0; k < 6; ++k) out.push_back(err(k) / std::sqrt(cov(k, k)));
  };
  for (int s = 0; s < kSeeds; ++s) {
    const Cell c = simulate(base_seed + s);
    for (std::size_t k = 0; k < c.scanned_fit.size(); ++k)
      add(z[0], pose_difference(c.scanned_fit[k].value, c.scanned_truth[k]),
          c.scanned_fit[k].covariance);
    const FrameChainResult r =
        chain_production_elements(c.master, c.master_scans, c.production_scans, chain_options());
    for (int n = 1; n < kElements; ++n) {
      const ChainedElement& e = r.elements[n];
      const Vector6d err = pose_difference(e.part_from_element.value, c.part_from_element_prod[n]);
      add(z[1], err, e.part_from_element.covariance);
      add(z[2], pose_difference(e.part_from_lts.value, c.part_from_lts_prod[n]),
          e.part_from_lts.covariance);
      const Vector6d naive =
          pose_difference(naive_part_from_element(c, n), c.part_from_element_prod[n]);
      eq23_sq += err.tail<3>().squaredNorm();
      naive_sq += naive.tail<3>().squaredNorm();
      eq23_rot_sq += err.head<3>().squaredNorm();
      naive_rot_sq += naive.head<3>().squaredNorm();
    }
  }
  const char* names[3] = {"datum frames", "part_from_element", "part_from_lts"};
  for (int g = 0; g < 3; ++g) {
    double ss = 0;
    std::size_t within = 0;
    for (double v : z[g]) {
      ss += v * v;
      within += std::abs(v) <= 3.0;
    }
    const double std_z = std::sqrt(ss / static_cast<double>(z[g].size()));
    const double frac = static_cast<double>(within) / static_cast<double>(z[g].size());
    std::cout << names[g] << ": normalised error std " << std_z << ", within 3 sigma " << frac
              << " (" << z[g].size() << " values)\n";
    EXPECT_GT(std_z, 0.7) << names[g];
    EXPECT_LT(std_z, 1.4) << names[g];
    EXPECT_GE(frac, 0.99) << names[g];
  }
  const double ratio = std::sqrt(naive_sq / eq23_sq);
  const double rot_ratio = std::sqrt(naive_rot_sq / eq23_rot_sq);
  std::cout << "RMS element position error: eq 23 " << 1e3 * std::sqrt(eq23_sq / (3 * kSeeds))
            << " um, naive " << std::sqrt(naive_sq / (3 * kSeeds)) << " mm (ratio " << ratio
            << "); rotation: eq 23 " << 1e6 * std::sqrt(eq23_rot_sq / (3 * kSeeds))
            << " urad, naive " << 1e3 * std::sqrt(naive_rot_sq / (3 * kSeeds)) << " mrad (ratio "
            << rot_ratio << ")\n";
  EXPECT_GT(ratio, kNaiveWorseFactor);
}

// ---------------------------------------------------------------------------------------------
// Bad input

TEST(FrameChain, BadInputsGiveClearErrors) {
  const Cell c = simulate(test::seed_from_test_name());
  auto run = [&](const MasterPart& m, const std::vector<ElementScan>& ms,
                 const std::vector<ElementScan>& ps) {
    return [=] { (void)chain_production_elements(m, ms, ps); };
  };
  {  // Element ids that differ between master and production at one position.
    auto ps = c.production_scans;
    ps[2].element_id = "E3";
    expect_input_error(run(c.master, c.master_scans, ps),
                       {"robot position 2", "'E3'", "'E2'", "same element"});
  }
  {  // No position 0.
    auto ms = c.master_scans;
    ms.erase(ms.begin());
    expect_input_error(run(c.master, ms, c.production_scans), {"master", "robot position 0"});
    auto ps = c.production_scans;
    ps.erase(ps.begin());
    expect_input_error(run(c.master, c.master_scans, ps), {"production", "robot position 0"});
  }
  {  // A production position the master never visited.
    auto ps = c.production_scans;
    ps.push_back(ps[1]);
    ps.back().robot_position = 7;
    expect_input_error(run(c.master, c.master_scans, ps), {"robot position 7", "no scan"});
  }
  {  // An element not in the certificate; a repeated position.
    auto ms = c.master_scans;
    ms[1].element_id = "E9";
    expect_input_error(run(c.master, ms, c.production_scans), {"'E9'", "not in master part"});
    ms = c.master_scans;
    ms[3].robot_position = 1;
    expect_input_error(run(c.master, ms, c.production_scans), {"appears twice"});
  }
  {  // Non-orthonormal rotations (scan and certificate), an indefinite covariance.
    auto ps = c.production_scans;
    ps[1].lts_from_element.value.linear() *= 1.001;
    expect_input_error(run(c.master, c.master_scans, ps),
                       {"production scan at robot position 1", "not orthonormal"});
    MasterPart m = c.master;
    m.elements[2].part_from_element.value.linear()(0, 1) += 1e-4;
    expect_input_error(run(m, c.master_scans, c.production_scans), {"'E2'", "not orthonormal"});
    m = c.master;
    m.elements[1].part_from_element.covariance(0, 0) = -1e-6;
    expect_input_error(run(m, c.master_scans, c.production_scans), {"positive semi-definite"});
  }
  {  // A master position without a production scan is skipped, with a warning.
    auto ps = c.production_scans;
    ps.pop_back();
    const FrameChainResult r =
        chain_production_elements(c.master, c.master_scans, ps, chain_options());
    EXPECT_EQ(r.elements.size(), std::size_t(kElements - 1));
    ASSERT_EQ(r.summary.warnings.size(), 1u);
    EXPECT_NE(r.summary.warnings[0].find("robot position 3"), std::string::npos);
  }
  FrameChainOptions bad;
  bad.repeatability_translation_mm = -1;
  expect_input_error([&] { bad.validate(); }, {"repeatability_translation_mm"});
}

TEST(MasterPart, JsonRoundTripAndStrictReader) {
  const Cell c = simulate(test::seed_from_test_name());
  const Json doc = to_json(c.master);
  const MasterPart back = master_part_from_json(doc, "master.json");
  ASSERT_EQ(back.elements.size(), c.master.elements.size());
  for (std::size_t k = 0; k < back.elements.size(); ++k) {
    EXPECT_EQ(back.elements[k].element_id, c.master.elements[k].element_id);
    EXPECT_LT(pose_difference(back.elements[k].part_from_element.value,
                              c.master.elements[k].part_from_element.value)
                  .norm(),
              1e-14);
    EXPECT_EQ(back.elements[k].part_from_element.covariance,
              c.master.elements[k].part_from_element.covariance);
  }
  auto reads = [](Json d) { return [d] { (void)master_part_from_json(d, "master.json"); }; };
  {
    Json d = doc;
    d["elements"][1]["part_from_element"]["rotation"][0][0] = 2.0;
    expect_input_error(reads(d), {"master.json: elements[1].part_from_element", "not orthonormal"});
  }
  {
    Json d = doc;
    d["elements"][2]["id"] = "E0";
    expect_input_error(reads(d), {"elements[2].id", "'E0' appears twice"});
  }
  {
    Json d = doc;
    d["elements"][0]["colour"] = "red";
    expect_input_error(reads(d), {"'colour'"});
  }
  {
    Json d = doc;
    d["elements"][0]["part_from_element"].erase("covariance_rad_mm");
    expect_input_error(reads(d), {"covariance_rad_mm"});
  }
  {  // A rotation rounded to 7 digits is accepted and re-orthonormalised.
    Json d = doc;
    Json& rot = d["elements"][1]["part_from_element"]["rotation"];
    for (auto& row : rot)
      for (auto& v : row) v = std::round(v.get<double>() * 1e7) / 1e7;
    const MasterPart m = master_part_from_json(d, "master.json");
    const Eigen::Matrix3d r = m.elements[1].part_from_element.value.linear();
    EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 1e-14);
  }
}

}  // namespace
}  // namespace tracemet
