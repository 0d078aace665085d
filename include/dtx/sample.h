#pragma once
//! \file sample.h
//! Sample stage: the scene's meshes as one world-space triangle mesh (rest
//! pose), and each animation clip as a sequence of posed copies of it.

#include <map>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "dtx/asset.h"
#include "dtx/diagnostics.h"
#include "dtx/mesh.h"

namespace dtx {

//! One primitive placed in the scene by one node; its vertices and triangles
//! occupy a contiguous range of the SceneMesh.
struct Instance {
  int node = -1;
  int mesh = -1;
  int primitive = -1;
  int first_vertex = 0;
  int vertex_count = 0;
  int first_triangle = 0;
  int triangle_count = 0;
  bool skinned = false;
};

//! All selected instances concatenated, in world space (the scene's frame, what
//! a glTF viewer shows), in each primitive's own vertex order (not welded).
struct SceneMesh {
  //! The rest pose in world space: morph weights zero; unskinned instances
  //! under their nodes' static world matrices; skinned instances by linear
  //! blend skinning with every node at its static (rest) state, which is what
  //! a viewer shows when no animation plays (not the bind pose).
  TriMesh mesh;
  std::vector<Instance> instances;
  //! Per vertex (mesh.V.rows() entries): the affine map from the primitive's
  //! stored POSITION space to world space at rest, so that
  //! mesh.V.row(v) = rest_transform[v] * (stored position, 1). Unskinned: the
  //! node's world matrix; skinned: the weight-blended joint matrices
  //! (world(joint) * inverseBindMatrix) at rest. A displacement d in world
  //! space is L^-1 d in stored space, L the left 3x3 block.
  std::vector<Eigen::Matrix<double, 3, 4>> rest_transform;
};

struct MeshSelection {
  //! Node names or indices (as decimal strings) to include; empty = every
  //! node of the default scene that has a mesh.
  std::vector<std::string> nodes;
};

//! The rest pose in world space (see SceneMesh): base positions (morph weights
//! zero), skinned meshes skinned with the nodes' static state, unskinned
//! meshes under their nodes' static world transforms.
//! \throw UsageError if the selection names no such node; InputError on bad skins
SceneMesh scene_mesh(const Asset& asset, const MeshSelection& selection = {});

struct SampleOptions {
  double fps = 0;  //!< 0: sample at the clip's keyframe times; else uniform steps from start to end
};

struct Clip {
  std::string name;
  int animation = -1;          //!< index into Asset::animations
  std::vector<double> times;   //!< seconds
  std::vector<Points> frames;  //!< one posed SceneMesh::mesh.V per time
};

//! One animation posed a block of frames at a time, so a long clip need not be
//! held whole (the retarget pipeline streams frames through it); what
//! sample_animations does for each clip. Keeps references to asset and scene.
class ClipSampler {
 public:
  //! Warns (diag) about the channels it cannot use, as sample_animations does.
  //! \throw UsageError on a bad animation index or fps, InputError on bad skins
  ClipSampler(const Asset& asset, const SceneMesh& scene, int animation, const SampleOptions& options,
              Diagnostics& diag);
  ~ClipSampler();
  ClipSampler(ClipSampler&&) noexcept;
  const std::string& name() const { return name_; }
  int animation() const { return animation_; }
  //! The key times (sample_times).
  const std::vector<double>& times() const { return times_; }
  //! Frames [first, first + out.size()) posed into out (each resized to #V by 3).
  void sample(std::size_t first, std::vector<Points>& out) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string name_;
  int animation_ = -1;
  std::vector<double> times_;
};

//! Samples the given animations (indices into asset.animations) as posed
//! world-space meshes: morph weights, skins (linear blend skinning), node TRS.
std::vector<Clip> sample_animations(const Asset& asset, const SceneMesh& scene,
                                    const std::vector<int>& animations, const SampleOptions& options,
                                    Diagnostics& diag);

//! Animatable state of one node.
struct NodeState {
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
  std::vector<double> weights;  //!< morph weights of the node's mesh (node.weights, else mesh.weights, else 0)
};

//! Nodes' static state, as stored (a zero rotation quaternion reads as identity).
std::vector<NodeState> rest_state(const Asset& asset);

//! World matrix of every node from per-node state (matrix nodes keep their
//! matrix): the one node-transform function of dtx (sampling, the rest pose
//! and the writer all use it). Parents come first; a node on a parent cycle
//! is treated as a root.
std::vector<Eigen::Affine3d> world_transforms(const Asset& asset, const std::vector<NodeState>& state);


//! The key times sample_animations uses for one animation: its keyframe times
//! (fps 0) or uniform steps from the clip's start, always ending on the clip's
//! end exactly; keys that single precision (glTF's float32 key times) cannot
//! tell apart are merged, so the result is strictly increasing as float32 too.
//! Cheap (no posing): callers check times before the work starts.
//! \throw UsageError on a bad fps or animation index
std::vector<double> sample_times(const Asset& asset, int animation, const SampleOptions& options);

//! Rest pose (world space, as SceneMesh::mesh.V) with the given morph weights
//! per mesh index (missing meshes: 0).
Points pose_with_weights(const Asset& asset, const SceneMesh& scene,
                         const std::map<int, std::vector<double>>& weights);

}  // namespace dtx
