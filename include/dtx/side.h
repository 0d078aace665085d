#pragma once
//! \file side.h
//! The prepared side: a source or target file read, its meshes selected and
//! placed at rest in world space, and welded into the solver mesh, the way
//! `dtx retarget` prepares each side before the correspondence and the
//! transfer; and the selection of animation clips by name or index.
//!
//! \code
//! dtx::Diagnostics diag;
//! const dtx::Side src = dtx::load_side("horse.glb", {}, /*animated_default=*/true, diag);
//! const std::vector<int> clips = dtx::select_animations(src.asset, {"Walk"});
//! dtx::SampleOptions so;
//! std::vector<dtx::Clip> frames = dtx::sample_animations(src.asset, src.scene, clips, so, diag);
//! \endcode

#include <string>
#include <vector>

#include "dtx/asset.h"
#include "dtx/diagnostics.h"
#include "dtx/prepare.h"
#include "dtx/read.h"
#include "dtx/sample.h"

namespace dtx {

//! A source or target as the solver sees it.
struct Side {
  std::string path;
  Asset asset;        //!< the file, decoded
  SceneMesh scene;    //!< selected primitives, world space, rest pose
  WeldedMesh welded;  //!< solver mesh: scene.mesh with seams welded
};

//! Reads a file, selects its mesh nodes and builds the scene mesh and the
//! welded solver mesh. `nodes`: node names or indices (as `--source-node`);
//! empty = every mesh node, or with animated_default the nodes some
//! animation moves (animated_mesh_nodes; every mesh node when none moves).
//! \throw InputError (unreadable file, no triangles selected), UsageError
//!        (unknown node), ResourceError (above options.max_memory)
Side load_side(const std::string& path, const std::vector<std::string>& nodes, bool animated_default,
               Diagnostics& diag, const ReadOptions& options = {});

//! Nodes (indices as decimal strings) of meshes that some animation moves:
//! skin joints, weights, or an animated node on the path to the root.
//! Empty when nothing is animated.
std::vector<std::string> animated_mesh_nodes(const Asset& asset);

//! Indices of the animations selected by name or index, in the order given,
//! without repeats (all, in file order, when `wanted` is empty).
//! \throw UsageError naming the unknown clip and listing the known ones
std::vector<int> select_animations(const Asset& asset, const std::vector<std::string>& wanted);

//! The nodes (indices as decimal strings) of the side's scene instances.
std::vector<std::string> scene_nodes(const Side& side);

//! True when both scene meshes have the same triangles over the same number
//! of vertices (the identity correspondence applies).
bool same_topology(const SceneMesh& a, const SceneMesh& b);

//! "N vertices, T triangles in nodes a, b (W vertices welded)": the counts
//! `dtx inspect` shows for the selected primitives, then the solver's.
std::string describe_selection(const Side& side);

}  // namespace dtx
