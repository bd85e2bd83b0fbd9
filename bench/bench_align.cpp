// ICP of 10⁵ scan points against a ~80k-triangle CAD mesh: tracemet's point-to-plane ICP on
// the exact surface (evaluate/align.h, narrow-band grid + CGAL AABB tree) against PCL's
// point-to-plane ICP (IterativeClosestPointWithNormals on the mesh vertices, pcl_icp.h), both
// on one thread from the same start, with the final pose error of both against the truth.
// See bench/README.md "bench_align".
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>

#include "bench_timing.h"
#include "core/random.h"
#include "evaluate/align.h"
#include "geometry/mesh_shapes.h"
#include "geometry/spatial_order.h"
#include "pcl_icp.h"

namespace tracemet::bench {
namespace {

using Eigen::Isometry3d;
using Eigen::Vector3d;

constexpr int kScanPoints = 100000;
constexpr double kNoiseMm = 0.005;

// A sphere of radius 40 mm whose radius is modulated by low-order harmonics (relief ±3 mm),
// so that no rotation maps it onto itself: icosphere subdivided 6 times, 81 920 triangles.
TriangleMesh cad_mesh() {
  TriangleMesh m = make_icosphere_mesh({0, 0, 0}, 1.0, 6);
  for (Vector3d& v : m.vertices) {
    const double th = std::acos(std::clamp(v.z(), -1.0, 1.0)), ph = std::atan2(v.y(), v.x());
    const double r = 40.0 + 3.0 * std::sin(2 * th) * std::cos(3 * ph) +
                     2.0 * std::cos(3 * th) + 1.5 * std::sin(th) * std::sin(ph + 0.4);
    v *= r;
  }
  return m;
}

struct Problem {
  TriangleMesh mesh;
  std::vector<Vector3d> scan;
  Isometry3d truth = Isometry3d::Identity();  // cad_from_scan
  Isometry3d start = Isometry3d::Identity();
};

const Problem& problem() {
  static const Problem p = [] {
    Problem q;
    q.mesh = cad_mesh();
    Rng rng(20261215);
    // Area-uniform samples of the surface with normal noise.
    std::vector<double> cum;
    double total = 0.0;
    for (const auto& f : q.mesh.faces) {
      total += 0.5 * (q.mesh.vertices[f[1]] - q.mesh.vertices[f[0]])
                         .cross(q.mesh.vertices[f[2]] - q.mesh.vertices[f[0]])
                         .norm();
      cum.push_back(total);
    }
    q.truth.linear() =
        Eigen::AngleAxisd(0.4, Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
    q.truth.translation() = Vector3d(12, -7, 30);
    const Isometry3d scan_from_cad = q.truth.inverse();
    for (int i = 0; i < kScanPoints; ++i) {
      const auto& f = q.mesh.faces[std::lower_bound(cum.begin(), cum.end(), rng.uniform() * total) -
                                   cum.begin()];
      double u = rng.uniform(), v = rng.uniform();
      if (u + v > 1.0) {
        u = 1.0 - u;
        v = 1.0 - v;
      }
      const Vector3d& a = q.mesh.vertices[f[0]];
      const Vector3d p = a + u * (q.mesh.vertices[f[1]] - a) + v * (q.mesh.vertices[f[2]] - a) +
                         kNoiseMm * Vector3d(rng.normal(), rng.normal(), rng.normal());
      q.scan.push_back(scan_from_cad * p);
    }
    // The start: the truth disturbed by 3° and 2 mm (what a coarse alignment leaves).
    Isometry3d d = Isometry3d::Identity();
    d.linear() = Eigen::AngleAxisd(3.0 * M_PI / 180.0, Vector3d(0.3, 1, -0.6).normalized())
                     .toRotationMatrix();
    d.translation() = Vector3d(1.2, -1.0, 1.2);
    q.start = d * q.truth;
    return q;
  }();
  return p;
}

struct PoseError {
  double rotation_rad, translation_mm;
};
PoseError pose_error(const Isometry3d& estimate, const Isometry3d& truth, const Vector3d& at) {
  const Eigen::Matrix<double, 6, 1> e = pose_difference_about(estimate, truth, at);
  return {e.head<3>().norm(), e.tail<3>().norm()};
}

// Vertex normals (area-weighted face normals) for PCL's target.
std::vector<std::array<double, 6>> vertices_with_normals(const TriangleMesh& m) {
  std::vector<Vector3d> n(m.vertices.size(), Vector3d::Zero());
  for (const auto& f : m.faces) {
    const Vector3d fn = (m.vertices[f[1]] - m.vertices[f[0]]).cross(m.vertices[f[2]] - m.vertices[f[0]]);
    for (int k : f) n[k] += fn;
  }
  std::vector<std::array<double, 6>> out;
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    const Vector3d u = n[i].normalized();
    out.push_back({m.vertices[i].x(), m.vertices[i].y(), m.vertices[i].z(), u.x(), u.y(), u.z()});
  }
  return out;
}

void BM_IcpAgainstPcl(benchmark::State& state) {
  pin_to_current_cpu();
  const Problem& p = problem();
  const Vector3d centroid_in_cad = [&] {
    Vector3d c = Vector3d::Zero();
    for (const Vector3d& s : p.scan) c += p.truth * s;
    return Vector3d(c / static_cast<double>(p.scan.size()));
  }();
  IcpOptions o;
  o.threads = 1;
  PclIcpSettings ps;
  ps.max_iterations = o.max_iterations;
  std::vector<std::array<double, 3>> source;
  for (const Vector3d& s : p.scan) source.push_back({s.x(), s.y(), s.z()});
  const std::vector<std::array<double, 6>> target = vertices_with_normals(p.mesh);
  std::array<double, 16> init;
  Eigen::Map<Eigen::Matrix4d>(init.data()) = p.start.matrix();

  double ours_setup = 0, ours_align = 0, pcl_setup = 0, pcl_align = 0;
  double ours_setup_first = -1.0;  // the first construction: fresh pages from the system
  int ours_iterations = 0, pcl_iterations = 0;
  PoseError ours_error{}, pcl_error{};
  double grid_fraction = 0.0, ring_fraction = 0.0, passes = 0.0;
  bool tree_built = false;
  int full_iterations = 0;
  for (auto _ : state) {
    const double t0 = thread_seconds();
    const MeshDistance cad(p.mesh);
    const double t1 = thread_seconds();
    const IcpResult r = align_icp(p.scan, cad, p.start, o);
    const double t2 = thread_seconds();
    ours_setup = t1 - t0;
    if (ours_setup_first < 0.0) ours_setup_first = ours_setup;
    ours_align = t2 - t1;
    ours_iterations = r.summary.iterations;
    ours_error = pose_error(r.cad_from_scan, p.truth, centroid_in_cad);
    const double queries = static_cast<double>(cad.grid_queries() + cad.ring_queries() +
                                               cad.tree_queries());
    grid_fraction = static_cast<double>(cad.grid_queries()) / queries;
    ring_fraction = static_cast<double>(cad.ring_queries()) / queries;
    tree_built = cad.tree_built();
    full_iterations = r.summary.full_iterations;
    // Work in passes over all points: the coarse levels' subsamples count by their size.
    passes = 0.0;
    for (const IcpIteration& h : r.summary.history)
      passes += static_cast<double>(h.points) / static_cast<double>(r.summary.points);
    if (!r.summary.converged) passes += 1.0;  // the final pass at the returned pose
    const PclIcpRun pcl = run_pcl_icp(target, source, init, ps);
    Isometry3d pcl_pose;
    pcl_pose.matrix() = Eigen::Map<const Eigen::Matrix4d>(pcl.cad_from_scan.data());
    pcl_setup = pcl.seconds_setup;
    pcl_align = pcl.seconds_align;
    pcl_iterations = pcl.iterations;
    pcl_error = pose_error(pcl_pose, p.truth, centroid_in_cad);
    benchmark::DoNotOptimize(r);
  }
  // Ours per iteration: the align time over the full-data-equivalent passes (coarse levels
  // count by their subsample's share of the points; the covariance reuses the last pass).
  state.counters["ours_s"] = ours_setup + ours_align;
  state.counters["ours_setup_s"] = ours_setup;
  state.counters["ours_setup_first_s"] = ours_setup_first;
  state.counters["ours_iter_ms"] = 1e3 * ours_align / passes;
  state.counters["ours_passes"] = passes;
  state.counters["ours_iters"] = ours_iterations;
  state.counters["ours_full_iters"] = full_iterations;
  state.counters["ours_rot_urad"] = 1e6 * ours_error.rotation_rad;
  state.counters["ours_trans_um"] = 1e3 * ours_error.translation_mm;
  state.counters["pcl_s"] = pcl_setup + pcl_align;
  state.counters["pcl_setup_s"] = pcl_setup;
  state.counters["pcl_iter_ms"] = 1e3 * pcl_align / std::max(1, pcl_iterations);
  state.counters["pcl_iters"] = pcl_iterations;
  state.counters["pcl_rot_urad"] = 1e6 * pcl_error.rotation_rad;
  state.counters["pcl_trans_um"] = 1e3 * pcl_error.translation_mm;
  state.counters["speedup"] = (pcl_setup + pcl_align) / (ours_setup + ours_align);
  state.counters["grid_hits"] = grid_fraction;
  state.counters["ring_hits"] = ring_fraction;
  state.counters["tree_built"] = tree_built ? 1.0 : 0.0;
}
// Closest-point queries of the scan points at the true pose (the state of the last ICP
// iterations), in Morton order as align_icp sends them: the grid with cell and band as multiples of the mean edge length (args, in
// tenths), and the AABB tree alone (args 0, 0). Counters: µs per query, setup seconds,
// candidates per cell.
void BM_ClosestPoint(benchmark::State& state) {
  pin_to_current_cpu();
  const Problem& p = problem();
  // In Morton order, as align_icp queries them.
  std::vector<Vector3d> q;
  for (std::size_t k : morton_order(p.scan)) q.push_back(p.truth * p.scan[k]);
  MeshDistanceOptions o;
  const bool tree_only = state.range(0) == 0;
  double mean_edge = 0.0;
  {
    MeshDistanceOptions probe;
    probe.use_grid = true;
    mean_edge = MeshDistance(p.mesh, probe).summary().mean_edge_mm;
  }
  o.use_grid = !tree_only;
  o.cell_mm = 0.1 * static_cast<double>(state.range(0)) * mean_edge;
  o.band_mm = 0.1 * static_cast<double>(state.range(1)) * mean_edge;
  const double t0 = thread_seconds();
  const MeshDistance cad(p.mesh, o);
  const double setup = thread_seconds() - t0;
  double query_s = 0.0;
  for (auto _ : state) {
    const double t1 = thread_seconds();
    double sum = 0.0;
    for (const Vector3d& x : q) sum += cad.closest(x).distance_mm;
    query_s = thread_seconds() - t1;
    benchmark::DoNotOptimize(sum);
  }
  state.counters["us_per_query"] = 1e6 * query_s / static_cast<double>(q.size());
  state.counters["setup_s"] = setup;
  const double cells = static_cast<double>(cad.summary().grid_cells.prod());
  state.counters["entries_per_cell"] =
      tree_only ? 0.0 : static_cast<double>(cad.summary().grid_entries) / cells;
  state.counters["grid_hits"] =
      static_cast<double>(cad.grid_queries()) /
      static_cast<double>(cad.grid_queries() + cad.ring_queries() + cad.tree_queries());
}
BENCHMARK(BM_ClosestPoint)
    ->Args({0, 0})
    ->Args({10, 20})
    ->Args({10, 5})
    ->Args({10, 3})
    ->Args({10, 2})
    ->Args({7, 3})
    ->Args({5, 5})
    ->Args({5, 2})
    ->Args({3, 2})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(2);

BENCHMARK(BM_IcpAgainstPcl)->Unit(benchmark::kSecond)->Iterations(3)->UseRealTime();

}  // namespace
}  // namespace tracemet::bench

BENCHMARK_MAIN();
