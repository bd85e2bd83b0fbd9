// Triangle-mesh artefact (artefact.h "mesh"): ray casting with CGAL's AABB tree, kept in
// artefact_mesh.cpp (the CGAL include costs ~10 s per translation unit).
#pragma once

#include <memory>

#include "acquire/sim/artefact.h"
#include "geometry/triangle_mesh.h"

namespace tracemet::sim {

class MeshArtefact final : public Artefact {
 public:
  // `mesh` in mm. InputError for a mesh without non-degenerate triangles.
  // `source` describes where it came from (path, sha256) for truth.json.
  explicit MeshArtefact(TriangleMesh mesh, Json source = Json::object());
  ~MeshArtefact() override;
  MeshArtefact(const MeshArtefact&) = delete;
  MeshArtefact& operator=(const MeshArtefact&) = delete;

  // First hit along the ray (CGAL AABB_tree::first_intersection finds the triangle; the point
  // is recomputed in double from the ray/triangle-plane intersection). The normal is the
  // triangle's, flipped to face the ray (two-sided faces). surface_id is 0 for the whole mesh:
  // the renderer finds edges from the laser-plane distance instead.
  [[nodiscard]] std::optional<SurfaceHit> intersect(const Ray& ray_in_artefact) const override;
  [[nodiscard]] Aabb bounds() const override;
  [[nodiscard]] ScanExtent scan_extent() const override;  // bounding box along x, at mid z
  // {"source": ..., "vertices": N, "triangles": M, "bounds_mm": {"min": [...], "max": [...]}}
  [[nodiscard]] Json truth_json() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Loads params.path (scaled) into a MeshArtefact; IoError / InputError from read_mesh.
[[nodiscard]] std::unique_ptr<Artefact> load_mesh_artefact(const MeshParams& params);

}  // namespace tracemet::sim
