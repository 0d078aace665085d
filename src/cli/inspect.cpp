#include "inspect.h"

#include <sstream>

namespace dtx::cli {

nlohmann::json inspect_json(const Asset& a) {
  using nlohmann::json;
  json meshes = json::array();
  for (const Mesh& m : a.meshes) {
    json prims = json::array();
    for (const Primitive& p : m.primitives) {
      prims.push_back({{"vertices", p.position.rows()},
                       {"triangles", p.triangles.rows()},
                       {"targets", p.targets.size()},
                       {"attributes", p.attributes},
                       {"material", p.material},
                       {"mode", p.mode},
                       {"draco", p.draco},
                       {"skinned", p.joints.size() > 0}});
    }
    json jm = {{"name", m.name}, {"primitives", prims}};
    if (!m.target_names.empty()) jm["targetNames"] = m.target_names;
    if (!m.weights.empty()) jm["weights"] = m.weights;
    meshes.push_back(jm);
  }
  json skins = json::array();
  for (const Skin& s : a.skins) skins.push_back({{"name", s.name}, {"joints", s.joints.size()}});
  json anims = json::array();
  for (const Animation& an : a.animations)
    anims.push_back({{"name", an.name},
                     {"duration", an.end() - an.start()},
                     {"start", an.start()},
                     {"end", an.end()},
                     {"channels", an.channels.size()}});
  json nodes = json::array();
  for (const Node& n : a.nodes) {
    json jn = {{"name", n.name}};
    if (n.mesh >= 0) jn["mesh"] = n.mesh;
    if (n.skin >= 0) jn["skin"] = n.skin;
    nodes.push_back(jn);
  }
  json out = {{"file", a.path},   {"format", a.format}, {"meshes", meshes},
              {"skins", skins},   {"animations", anims}, {"nodes", nodes},
              {"extensionsUsed", a.extensions_used}};
  if (a.declared_unit_metres > 0) out["declaredUnitMetres"] = a.declared_unit_metres;
  if (!a.declared_up_axis.empty()) out["declaredUpAxis"] = a.declared_up_axis;
  if (!a.declared_front_axis.empty()) out["declaredFrontAxis"] = a.declared_front_axis;
  return out;
}

std::string inspect_text(const Asset& a) {
  std::ostringstream s;
  s << a.path << " (" << a.format << ")\n";
  if (a.declared_unit_metres > 0 || !a.declared_up_axis.empty())
    s << "declared: 1 unit = " << a.declared_unit_metres << " m, up " << a.declared_up_axis << ", front "
      << a.declared_front_axis << " (read as metres, +Y up)\n";
  long nv = 0, nf = 0;
  for (std::size_t i = 0; i < a.meshes.size(); ++i) {
    const Mesh& m = a.meshes[i];
    s << "mesh " << i << " '" << m.name << "'\n";
    for (std::size_t j = 0; j < m.primitives.size(); ++j) {
      const Primitive& p = m.primitives[j];
      nv += p.position.rows();
      nf += p.triangles.rows();
      s << "  primitive " << j << ": " << p.position.rows() << " vertices, " << p.triangles.rows()
        << " triangles, " << p.targets.size() << " morph targets" << (p.draco ? ", draco" : "")
        << (p.joints.size() ? ", skinned" : "") << "\n    attributes:";
      for (const std::string& at : p.attributes) s << ' ' << at;
      s << "\n";
    }
  }
  for (std::size_t i = 0; i < a.skins.size(); ++i)
    s << "skin " << i << " '" << a.skins[i].name << "': " << a.skins[i].joints.size() << " joints\n";
  for (std::size_t i = 0; i < a.animations.size(); ++i) {
    const Animation& an = a.animations[i];
    s << "animation " << i << " '" << an.name << "': " << an.end() - an.start() << " s, "
      << an.channels.size() << " channels\n";
  }
  s << "total: " << nv << " vertices, " << nf << " triangles, " << a.nodes.size() << " nodes\n";
  return s.str();
}

}  // namespace dtx::cli
