// The prepared side (include/dtx/side.h).

#include "dtx/side.h"

#include <algorithm>
#include <cctype>
#include <set>

#include "dtx/error.h"

namespace dtx {

std::vector<std::string> animated_mesh_nodes(const Asset& a) {
  std::set<int> moved;  // nodes whose transform or weights are animated
  std::set<int> weights_animated;
  for (const Animation& an : a.animations)
    for (const Channel& c : an.channels) {
      if (c.node < 0) continue;
      (c.path == AnimPath::Weights ? weights_animated : moved).insert(c.node);
    }
  auto ancestor_moved = [&](int n) {
    for (int i = n; i >= 0; i = a.nodes[i].parent)
      if (moved.count(i)) return true;
    return false;
  };
  std::vector<std::string> out;
  for (int n = 0; n < static_cast<int>(a.nodes.size()); ++n) {
    const Node& node = a.nodes[n];
    if (node.mesh < 0) continue;
    bool animated = weights_animated.count(n) > 0;
    if (node.skin >= 0 && node.skin < static_cast<int>(a.skins.size()))
      for (int j : a.skins[node.skin].joints) animated = animated || ancestor_moved(j);
    else
      animated = animated || ancestor_moved(n);
    if (animated) out.push_back(std::to_string(n));
  }
  return out;
}

Side load_side(const std::string& path, const std::vector<std::string>& nodes, bool animated_default,
               Diagnostics& diag, const ReadOptions& options) {
  Side s;
  s.path = path;
  s.asset = read_asset(path, diag, options);
  MeshSelection sel;
  sel.nodes = nodes;
  if (sel.nodes.empty() && animated_default) sel.nodes = animated_mesh_nodes(s.asset);
  s.scene = scene_mesh(s.asset, sel);
  if (s.scene.mesh.F.rows() == 0) throw InputError(path + ": the selected meshes have no triangles");
  s.welded = weld(s.scene.mesh);
  return s;
}

std::vector<std::string> scene_nodes(const Side& side) {
  std::vector<std::string> out;
  for (const Instance& in : side.scene.instances) {
    const std::string n = std::to_string(in.node);
    if (std::find(out.begin(), out.end(), n) == out.end()) out.push_back(n);
  }
  return out;
}

bool same_topology(const SceneMesh& a, const SceneMesh& b) {
  return a.mesh.V.rows() == b.mesh.V.rows() && a.mesh.F.rows() == b.mesh.F.rows() && a.mesh.F == b.mesh.F;
}

std::string describe_selection(const Side& side) {
  std::string nodes;
  int shown = 0;
  for (const std::string& n : scene_nodes(side)) {
    if (shown == 8) {
      nodes += ", ...";
      break;
    }
    const int i = std::stoi(n);
    const std::string& name = side.asset.nodes[i].name;
    nodes += (shown++ ? ", " : "") + n + (name.empty() ? std::string() : " '" + name + "'");
  }
  return std::to_string(side.scene.mesh.V.rows()) + " vertices, " + std::to_string(side.scene.mesh.F.rows()) +
         " triangles in node" + (side.scene.instances.size() > 1 ? "s " : " ") + nodes + " (" +
         std::to_string(side.welded.mesh.V.rows()) + " vertices welded)";
}

std::vector<int> select_animations(const Asset& asset, const std::vector<std::string>& wanted) {
  std::vector<int> out;
  if (wanted.empty()) {
    for (int i = 0; i < static_cast<int>(asset.animations.size()); ++i) out.push_back(i);
    return out;
  }
  for (const std::string& w : wanted) {
    int found = -1;
    for (int i = 0; i < static_cast<int>(asset.animations.size()); ++i)
      if (asset.animations[i].name == w) found = i;
    if (found < 0 && !w.empty() && std::all_of(w.begin(), w.end(), ::isdigit)) {
      const long idx = std::stol(w);
      if (idx < static_cast<long>(asset.animations.size())) found = static_cast<int>(idx);
    }
    if (found < 0) {
      std::string known;
      for (std::size_t i = 0; i < asset.animations.size(); ++i)
        known += (i ? ", " : "") + std::to_string(i) + " '" + asset.animations[i].name + "'";
      throw UsageError(asset.path + ": no animation '" + w + "' (has: " + (known.empty() ? "none" : known) + ")");
    }
    if (std::find(out.begin(), out.end(), found) == out.end()) out.push_back(found);
  }
  return out;
}

}  // namespace dtx
