#include "poser.h"

#include <cmath>

#include "dtx/error.h"

namespace dtx {

std::vector<NodeState> rest_state(const Asset& asset) {
  std::vector<NodeState> s(asset.nodes.size());
  for (std::size_t i = 0; i < asset.nodes.size(); ++i) {
    const Node& n = asset.nodes[i];
    s[i].translation = n.translation;
    // A zero quaternion (invalid, but seen in the wild) would collapse the node: treat as identity.
    s[i].rotation = n.rotation.norm() > 1e-12 ? n.rotation.normalized() : Eigen::Quaterniond::Identity();
    s[i].scale = n.scale;
    std::size_t targets = 0;
    if (n.mesh >= 0 && n.mesh < static_cast<int>(asset.meshes.size()))
      for (const Primitive& p : asset.meshes[n.mesh].primitives) targets = std::max(targets, p.targets.size());
    if (!n.weights.empty())
      s[i].weights = n.weights;
    else if (n.mesh >= 0 && n.mesh < static_cast<int>(asset.meshes.size()) && !asset.meshes[n.mesh].weights.empty())
      s[i].weights = asset.meshes[n.mesh].weights;
    s[i].weights.resize(std::max(targets, s[i].weights.size()), 0.0);
  }
  return s;
}

std::vector<Eigen::Affine3d> world_transforms(const Asset& asset, const std::vector<NodeState>& state) {
  const int n = static_cast<int>(asset.nodes.size());
  std::vector<Eigen::Affine3d> world(n);
  std::vector<char> done(n, 0);
  std::vector<int> chain;
  for (int i = 0; i < n; ++i) {
    // Walk up to the first finished ancestor (or a root), then down again.
    chain.clear();
    for (int j = i; j >= 0 && j < n && !done[j] && static_cast<int>(chain.size()) <= n; j = asset.nodes[j].parent)
      chain.push_back(j);
    for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
      const int j = *it;
      if (done[j]) continue;  // only on a parent cycle
      const Node& node = asset.nodes[j];
      Eigen::Affine3d local;
      if (node.matrix) {
        local.matrix() = *node.matrix;
      } else {
        const NodeState& s = state[j];
        local = Eigen::Translation3d(s.translation) * s.rotation * Eigen::Scaling(s.scale);
      }
      const int p = node.parent;
      world[j] = (p >= 0 && p < n && done[p]) ? world[p] * local : local;
      done[j] = 1;
    }
  }
  return world;
}

Poser::Poser(const Asset& asset, const SceneMesh& scene) : asset_(asset), vertices_(scene.mesh.V.rows()) {
  const std::string where = asset.path.empty() ? std::string("sample") : asset.path;
  for (const Instance& inst : scene.instances) {
    if (inst.node < 0 || inst.node >= static_cast<int>(asset.nodes.size()) || inst.mesh < 0 ||
        inst.mesh >= static_cast<int>(asset.meshes.size()) || inst.primitive < 0 ||
        inst.primitive >= static_cast<int>(asset.meshes[inst.mesh].primitives.size()))
      throw UsageError(where + ": scene mesh instance (node " + std::to_string(inst.node) + ", mesh " +
                       std::to_string(inst.mesh) + ") does not belong to this asset");
    const Primitive& prim = asset.meshes[inst.mesh].primitives[inst.primitive];
    if (prim.position.rows() != inst.vertex_count || inst.first_vertex < 0 ||
        inst.first_vertex + inst.vertex_count > vertices_)
      throw UsageError(where + ": scene mesh instance of node " + std::to_string(inst.node) +
                       " does not match its primitive's vertices");
    InstanceData d;
    d.instance = inst;
    d.base = prim.position.transpose();
    for (const MorphTarget& t : prim.targets) {
      if (t.position.rows() == prim.position.rows())
        d.targets.push_back(t.position.transpose());
      else
        d.targets.emplace_back();
    }
    if (inst.skinned) {
      const int skin_index = asset.nodes[inst.node].skin;
      if (skin_index < 0 || skin_index >= static_cast<int>(asset.skins.size()))
        throw InputError(where + ": node " + std::to_string(inst.node) + " uses skin " +
                         std::to_string(skin_index) + ", which does not exist");
      const Skin& skin = asset.skins[skin_index];
      if (skin.joints.empty()) throw InputError(where + ": skin " + std::to_string(skin_index) + " has no joints");
      for (int j : skin.joints)
        if (j < 0 || j >= static_cast<int>(asset.nodes.size()))
          throw InputError(where + ": skin " + std::to_string(skin_index) + " joint " + std::to_string(j) +
                           " is not a node");
      if (!skin.inverse_bind_matrices.empty() && skin.inverse_bind_matrices.size() != skin.joints.size())
        throw InputError(where + ": skin " + std::to_string(skin_index) + " has " +
                         std::to_string(skin.inverse_bind_matrices.size()) + " inverse bind matrices for " +
                         std::to_string(skin.joints.size()) + " joints");
      if (prim.joints.rows() != prim.position.rows() || prim.weights.rows() != prim.position.rows() ||
          prim.joints.cols() != prim.weights.cols())
        throw InputError(where + ": mesh " + std::to_string(inst.mesh) + " primitive " +
                         std::to_string(inst.primitive) + ": JOINTS/WEIGHTS do not match POSITION");
      d.skin = skin_index;
      const Eigen::Index n = prim.position.rows();
      d.offset.reserve(n + 1);
      d.offset.push_back(0);
      for (Eigen::Index v = 0; v < n; ++v) {
        double sum = 0;
        const std::size_t first = d.joint.size();
        for (Eigen::Index k = 0; k < prim.weights.cols(); ++k) {
          const double w = prim.weights(v, k);
          if (w == 0) continue;
          const int j = prim.joints(v, k);
          if (j < 0 || j >= static_cast<int>(skin.joints.size()))
            throw InputError(where + ": mesh " + std::to_string(inst.mesh) + " primitive " +
                             std::to_string(inst.primitive) + " vertex " + std::to_string(v) + ": joint " +
                             std::to_string(j) + " outside skin " + std::to_string(skin_index) + " (" +
                             std::to_string(skin.joints.size()) + " joints)");
          d.joint.push_back(j);
          d.weight.push_back(w);
          sum += w;
        }
        if (d.joint.size() == first || !(sum > 0) || !std::isfinite(sum)) {
          // No usable weight: bind the vertex to its first listed joint, as three.js does.
          d.joint.resize(first);
          d.weight.resize(first);
          const int j = prim.joints.cols() > 0 ? prim.joints(v, 0) : 0;
          d.joint.push_back(j >= 0 && j < static_cast<int>(skin.joints.size()) ? j : 0);
          d.weight.push_back(1.0);
        } else {
          for (std::size_t k = first; k < d.weight.size(); ++k) d.weight[k] /= sum;  // weights sum to 1
        }
        d.offset.push_back(static_cast<int>(d.joint.size()));
      }
    }
    data_.push_back(std::move(d));
  }
}

void Poser::morph(const InstanceData& d, const std::vector<double>& w, Eigen::Matrix3Xd& p) const {
  p = d.base;
  const std::size_t n = std::min(w.size(), d.targets.size());
  for (std::size_t t = 0; t < n; ++t)
    if (w[t] != 0 && d.targets[t].size() > 0) p.noalias() += w[t] * d.targets[t];
}

void Poser::pose(const std::vector<NodeState>& state, Points& out,
                 std::vector<Eigen::Matrix<double, 3, 4>>* transforms) const {
  out.resize(vertices_, 3);
  if (transforms) transforms->resize(static_cast<std::size_t>(vertices_));
  const std::vector<Eigen::Affine3d> world = world_transforms(asset_, state);
  Eigen::Matrix3Xd p;
  std::vector<Eigen::Matrix<double, 3, 4>> joint_matrix;
  for (const InstanceData& d : data_) {
    morph(d, state[d.instance.node].weights, p);
    const Eigen::Index first = d.instance.first_vertex;
    if (d.skin < 0) {
      const Eigen::Affine3d& m = world[d.instance.node];
      for (Eigen::Index v = 0; v < p.cols(); ++v) out.row(first + v) = (m * p.col(v)).transpose();
      if (transforms)
        for (Eigen::Index v = 0; v < p.cols(); ++v)
          (*transforms)[static_cast<std::size_t>(first + v)] = m.matrix().topRows<3>();
      continue;
    }
    // Joint matrices (glTF 2.0 skinning): world(joint) * inverseBindMatrix. The
    // skinned node's own transform is not applied.
    const Skin& skin = asset_.skins[d.skin];
    joint_matrix.resize(skin.joints.size());
    for (std::size_t j = 0; j < skin.joints.size(); ++j)
      if (skin.inverse_bind_matrices.empty())  // glTF: identity when absent
        joint_matrix[j] = world[skin.joints[j]].matrix().topRows<3>();
      else
        joint_matrix[j] = (world[skin.joints[j]].matrix() * skin.inverse_bind_matrices[j]).topRows<3>();
    for (Eigen::Index v = 0; v < p.cols(); ++v) {
      Eigen::Matrix<double, 3, 4> m = Eigen::Matrix<double, 3, 4>::Zero();
      for (int k = d.offset[v]; k < d.offset[v + 1]; ++k) m += d.weight[k] * joint_matrix[d.joint[k]];
      out.row(first + v) = (m.leftCols<3>() * p.col(v) + m.col(3)).transpose();
      if (transforms) (*transforms)[static_cast<std::size_t>(first + v)] = m;
    }
  }
}

}  // namespace dtx
