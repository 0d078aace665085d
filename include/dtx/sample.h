#pragma once
//! \file sample.h
//! Sample stage: the scene's meshes as one world-space triangle mesh (rest
//! pose), and each animation clip as a sequence of posed copies of it.

#include <map>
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

//! All selected instances concatenated, in world space, in each primitive's
//! own vertex order (not welded).
struct SceneMesh {
  TriMesh mesh;
  std::vector<Instance> instances;
};

struct MeshSelection {
  //! Node names or indices (as decimal strings) to include; empty = every
  //! node of the default scene that has a mesh.
  std::vector<std::string> nodes;
};

//! The rest pose: base positions (morph weights zero), skinned meshes at bind
//! pose (positions as stored), unskinned meshes under their nodes' static
//! world transforms. \throw UsageError if the selection names no such node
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
//! is treated as a root. `pinned`: nodes whose world matrix is given instead
//! (their descendants follow them), e.g. joints set to their bind pose.
std::vector<Eigen::Affine3d> world_transforms(const Asset& asset, const std::vector<NodeState>& state,
                                              const std::map<int, Eigen::Affine3d>& pinned = {});

//! Rest pose with the given morph weights per mesh index (missing meshes: 0).
Points pose_with_weights(const Asset& asset, const SceneMesh& scene,
                         const std::map<int, std::vector<double>>& weights);

}  // namespace dtx
