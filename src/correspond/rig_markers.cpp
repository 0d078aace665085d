// dtx markers auto: markers from two rigs whose joints pair by name
// (docs/markers.md, "Markers from rigs").
#include <algorithm>
#include <cctype>
#include <limits>
#include <map>
#include <set>

#include "json_unique.h"
#include "dtx/atomic_file.h"
#include "dtx/error.h"
#include "dtx/markers.h"

namespace dtx {

namespace {

std::vector<std::string> tokens(const std::string& name) {
  std::vector<std::string> out;
  std::string cur;
  auto flush = [&] {
    if (!cur.empty()) out.push_back(cur);
    cur.clear();
  };
  for (std::size_t i = 0; i < name.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(name[i]);
    if (!std::isalnum(c)) {
      flush();
      continue;
    }
    // a lower-case letter or digit followed by an upper-case one starts a token
    if (std::isupper(c) && !cur.empty() && !std::isupper(static_cast<unsigned char>(cur.back()))) flush();
    cur += static_cast<char>(c);
  }
  flush();
  for (std::string& t : out)
    for (char& c : t) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// name -> index of the joint, for names (or keys) held by exactly one joint.
std::map<std::string, int> unique_index(const std::vector<std::string>& names, bool keyed) {
  std::map<std::string, int> index;
  std::set<std::string> shared;
  for (int j = 0; j < static_cast<int>(names.size()); ++j) {
    if (names[j].empty()) continue;
    const std::string k = keyed ? joint_key(names[j]) : names[j];
    if (k.empty()) continue;
    if (!index.emplace(k, j).second) shared.insert(k);
  }
  for (const std::string& k : shared) index.erase(k);
  return index;
}

// The vertex nearest to the joint among those it dominates; -1 if none.
int place(const Rig& rig, const WeldedMesh& mesh, int joint) {
  int best = -1;
  double best_d = std::numeric_limits<double>::infinity();
  for (Eigen::Index v = 0; v < rig.weights.rows() && v < mesh.mesh.V.rows(); ++v) {
    if (!(rig.weights(v, joint) >= 0.5)) continue;
    const double d = (mesh.mesh.V.row(v).transpose() - rig.positions[joint]).squaredNorm();
    if (d < best_d) best_d = d, best = static_cast<int>(v);
  }
  return best;
}

}  // namespace

std::string joint_key(const std::string& name) {
  const std::size_t cut = name.find_last_of(":|");
  std::vector<std::string> t = tokens(cut == std::string::npos ? name : name.substr(cut + 1));
  std::string side, key;
  for (const std::string& s : t) {
    if (s == "mixamorig" || s == "bip01" || s == "bip001" || s == "bip") continue;
    if (s == "l" || s == "left") side = ".l";
    else if (s == "r" || s == "right") side = ".r";
    else key += s;
  }
  return key.empty() ? std::string() : key + side;
}

std::vector<std::pair<std::string, std::string>> read_joint_map(const std::string& path) {
  nlohmann::json doc;
  try {
    doc = detail::parse_json_unique(read_file(path), path);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path + ": malformed JSON: " + e.what());
  }
  if (!doc.is_object() || !doc.contains("joints") || !doc["joints"].is_object())
    throw InputError(path + ": a joint map is an object with a \"joints\" object (schemas/joint-map.schema.json)");
  for (auto it = doc.begin(); it != doc.end(); ++it)
    if (it.key() != "format" && it.key() != "version" && it.key() != "joints")
      throw InputError(path + ": unknown key \"" + it.key() + "\" (schemas/joint-map.schema.json)");
  if (doc.contains("format") && doc["format"] != "dtx-joint-map")
    throw InputError(path + ": \"format\" must be \"dtx-joint-map\"");
  if (doc.contains("version") && doc["version"] != 1) throw InputError(path + ": \"version\" must be 1");
  std::vector<std::pair<std::string, std::string>> out;
  for (auto it = doc["joints"].begin(); it != doc["joints"].end(); ++it) {
    if (!it.value().is_string() || it.value().get<std::string>().empty())
      throw InputError(path + ": joints.\"" + it.key() + "\" must be a target joint name");
    out.emplace_back(it.key(), it.value().get<std::string>());
  }
  return out;
}

RigMarkers rig_markers(const Rig& source, const WeldedMesh& source_mesh, const Rig& target, const WeldedMesh& target_mesh,
                       const std::vector<std::pair<std::string, std::string>>& joint_map) {
  for (const Rig* r : {&source, &target})
    if (r->positions.size() != r->joints.size() || r->weights.cols() != static_cast<Eigen::Index>(r->joints.size()))
      throw CorrespondenceError("rig_markers: a rig's joint names, positions and weight columns differ in count");
  // --- pair the joints: joint map, exact names, keys -------------------------
  std::vector<int> partner(source.joints.size(), -1);
  std::vector<char> taken(target.joints.size(), 0);
  auto pair_up = [&](const std::map<std::string, int>& s, const std::map<std::string, int>& t,
                     const std::map<std::string, std::string>& rename) {
    for (const auto& [name, j] : s) {
      if (partner[j] >= 0) continue;
      const auto r = rename.find(name);
      const auto it = t.find(r == rename.end() ? name : r->second);
      if (it == t.end() || taken[it->second]) continue;
      partner[j] = it->second;
      taken[it->second] = 1;
    }
  };
  const auto s_exact = unique_index(source.joints, false), t_exact = unique_index(target.joints, false);
  std::map<std::string, std::string> mapped(joint_map.begin(), joint_map.end());
  std::map<std::string, int> s_mapped;
  for (const auto& [from, to] : joint_map) {
    const auto it = s_exact.find(from);
    if (it != s_exact.end()) s_mapped.emplace(from, it->second);
  }
  pair_up(s_mapped, t_exact, mapped);
  pair_up(s_exact, t_exact, {});
  pair_up(unique_index(source.joints, true), unique_index(target.joints, true), {});

  // --- place a marker for each pair ------------------------------------------
  RigMarkers out;
  out.markers.path = "rig markers";
  std::set<int> used_s, used_t;
  for (std::size_t j = 0; j < source.joints.size(); ++j) {
    const int k = partner[j];
    if (k < 0) {
      if (!source.joints[j].empty()) out.unmatched_source.push_back(source.joints[j]);
      continue;
    }
    const std::string label = source.joints[j] == target.joints[k] ? source.joints[j]
                                                                    : source.joints[j] + " -> " + target.joints[k];
    const int vs = place(source, source_mesh, static_cast<int>(j)), vt = place(target, target_mesh, k);
    if (vs < 0 || vt < 0) {
      out.skipped.push_back(label + ": the joint dominates no vertex of the " + (vs < 0 ? "source" : "target"));
      continue;
    }
    if (used_s.count(vs) || used_t.count(vt)) {
      out.skipped.push_back(label + ": its vertex is an earlier pair's");
      continue;
    }
    used_s.insert(vs);
    used_t.insert(vt);
    MarkerSpec m;
    m.name = label;
    m.source.position = source_mesh.mesh.V.row(vs).transpose();
    m.target.position = target_mesh.mesh.V.row(vt).transpose();
    out.markers.markers.push_back(m);
    out.pairs.emplace_back(source.joints[j], target.joints[k]);
  }
  for (std::size_t k = 0; k < target.joints.size(); ++k)
    if (!taken[k] && !target.joints[k].empty()) out.unmatched_target.push_back(target.joints[k]);
  if (out.markers.markers.size() < 3) {
    auto list = [](const std::vector<std::string>& v) {
      std::string s;
      for (std::size_t i = 0; i < v.size() && i < 12; ++i) s += (i ? ", " : "") + v[i];
      if (v.size() > 12) s += ", ...";
      return s.empty() ? std::string("none") : s;
    };
    throw CorrespondenceError("rig markers: " + std::to_string(out.markers.markers.size()) +
                              " joint pairs placed, the fit needs at least 3; unmatched source joints: " +
                              list(out.unmatched_source) + "; unmatched target joints: " + list(out.unmatched_target) +
                              " (pair them with --joint-map FILE, schemas/joint-map.schema.json)");
  }
  return out;
}

}  // namespace dtx
