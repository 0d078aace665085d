#include <algorithm>
#include <set>

#include "dtx/error.h"
#include "dtx/sample.h"
#include "poser.h"

namespace dtx {

namespace {

bool selected(const Asset& asset, int node, const MeshSelection& selection, std::vector<char>& used) {
  if (selection.nodes.empty()) return true;
  bool hit = false;
  for (std::size_t s = 0; s < selection.nodes.size(); ++s) {
    const std::string& want = selection.nodes[s];
    if (want == asset.nodes[node].name || want == std::to_string(node)) {
      used[s] = 1;
      hit = true;
    }
  }
  return hit;
}

}  // namespace

SceneMesh scene_mesh(const Asset& asset, const MeshSelection& selection) {
  const std::string where = asset.path.empty() ? std::string("scene_mesh") : asset.path;
  const int n = static_cast<int>(asset.nodes.size());
  std::vector<int> roots = asset.roots;
  if (roots.empty())
    for (int i = 0; i < n; ++i)
      if (asset.nodes[i].parent < 0) roots.push_back(i);

  // Depth-first, children in stored order: the order a glTF viewer draws in.
  std::vector<int> order;
  std::vector<char> visited(n, 0);
  std::vector<int> stack(roots.rbegin(), roots.rend());
  while (!stack.empty()) {
    const int i = stack.back();
    stack.pop_back();
    if (i < 0 || i >= n || visited[i]) continue;
    visited[i] = 1;
    order.push_back(i);
    const auto& ch = asset.nodes[i].children;
    for (auto it = ch.rbegin(); it != ch.rend(); ++it) stack.push_back(*it);
  }

  std::vector<char> used(selection.nodes.size(), 0);
  SceneMesh out;
  Eigen::Index nv = 0, nf = 0;
  for (int i : order) {
    const Node& node = asset.nodes[i];
    if (node.mesh < 0 || node.mesh >= static_cast<int>(asset.meshes.size())) continue;
    if (!selected(asset, i, selection, used)) continue;
    const Mesh& mesh = asset.meshes[node.mesh];
    for (std::size_t p = 0; p < mesh.primitives.size(); ++p) {
      const Primitive& prim = mesh.primitives[p];
      if (prim.triangles.rows() == 0) continue;  // points and lines carry no surface
      Instance inst;
      inst.node = i;
      inst.mesh = node.mesh;
      inst.primitive = static_cast<int>(p);
      inst.first_vertex = static_cast<int>(nv);
      inst.vertex_count = static_cast<int>(prim.position.rows());
      inst.first_triangle = static_cast<int>(nf);
      inst.triangle_count = static_cast<int>(prim.triangles.rows());
      inst.skinned = node.skin >= 0 && prim.joints.rows() == prim.position.rows() && prim.joints.cols() > 0;
      nv += inst.vertex_count;
      nf += inst.triangle_count;
      out.instances.push_back(inst);
    }
  }
  for (std::size_t s = 0; s < selection.nodes.size(); ++s)
    if (!used[s])
      throw UsageError(where + ": no node '" + selection.nodes[s] +
                       "' with a triangle mesh in the default scene (give a node name or index)");
  if (out.instances.empty()) throw InputError(where + ": the default scene holds no triangle mesh");

  out.mesh.V.resize(nv, 3);
  out.mesh.F.resize(nf, 3);
  for (const Instance& inst : out.instances) {
    const Primitive& prim = asset.meshes[inst.mesh].primitives[inst.primitive];
    for (Eigen::Index f = 0; f < prim.triangles.rows(); ++f)
      for (int k = 0; k < 3; ++k) {
        const int v = prim.triangles(f, k);
        if (v < 0 || v >= inst.vertex_count)
          throw InputError(where + ": mesh " + std::to_string(inst.mesh) + " primitive " +
                           std::to_string(inst.primitive) + ": index " + std::to_string(v) + " out of range (" +
                           std::to_string(inst.vertex_count) + " vertices)");
        out.mesh.F(inst.first_triangle + f, k) = inst.first_vertex + v;
      }
  }
  // World space at rest: every node at its static state, morph weights zero.
  // Skinned instances go through linear blend skinning like any frame, so the
  // rest pose and the animated frames share one frame (glTF ignores a skinned
  // node's own transform; its joints carry the placement).
  std::vector<NodeState> rest = rest_state(asset);
  for (NodeState& s : rest) std::fill(s.weights.begin(), s.weights.end(), 0.0);
  const Poser poser(asset, out);
  poser.pose(rest, out.mesh.V, &out.rest_transform);
  return out;
}

}  // namespace dtx
