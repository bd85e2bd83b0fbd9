// The only translation unit that includes PCL (see pcl_icp.h).
#include "pcl_icp.h"

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>

#include "bench_timing.h"

namespace tracemet::bench {
namespace {

// Exposes the iteration count, which PCL keeps protected.
class CountingIcp
    : public pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal, double> {
 public:
  int iterations() const { return nr_iterations_; }
};

}  // namespace

PclIcpRun run_pcl_icp(const std::vector<std::array<double, 6>>& target,
                      const std::vector<std::array<double, 3>>& source,
                      const std::array<double, 16>& init, const PclIcpSettings& settings) {
  // PCL stores floats: subtract the target centroid so that coordinates of ~1e2 mm keep
  // float's 1e-5 mm resolution (PITFALLS.md: subtract the centroid before registering).
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& t : target) c += Eigen::Vector3d(t[0], t[1], t[2]);
  c /= static_cast<double>(target.size());
  pcl::PointCloud<pcl::PointNormal>::Ptr tgt(new pcl::PointCloud<pcl::PointNormal>);
  pcl::PointCloud<pcl::PointNormal>::Ptr src(new pcl::PointCloud<pcl::PointNormal>);
  for (const auto& t : target) {
    pcl::PointNormal p;
    p.x = static_cast<float>(t[0] - c.x());
    p.y = static_cast<float>(t[1] - c.y());
    p.z = static_cast<float>(t[2] - c.z());
    p.normal_x = static_cast<float>(t[3]);
    p.normal_y = static_cast<float>(t[4]);
    p.normal_z = static_cast<float>(t[5]);
    tgt->push_back(p);
  }
  // The source in the same shifted frame: p' = init·p − c, i.e. the initial pose is applied here
  // and PCL starts from the identity.
  Eigen::Matrix4d T0 = Eigen::Map<const Eigen::Matrix4d>(init.data());
  for (const auto& s : source) {
    const Eigen::Vector4d q = T0 * Eigen::Vector4d(s[0], s[1], s[2], 1.0);
    pcl::PointNormal p;
    p.x = static_cast<float>(q.x() - c.x());
    p.y = static_cast<float>(q.y() - c.y());
    p.z = static_cast<float>(q.z() - c.z());
    p.normal_x = p.normal_y = p.normal_z = 0.0f;  // unused by the point-to-plane objective
    src->push_back(p);
  }
  PclIcpRun run;
  CountingIcp icp;
  icp.setMaximumIterations(settings.max_iterations);
  icp.setTransformationEpsilon(settings.transformation_epsilon);
  icp.setEuclideanFitnessEpsilon(0.0);  // converge on the transformation only
  icp.setMaxCorrespondenceDistance(settings.max_correspondence_mm);
  const double t0 = thread_seconds();
  icp.setInputTarget(tgt);
  icp.setInputSource(src);
  pcl::PointCloud<pcl::PointNormal> aligned;
  // The k-d tree of the target is built lazily in align(); time it apart with a 0-iteration run
  // is not possible, so the setup time is that of building the tree directly.
  pcl::search::KdTree<pcl::PointNormal> tree;
  tree.setInputCloud(tgt);
  const double t1 = thread_seconds();
  icp.align(aligned);
  const double t2 = thread_seconds();
  run.seconds_setup = t1 - t0;
  run.seconds_align = t2 - t1;
  run.iterations = icp.iterations();
  run.converged = icp.hasConverged();
  // Back to the unshifted frame: cad_from_scan = S⁻¹ · F · S · T0 with S the shift by −c.
  const Eigen::Matrix4d F = icp.getFinalTransformation();
  Eigen::Matrix4d S = Eigen::Matrix4d::Identity();
  S.block<3, 1>(0, 3) = -c;
  Eigen::Matrix4d S_inv = Eigen::Matrix4d::Identity();
  S_inv.block<3, 1>(0, 3) = c;
  const Eigen::Matrix4d T = S_inv * F * S * T0;
  Eigen::Map<Eigen::Matrix4d>(run.cad_from_scan.data()) = T;
  return run;
}

}  // namespace tracemet::bench
