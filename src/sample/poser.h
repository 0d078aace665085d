#pragma once
// Internal: per-instance data precomputed once (local positions, morph
// displacements, skin influences) so a pose costs one pass over the vertices.

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "dtx/asset.h"
#include "dtx/sample.h"

namespace dtx {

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
