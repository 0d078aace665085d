#pragma once
// Internal helpers shared by the pipeline commands.

#include <chrono>
#include <string>
#include <vector>

#include "dtx/asset.h"
#include "dtx/diagnostics.h"
#include "dtx/prepare.h"
#include "dtx/read.h"
#include "dtx/sample.h"

namespace dtx::detail {

class Stopwatch {
 public:
  double lap() {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - t_).count();
    t_ = now;
    return s;
  }

 private:
  std::chrono::steady_clock::time_point t_ = std::chrono::steady_clock::now();
};

//! A source or target as the solver sees it.
struct Side {
  std::string path;
  Asset asset;
  SceneMesh scene;     //!< selected primitives, world space, rest pose
  WeldedMesh welded;   //!< solver mesh
};

//! Lower-case extension without the dot.
std::string extension(const std::string& path);
bool is_static_mesh(const std::string& path);

//! Nodes of meshes that some animation moves (skin joints, weights, or an
//! animated node on the path to the root). Empty when nothing is animated.
std::vector<std::string> animated_mesh_nodes(const Asset& asset);

//! Reads a file and builds its scene mesh and welded solver mesh.
Side load_side(const std::string& path, const std::vector<std::string>& nodes, bool animated_default,
               Diagnostics& diag, const ReadOptions& options = {});

//! The nodes (indices as decimal strings) of the side's scene instances.
std::vector<std::string> scene_nodes(const Side& side);

//! True when both scene meshes have the same triangles over the same number
//! of vertices (identity correspondence applies).
bool same_topology(const SceneMesh& a, const SceneMesh& b);

//! "N vertices, T triangles in nodes a, b (W vertices welded)": the counts
//! `dtx inspect` shows for the selected primitives, then the solver's.
std::string describe_selection(const Side& side);

//! Indices of the animations selected by name or index (all when empty).
//! \throw UsageError naming the unknown clip and listing the known ones
std::vector<int> select_animations(const Asset& asset, const std::vector<std::string>& wanted);

//! Writes an OBJ of positions and triangles (1-based), atomically.
void write_obj(const std::string& path, const Points& V, const Triangles& F);

}  // namespace dtx::detail
