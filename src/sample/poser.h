#pragma once
// Internal: per-instance data precomputed once (local positions, morph
// displacements, skin influences) so a pose costs one pass over the vertices.

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "dtx/asset.h"
#include "dtx/sample.h"

namespace dtx {

//! Animatable state of one node.
struct NodeState {
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
  std::vector<double> weights;  //!< morph weights of the node's mesh (node.weights, else mesh.weights, else 0)
};

//! Nodes' static state, as stored.
std::vector<NodeState> rest_state(const Asset& asset);

//! World matrix of every node from per-node state (matrix nodes keep their
//! matrix). Parents come first; a node on a parent cycle is treated as a root.
std::vector<Eigen::Affine3d> world_transforms(const Asset& asset, const std::vector<NodeState>& state);

class Poser {
 public:
  //! \throw UsageError if scene does not fit asset, InputError on bad skins
  Poser(const Asset& asset, const SceneMesh& scene);

  //! Posed world-space positions of the whole scene mesh: morph targets, then
  //! linear blend skinning with world joint matrices (skinned instances) or
  //! the node's world matrix (the others). With transforms, also each
  //! vertex's affine map from stored to world space (see SceneMesh::rest_transform).
  void pose(const std::vector<NodeState>& state, Points& out,
            std::vector<Eigen::Matrix<double, 3, 4>>* transforms = nullptr) const;

 private:
  struct InstanceData {
    Instance instance;
    Eigen::Matrix3Xd base;                  // 3 x n, mesh space
    std::vector<Eigen::Matrix3Xd> targets;  // morph POSITION displacements (empty matrix: none)
    int skin = -1;
    std::vector<int> offset;                // n+1 offsets into joint/weight
    std::vector<int> joint;                 // index into skin.joints
    std::vector<double> weight;             // normalized per vertex
  };
  void morph(const InstanceData& d, const std::vector<double>& w, Eigen::Matrix3Xd& p) const;

  const Asset& asset_;
  Eigen::Index vertices_ = 0;
  std::vector<InstanceData> data_;
};

}  // namespace dtx
