// How far a blend of transferred morph targets (--mode targets) is from
// transferring each blended frame (--mode frames). Deformation transfer is
// linear in the source gradients but the fourth vertex (eq. 1) is not linear
// in the positions, so the two differ slightly across different meshes.
//
// Source: AnimatedMorphCube (2 targets, 127 keys). Target: the welded cube
// Loop-subdivided twice and pushed halfway to a sphere (different topology
// and shape), markers at the cube's corners.
// Run: build/bench/bench_blend
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Subdivider/Uniform/LoopT.hh>

#include <cstdio>

#include "dtx/correspond.h"
#include "dtx/prepare.h"
#include "dtx/read.h"
#include "dtx/sample.h"
#include "dtx/transfer.h"
#include "shared_data.h"

using OMesh = OpenMesh::TriMesh_ArrayKernelT<>;

int main() {
  if (!dtx_bench::have_shared_data("bench_blend", {"gltf/AnimatedMorphCube/AnimatedMorphCube.gltf"})) return 0;
  dtx::Diagnostics diag;
  const std::string file = dtx_bench::shared_data("gltf/AnimatedMorphCube/AnimatedMorphCube.gltf");
  const dtx::Asset asset = dtx::read_asset(file, diag);
  const dtx::SceneMesh scene = dtx::scene_mesh(asset);
  const dtx::WeldedMesh src = dtx::weld(scene.mesh);

  // target: subdivided, spherified copy
  OMesh om;
  std::vector<OMesh::VertexHandle> vh;
  for (Eigen::Index v = 0; v < src.mesh.V.rows(); ++v)
    vh.push_back(om.add_vertex(OMesh::Point(src.mesh.V(v, 0), src.mesh.V(v, 1), src.mesh.V(v, 2))));
  for (Eigen::Index f = 0; f < src.mesh.F.rows(); ++f)
    om.add_face(vh[src.mesh.F(f, 0)], vh[src.mesh.F(f, 1)], vh[src.mesh.F(f, 2)]);
  OpenMesh::Subdivider::Uniform::LoopT<OMesh> loop;
  loop.attach(om);
  loop(2);
  loop.detach();
  const Eigen::RowVector3d centre = src.mesh.V.colwise().mean();
  const double radius = (src.mesh.V.rowwise() - centre).rowwise().norm().mean();
  dtx::TriMesh tgt;
  tgt.V.resize(om.n_vertices(), 3);
  for (auto v : om.vertices()) {
    const auto p = om.point(v);
    Eigen::RowVector3d q(p[0], p[1], p[2]);
    const Eigen::RowVector3d d = q - centre;
    tgt.V.row(v.idx()) = centre + 0.5 * d + 0.5 * radius * d.normalized();
  }
  tgt.F.resize(om.n_faces(), 3);
  for (auto f : om.faces()) {
    int k = 0;
    for (auto v : om.fv_range(f)) tgt.F(f.idx(), k++) = v.idx();
  }

  // markers: each source corner to the target vertex that came from it
  std::vector<dtx::Marker> markers;
  for (int v = 0; v < src.mesh.V.rows(); ++v) markers.push_back({v, v});
  const dtx::CorrespondResult corr = dtx::correspond(src.mesh, tgt, markers, {}, &diag);
  const dtx::DeformationTransfer dt(src.mesh, tgt, corr.pairs, {}, &diag);

  const int mesh = scene.instances[0].mesh;
  const std::size_t n = asset.meshes[mesh].primitives[0].targets.size();
  const dtx::Points rest = dt.solve(src.mesh.V);
  std::vector<dtx::Points> targets;
  for (std::size_t k = 0; k < n; ++k) {
    std::vector<double> w(n, 0.0);
    w[k] = 1;
    targets.push_back(dt.solve(dtx::weld_positions(src, dtx::pose_with_weights(asset, scene, {{mesh, w}}))));
  }
  // every key of the clip: frame-by-frame transfer vs blend of transferred targets
  const dtx::Clip clip = dtx::sample_animations(asset, scene, {0}, {}, diag).front();
  const auto& ch = asset.animations[0].channels[0];
  const double diagonal = dtx::bbox_diagonal(tgt.V);
  double worst = 0, sum = 0;
  for (std::size_t f = 0; f < clip.frames.size(); ++f) {
    const dtx::Points direct = dt.solve(dtx::weld_positions(src, clip.frames[f]));
    dtx::Points blend = rest;
    for (std::size_t k = 0; k < n; ++k) blend += ch.output(static_cast<Eigen::Index>(f), k) * (targets[k] - rest);
    const double e = (direct - blend).rowwise().norm().maxCoeff() / diagonal;
    worst = std::max(worst, e);
    sum += e;
  }
  std::printf("AnimatedMorphCube -> subdivided rounded cube (%ld vertices, %ld pairs), %zu keys\n",
              static_cast<long>(tgt.V.rows()), static_cast<long>(corr.pairs.size()), clip.frames.size());
  std::printf("targets-mode blend vs frame-by-frame transfer: worst vertex %.3g, mean over keys %.3g "
              "(fraction of the target's bbox diagonal)\n", worst, sum / clip.frames.size());
}
