#include "gltf_reader.h"
#include "memory_budget.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>

#include "dtx/error.h"
#include "gltf_accessor.h"
#include "gltf_draco.h"
#include "gltf_load.h"

namespace dtx {

namespace {

constexpr int kFloat = TINYGLTF_COMPONENT_TYPE_FLOAT;
constexpr int kByte = TINYGLTF_COMPONENT_TYPE_BYTE;
constexpr int kUByte = TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE;
constexpr int kShort = TINYGLTF_COMPONENT_TYPE_SHORT;
constexpr int kUShort = TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
// POSITION/NORMAL/TANGENT/targets: float, or KHR_mesh_quantization's integer types.
const std::vector<int> kQuantizable = {kFloat, kByte, kUByte, kShort, kUShort};

class GltfConverter {
 public:
  GltfConverter(const tinygltf::Model& model, const std::string& file, Diagnostics& diag, const ReadOptions& options)
      : model_(model), file_(file), diag_(diag), options_(options), reader_(model, file, options) {}

  [[noreturn]] void fail(const std::string& what, const std::string& problem) const {
    throw InputError(file_ + ": " + what + ": " + problem);
  }

  std::string mesh_label(int m) const {
    const std::string& name = model_.meshes[std::size_t(m)].name;
    return "mesh " + std::to_string(m) + (name.empty() ? "" : " '" + name + "'");
  }

  Eigen::MatrixXd as_matrix(const AccessorData& d) const {
    Eigen::MatrixXd out(Eigen::Index(d.count), d.components);
    for (std::size_t r = 0; r < d.count; ++r)
      for (int c = 0; c < d.components; ++c) out(Eigen::Index(r), c) = d(r, c);
    return out;
  }

  void require_finite(const Eigen::MatrixXd& m, const std::string& what, const std::string& name) const {
    for (Eigen::Index r = 0; r < m.rows(); ++r)
      for (Eigen::Index c = 0; c < m.cols(); ++c)
        if (!std::isfinite(m(r, c)))
          fail(what, name + " of vertex " + std::to_string(r) + " is not finite (NaN or Inf)");
  }

  // An attribute's values: from the Draco data when it was compressed there
  // (type-checked against its accessor), else decoded from its accessor.
  AccessorData attribute(const std::string& name, int accessor, const std::string& what, const std::vector<int>& types,
                         const std::vector<int>& component_types, const DracoData* draco) const {
    if (draco)
      if (auto it = draco->attributes.find(name); it != draco->attributes.end()) {
        if (!types.empty()) reader_.check_type(accessor, what, types, component_types);
        return it->second;
      }
    return types.empty() ? reader_.read(accessor, what) : reader_.read_as(accessor, what, types, component_types);
  }

  static ComponentType component_type(int gltf) {
    switch (gltf) {
      case kByte: return ComponentType::Int8;
      case kUByte: return ComponentType::UInt8;
      case kShort: return ComponentType::Int16;
      case kUShort: return ComponentType::UInt16;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: return ComponentType::UInt32;
      default: return ComponentType::Float;
    }
  }

  Primitive primitive(int m, int p, const DracoData* draco) {
    const tinygltf::Primitive& src = model_.meshes[std::size_t(m)].primitives[std::size_t(p)];
    const std::string what = mesh_label(m) + " primitive " + std::to_string(p);
    Primitive prim;
    // tinygltf stores an absent mode as TRIANGLES; a negative one was written.
    if (src.mode < 0) fail(what, "primitive mode " + std::to_string(src.mode) + " is not a glTF mode (0..6)");
    prim.mode = src.mode;
    prim.material = src.material;
    prim.draco = draco != nullptr;
    if (prim.material >= int(model_.materials.size()))
      fail(what, "material " + std::to_string(prim.material) + " does not exist");
    for (const auto& [name, a] : src.attributes) prim.attributes.push_back(name);

    auto pos = src.attributes.find("POSITION");
    if (pos == src.attributes.end()) fail(what, "no POSITION attribute");
    const AccessorData P =
        attribute("POSITION", pos->second, what + " POSITION", {TINYGLTF_TYPE_VEC3}, kQuantizable, draco);
    const std::size_t nv = P.count;
    prim.position = as_matrix(P);
    require_finite(prim.position, what, "POSITION");

    // Every attribute is decoded once (bounds-checked) and must cover all vertices.
    for (const auto& [name, a] : src.attributes) {
      const tinygltf::Accessor& acc = reader_.accessor(a, what + " " + name);
      prim.formats[name] = AttributeFormat{component_type(acc.componentType), acc.normalized};
      if (name == "POSITION" || name.rfind("JOINTS_", 0) == 0 || name.rfind("WEIGHTS_", 0) == 0) continue;
      AccessorData d =
          name == "NORMAL"    ? attribute(name, a, what + " NORMAL", {TINYGLTF_TYPE_VEC3}, {kFloat, kByte, kShort}, draco)
          : name == "TANGENT" ? attribute(name, a, what + " TANGENT", {TINYGLTF_TYPE_VEC4}, {kFloat, kByte, kShort}, draco)
                              : attribute(name, a, what + " " + name, {}, {}, draco);
      if (d.count != nv)
        fail(what, "attribute " + name + " has " + std::to_string(d.count) + " elements, POSITION has " +
                       std::to_string(nv));
      if (name == "NORMAL") {
        prim.normal = as_matrix(d);
        require_finite(prim.normal, what, "NORMAL");
      } else if (name == "TANGENT") {
        prim.tangent = as_matrix(d);
      } else {
        VertexAttribute va;
        va.name = name;
        va.values = as_matrix(d);
        va.format = prim.formats[name];
        va.matrix = acc.type == TINYGLTF_TYPE_MAT2 || acc.type == TINYGLTF_TYPE_MAT3 || acc.type == TINYGLTF_TYPE_MAT4;
        prim.other_attributes.push_back(std::move(va));
      }
    }
    skin_attributes(src, what, nv, prim, draco);
    targets(m, src, what, nv, prim);
    triangles(src, what, nv, prim, draco);
    return prim;
  }

  void skin_attributes(const tinygltf::Primitive& src, const std::string& what, std::size_t nv, Primitive& prim,
                       const DracoData* draco) {
    std::vector<AccessorData> J, W;
    std::vector<int> weight_types;
    for (int set = 0;; ++set) {
      auto j = src.attributes.find("JOINTS_" + std::to_string(set));
      auto w = src.attributes.find("WEIGHTS_" + std::to_string(set));
      if (j == src.attributes.end() && w == src.attributes.end()) break;
      if (j == src.attributes.end() || w == src.attributes.end())
        fail(what, "JOINTS_" + std::to_string(set) + " and WEIGHTS_" + std::to_string(set) + " must come together");
      J.push_back(attribute(j->first, j->second, what + " " + j->first, {TINYGLTF_TYPE_VEC4}, {kUByte, kUShort}, draco));
      W.push_back(
          attribute(w->first, w->second, what + " " + w->first, {TINYGLTF_TYPE_VEC4}, {kFloat, kUByte, kUShort}, draco));
      if (J.back().count != nv || W.back().count != nv)
        fail(what, j->first + "/" + w->first + " have " + std::to_string(J.back().count) + "/" +
                       std::to_string(W.back().count) + " elements, POSITION has " + std::to_string(nv));
      if (model_.accessors[std::size_t(j->second)].normalized) fail(what, j->first + " must not be normalized");
      const auto& wa = model_.accessors[std::size_t(w->second)];
      if (wa.componentType != kFloat && !wa.normalized) fail(what, w->first + " integer weights must be normalized");
      weight_types.push_back(wa.componentType);
    }
    if (J.empty()) return;
    const int cols = int(4 * J.size());
    prim.joints.resize(Eigen::Index(nv), cols);
    prim.weights.resize(Eigen::Index(nv), cols);
    double tol = 1e-5;
    for (int t : weight_types)
      tol = std::max(tol, t == kUByte ? cols * 0.5 / 255.0 : t == kUShort ? cols * 0.5 / 65535.0 : 0.0);
    long off = 0, zero = 0, negative = 0;
    for (std::size_t v = 0; v < nv; ++v) {
      double sum = 0.0;
      for (std::size_t s = 0; s < J.size(); ++s)
        for (int k = 0; k < 4; ++k) {
          const Eigen::Index c = Eigen::Index(4 * s) + k;
          double w = W[s](v, k);
          if (!std::isfinite(w)) fail(what, "skin weight of vertex " + std::to_string(v) + " is not finite");
          if (w < 0) ++negative, w = 0;
          prim.joints(Eigen::Index(v), c) = int(J[s](v, k));
          prim.weights(Eigen::Index(v), c) = w;
          sum += w;
        }
      if (sum <= 0) {
        ++zero;
        prim.weights.row(Eigen::Index(v)).setZero();
        prim.weights(Eigen::Index(v), 0) = 1.0;
        continue;
      }
      if (std::abs(sum - 1.0) > tol) ++off;
      prim.weights.row(Eigen::Index(v)) /= sum;
    }
    if (off + zero + negative > 0)
      diag_.warn(file_ + ": " + what + ": skin weights of " + std::to_string(off + zero) + " of " +
                 std::to_string(nv) + " vertices did not sum to 1" +
                 (zero ? " (" + std::to_string(zero) + " all zero, bound to their first joint)" : "") +
                 (negative ? "; " + std::to_string(negative) + " negative weights set to 0" : "") +
                 "; renormalized");
  }

  void targets(int m, const tinygltf::Primitive& src, const std::string& what, std::size_t nv, Primitive& prim) {
    const std::vector<std::string> names = target_names(m);
    for (std::size_t t = 0; t < src.targets.size(); ++t) {
      MorphTarget target;
      if (t < names.size()) target.name = names[t];
      const std::string twhat = what + " target " + std::to_string(t);
      for (const auto& [name, a] : src.targets[t]) {
        AccessorData d = name == "POSITION" || name == "NORMAL" || name == "TANGENT"
                             ? reader_.read_as(a, twhat + " " + name, {TINYGLTF_TYPE_VEC3}, kQuantizable)
                             : reader_.read(a, twhat + " " + name);
        if (d.count != nv)
          fail(twhat, name + " has " + std::to_string(d.count) + " elements, POSITION has " + std::to_string(nv));
        Eigen::MatrixXd md = as_matrix(d);
        require_finite(md, twhat, name);
        if (name == "POSITION") target.position = md;
        else if (name == "NORMAL") target.normal = md;
        else if (name == "TANGENT") target.tangent = md;
      }
      prim.targets.push_back(std::move(target));
    }
  }

  void triangles(const tinygltf::Primitive& src, const std::string& what, std::size_t nv, Primitive& prim,
                 const DracoData* draco) {
    std::vector<std::uint32_t> idx;
    if (draco) {
      idx = draco->indices;
    } else if (src.indices >= 0) {
      idx = reader_.read_indices(src.indices, nv, what + " indices");
    } else {
      idx.resize(nv);
      for (std::size_t i = 0; i < nv; ++i) idx[i] = std::uint32_t(i);
    }
    std::vector<std::array<std::uint32_t, 3>> tris;
    switch (prim.mode) {
      case TINYGLTF_MODE_TRIANGLES:
        if (idx.size() % 3)
          fail(what, std::to_string(idx.size()) + " indices do not make whole triangles");
        for (std::size_t i = 0; i + 2 < idx.size(); i += 3) tris.push_back({idx[i], idx[i + 1], idx[i + 2]});
        break;
      case TINYGLTF_MODE_TRIANGLE_STRIP:  // glTF 2.0 §3.7.2.1: odd triangles flip to keep the winding
        for (std::size_t i = 0; i + 2 < idx.size(); ++i) {
          std::array<std::uint32_t, 3> t = i % 2 ? std::array<std::uint32_t, 3>{idx[i], idx[i + 2], idx[i + 1]}
                                                 : std::array<std::uint32_t, 3>{idx[i], idx[i + 1], idx[i + 2]};
          if (t[0] != t[1] && t[1] != t[2] && t[0] != t[2]) tris.push_back(t);  // stitching triangles dropped
        }
        break;
      case TINYGLTF_MODE_TRIANGLE_FAN:
        for (std::size_t i = 1; i + 1 < idx.size(); ++i) {
          std::array<std::uint32_t, 3> t{idx[0], idx[i], idx[i + 1]};
          if (t[0] != t[1] && t[1] != t[2] && t[0] != t[2]) tris.push_back(t);
        }
        break;
      case TINYGLTF_MODE_POINTS:
      case TINYGLTF_MODE_LINE:
      case TINYGLTF_MODE_LINE_LOOP:
      case TINYGLTF_MODE_LINE_STRIP:
        diag_.warn(file_ + ": " + what + ": " +
                   (prim.mode == TINYGLTF_MODE_POINTS ? std::string("points") : std::string("lines")) +
                   " primitive skipped (no triangles)");
        if (src.indices >= 0) prim.indices = idx;  // kept so a writer can carry the primitive through
        break;
      default:
        fail(what, "unknown primitive mode " + std::to_string(prim.mode));
    }
    prim.triangles.resize(Eigen::Index(tris.size()), 3);
    for (std::size_t f = 0; f < tris.size(); ++f)
      for (int k = 0; k < 3; ++k) prim.triangles(Eigen::Index(f), k) = int(tris[f][std::size_t(k)]);
  }

  std::vector<std::string> target_names(int m) const {
    std::vector<std::string> names;
    const tinygltf::Value& extras = model_.meshes[std::size_t(m)].extras;
    if (extras.IsObject() && extras.Has("targetNames")) {
      const tinygltf::Value& tn = extras.Get("targetNames");
      if (tn.IsArray())
        for (std::size_t i = 0; i < tn.ArrayLen(); ++i)
          names.push_back(tn.Get(int(i)).IsString() ? tn.Get(int(i)).Get<std::string>() : std::string());
    }
    return names;
  }

  Mesh mesh(int m, const std::map<std::pair<int, int>, DracoPrimitive>& draco) {
    const tinygltf::Mesh& src = model_.meshes[std::size_t(m)];
    Mesh out;
    out.name = src.name;
    out.weights = src.weights;
    out.target_names = target_names(m);
    for (std::size_t p = 0; p < src.primitives.size(); ++p) {
      auto d = draco.find({m, int(p)});
      if (d == draco.end()) {
        out.primitives.push_back(primitive(m, int(p), nullptr));
      } else {
        const DracoData data = decode_draco(model_, d->second, file_, diag_, options_);
        out.primitives.push_back(primitive(m, int(p), &data));
      }
    }
    for (std::size_t p = 1; p < out.primitives.size(); ++p)
      if (out.primitives[p].targets.size() != out.primitives[0].targets.size())
        fail(mesh_label(m), "primitives have different numbers of morph targets");
    const std::size_t nt = out.primitives.empty() ? 0 : out.primitives[0].targets.size();
    if (!out.weights.empty() && out.weights.size() != nt)
      fail(mesh_label(m), "mesh.weights has " + std::to_string(out.weights.size()) + " entries for " +
                              std::to_string(nt) + " morph targets");
    return out;
  }

  template <class V>
  void check_length(const V& v, std::size_t n, const std::string& what, const char* name) const {
    if (!v.empty() && v.size() != n)
      fail(what, std::string(name) + " has " + std::to_string(v.size()) + " numbers, expected " + std::to_string(n));
    for (double x : v)
      if (!std::isfinite(x)) fail(what, std::string(name) + " is not finite");
  }

  void nodes(Asset& asset) {
    const std::size_t n = model_.nodes.size();
    asset.nodes.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const tinygltf::Node& src = model_.nodes[i];
      Node& node = asset.nodes[i];
      const std::string what = "node " + std::to_string(i) + (src.name.empty() ? "" : " '" + src.name + "'");
      node.name = src.name;
      node.mesh = src.mesh;
      node.skin = src.skin;
      node.weights = src.weights;
      if (src.mesh >= int(model_.meshes.size()) || src.mesh < -1)
        fail(what, "mesh " + std::to_string(src.mesh) + " does not exist");
      if (src.skin >= int(model_.skins.size()) || src.skin < -1)
        fail(what, "skin " + std::to_string(src.skin) + " does not exist");
      check_length(src.translation, 3, what, "translation");
      check_length(src.rotation, 4, what, "rotation");
      check_length(src.scale, 3, what, "scale");
      check_length(src.matrix, 16, what, "matrix");
      if (!src.translation.empty()) node.translation = Eigen::Vector3d(src.translation[0], src.translation[1], src.translation[2]);
      if (!src.rotation.empty())
        node.rotation = Eigen::Quaterniond(src.rotation[3], src.rotation[0], src.rotation[1], src.rotation[2]);
      if (!src.scale.empty()) node.scale = Eigen::Vector3d(src.scale[0], src.scale[1], src.scale[2]);
      if (!src.matrix.empty()) node.matrix = Eigen::Map<const Eigen::Matrix4d>(src.matrix.data());  // column-major, as glTF
      node.children = src.children;
    }
    for (std::size_t i = 0; i < n; ++i)
      for (int c : asset.nodes[i].children) {
        if (c < 0 || std::size_t(c) >= n)
          fail("node " + std::to_string(i), "child " + std::to_string(c) + " does not exist");
        if (asset.nodes[std::size_t(c)].parent >= 0)
          fail("node " + std::to_string(c), "has two parents (nodes " +
                                                std::to_string(asset.nodes[std::size_t(c)].parent) + " and " +
                                                std::to_string(i) + ")");
        asset.nodes[std::size_t(c)].parent = int(i);
      }
    // With single parents, a cycle is a parent walk that comes back to itself.
    // Each node is walked once (state: 0 unseen, 1 on the current walk, 2
    // known to reach a root), so deep chains cost O(n), not O(n * depth).
    std::vector<unsigned char> state(n, 0);
    std::vector<std::size_t> walk;
    for (std::size_t i = 0; i < n; ++i) {
      walk.clear();
      int p = int(i);
      while (p >= 0 && state[std::size_t(p)] == 0) {
        state[std::size_t(p)] = 1;
        walk.push_back(std::size_t(p));
        p = asset.nodes[std::size_t(p)].parent;
      }
      if (p >= 0 && state[std::size_t(p)] == 1)
        fail("node " + std::to_string(p), "is part of a cycle in the node hierarchy");
      for (std::size_t w : walk) state[w] = 2;
    }
    int scene = model_.defaultScene;
    if (scene >= int(model_.scenes.size())) fail("scene", "default scene " + std::to_string(scene) + " does not exist");
    if (scene < 0 && !model_.scenes.empty()) scene = 0;
    if (scene >= 0) {
      for (int r : model_.scenes[std::size_t(scene)].nodes) {
        if (r < 0 || std::size_t(r) >= n) fail("scene " + std::to_string(scene), "node " + std::to_string(r) + " does not exist");
        if (asset.nodes[std::size_t(r)].parent >= 0)
          fail("scene " + std::to_string(scene), "node " + std::to_string(r) + " is not a root");
        asset.roots.push_back(r);
      }
    } else {
      for (std::size_t i = 0; i < n; ++i)
        if (asset.nodes[i].parent < 0) asset.roots.push_back(int(i));
    }
  }

  void skins(Asset& asset) {
    for (std::size_t s = 0; s < model_.skins.size(); ++s) {
      const tinygltf::Skin& src = model_.skins[s];
      const std::string what = "skin " + std::to_string(s) + (src.name.empty() ? "" : " '" + src.name + "'");
      Skin skin;
      skin.name = src.name;
      skin.joints = src.joints;
      skin.skeleton = src.skeleton;
      if (skin.joints.empty()) fail(what, "has no joints");
      for (int j : skin.joints)
        if (j < 0 || std::size_t(j) >= asset.nodes.size())
          fail(what, "joint " + std::to_string(j) + " is not a node (" + std::to_string(asset.nodes.size()) + " nodes)");
      if (skin.skeleton >= int(asset.nodes.size())) fail(what, "skeleton " + std::to_string(skin.skeleton) + " is not a node");
      if (src.inverseBindMatrices >= 0) {
        const AccessorData d = reader_.read_as(src.inverseBindMatrices, what + " inverseBindMatrices",
                                               {TINYGLTF_TYPE_MAT4}, {kFloat});
        if (d.count < skin.joints.size())
          fail(what, "inverseBindMatrices has " + std::to_string(d.count) + " matrices for " +
                         std::to_string(skin.joints.size()) + " joints");
        for (std::size_t j = 0; j < skin.joints.size(); ++j) {
          Eigen::Matrix4d m = Eigen::Map<const Eigen::Matrix4d>(d.values.data() + 16 * j);
          if (!m.allFinite()) fail(what, "inverse bind matrix " + std::to_string(j) + " is not finite");
          skin.inverse_bind_matrices.push_back(m);
        }
      } else {
        skin.inverse_bind_matrices.assign(skin.joints.size(), Eigen::Matrix4d::Identity());
      }
      asset.skins.push_back(std::move(skin));
    }
    // Joint indices of skinned primitives against their skin.
    for (std::size_t i = 0; i < asset.nodes.size(); ++i) {
      Node& node = asset.nodes[i];
      if (node.skin < 0 || node.mesh < 0) continue;
      const int nj = int(asset.skins[std::size_t(node.skin)].joints.size());
      Mesh& mesh = asset.meshes[std::size_t(node.mesh)];
      for (std::size_t p = 0; p < mesh.primitives.size(); ++p) {
        Primitive& prim = mesh.primitives[p];
        for (Eigen::Index v = 0; v < prim.joints.rows(); ++v)
          for (Eigen::Index c = 0; c < prim.joints.cols(); ++c)
            if (prim.joints(v, c) >= nj) {
              if (prim.weights(v, c) != 0.0)
                fail(mesh_label(node.mesh) + " primitive " + std::to_string(p),
                     "joint " + std::to_string(prim.joints(v, c)) + " of vertex " + std::to_string(v) + " exceeds the " +
                         std::to_string(nj) + " joints of skin " + std::to_string(node.skin));
              prim.joints(v, c) = 0;  // unweighted: harmless, but keep indices valid
            }
      }
    }
  }

  void animations(Asset& asset) {
    for (std::size_t ai = 0; ai < model_.animations.size(); ++ai) {
      const tinygltf::Animation& src = model_.animations[ai];
      const std::string awhat = "animation " + std::to_string(ai) + (src.name.empty() ? "" : " '" + src.name + "'");
      Animation anim;
      anim.name = src.name;
      for (std::size_t ci = 0; ci < src.channels.size(); ++ci) {
        const tinygltf::AnimationChannel& ch = src.channels[ci];
        const std::string what = awhat + " channel " + std::to_string(ci);
        if (ch.sampler < 0 || std::size_t(ch.sampler) >= src.samplers.size())
          fail(what, "sampler " + std::to_string(ch.sampler) + " does not exist");
        if (ch.target_node < 0) {
          diag_.warn(file_ + ": " + what + ": no target node; skipped");
          continue;
        }
        if (std::size_t(ch.target_node) >= asset.nodes.size())
          fail(what, "target node " + std::to_string(ch.target_node) + " does not exist");
        Channel c;
        c.node = ch.target_node;
        if (ch.target_path == "translation") c.path = AnimPath::Translation;
        else if (ch.target_path == "rotation") c.path = AnimPath::Rotation;
        else if (ch.target_path == "scale") c.path = AnimPath::Scale;
        else if (ch.target_path == "weights") c.path = AnimPath::Weights;
        else {
          diag_.warn(file_ + ": " + what + ": target path '" + ch.target_path + "' not supported; skipped");
          continue;
        }
        const tinygltf::AnimationSampler& s = src.samplers[std::size_t(ch.sampler)];
        if (s.interpolation.empty() || s.interpolation == "LINEAR") c.interpolation = Interpolation::Linear;
        else if (s.interpolation == "STEP") c.interpolation = Interpolation::Step;
        else if (s.interpolation == "CUBICSPLINE") c.interpolation = Interpolation::CubicSpline;
        else fail(what, "unknown interpolation '" + s.interpolation + "'");

        const AccessorData in = reader_.read_as(s.input, what + " input", {TINYGLTF_TYPE_SCALAR}, {kFloat});
        if (in.count == 0) fail(what, "input has no keys");
        c.input = in.values;
        for (std::size_t k = 0; k < c.input.size(); ++k) {
          if (!std::isfinite(c.input[k])) fail(what, "key time " + std::to_string(k) + " is not finite");
          if (k > 0 && !(c.input[k] > c.input[k - 1]))
            fail(what, "key times are not strictly increasing (key " + std::to_string(k) + ": " +
                           std::to_string(c.input[k]) + " after " + std::to_string(c.input[k - 1]) + ")");
        }
        if (c.input.front() < 0) fail(what, "negative key time " + std::to_string(c.input.front()));

        const std::size_t rows = c.input.size() * (c.interpolation == Interpolation::CubicSpline ? 3 : 1);
        AccessorData out;
        int cols = 0;
        switch (c.path) {
          case AnimPath::Translation:
          case AnimPath::Scale:
            out = reader_.read_as(s.output, what + " output", {TINYGLTF_TYPE_VEC3}, {kFloat});
            cols = 3;
            break;
          case AnimPath::Rotation:
            out = reader_.read_as(s.output, what + " output", {TINYGLTF_TYPE_VEC4}, {kFloat, kByte, kUByte, kShort, kUShort});
            cols = 4;
            break;
          case AnimPath::Weights: {
            const int m = asset.nodes[std::size_t(c.node)].mesh;
            if (m < 0) fail(what, "animates weights of node " + std::to_string(c.node) + ", which has no mesh");
            const Mesh& mesh = asset.meshes[std::size_t(m)];
            cols = mesh.primitives.empty() ? 0 : int(mesh.primitives[0].targets.size());
            if (cols == 0) fail(what, "animates weights of a mesh without morph targets");
            out = reader_.read_as(s.output, what + " output", {TINYGLTF_TYPE_SCALAR}, {kFloat, kByte, kUByte, kShort, kUShort});
            out.components = cols;  // one row of #targets weights per key
            break;
          }
        }
        const tinygltf::Accessor& oa = model_.accessors[std::size_t(s.output)];
        if (oa.componentType != kFloat && !oa.normalized)
          fail(what, "integer output values must be normalized");
        if (out.values.size() != rows * std::size_t(cols))
          fail(what, "output has " + std::to_string(out.values.size() / std::size_t(cols)) + " values of " +
                         std::to_string(cols) + ", expected " + std::to_string(rows) + " (" +
                         std::to_string(c.input.size()) + " keys" +
                         (c.interpolation == Interpolation::CubicSpline ? " x 3 for CUBICSPLINE" : "") + ")");
        out.count = rows;
        c.output = as_matrix(out);
        if (!c.output.allFinite()) fail(what, "output values are not finite");
        anim.channels.push_back(std::move(c));
      }
      asset.animations.push_back(std::move(anim));
    }
  }

 private:
  const tinygltf::Model& model_;
  const std::string& file_;
  Diagnostics& diag_;
  const ReadOptions& options_;
  AccessorReader reader_;
};

}  // namespace

Asset read_gltf(const std::string& path, const std::string& ext, Diagnostics& diag, const ReadOptions& options) {
  LoadedGltf loaded = load_gltf(path, diag, options);
  const tinygltf::Model& model = loaded.document->model;
  Asset asset;
  asset.path = path;
  asset.format = ext;
  asset.extensions_used = model.extensionsUsed;
  check_memory_budget(model, path, options);

  std::map<std::pair<int, int>, DracoPrimitive> draco;
  for (const DracoPrimitive& d : loaded.draco) draco[{d.mesh, d.primitive}] = d;
  GltfConverter conv(model, path, diag, options);
  std::size_t triangles = 0;
  for (std::size_t m = 0; m < model.meshes.size(); ++m) {
    asset.meshes.push_back(conv.mesh(int(m), draco));
    for (const Primitive& p : asset.meshes.back().primitives) triangles += std::size_t(p.triangles.rows());
  }
  if (triangles == 0)
    throw InputError(path + ": no triangles in any mesh (" + std::to_string(model.meshes.size()) + " meshes)");
  conv.nodes(asset);
  conv.skins(asset);
  conv.animations(asset);
  asset.document = std::move(loaded.document);
  return asset;
}

}  // namespace dtx
