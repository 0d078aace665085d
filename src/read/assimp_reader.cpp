#include "assimp_reader.h"

#include <assimp/Importer.hpp>
#include <assimp/config.h>
#include <assimp/metadata.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <optional>
#include <regex>
#include <set>

#include "assimp_fbx_tree.h"
#include "dtx/error.h"

namespace dtx {

namespace {

// Oldest FBX that Assimp 5.2's FBX-DOM accepts ("FBX 2011").
constexpr int kOldestFbx = 7100;

std::string head_of(const std::string& path, std::size_t bytes) {
  std::ifstream in(path, std::ios::binary);
  std::string s(bytes, '\0');
  in.read(s.data(), std::streamsize(bytes));
  s.resize(std::size_t(in.gcount()));
  return s;
}

//! FBX version from the binary header ("Kaydara FBX Binary  \0", 0x1a 0x00,
//! uint32 version) or the ASCII "FBXVersion: N"; 0 when not found.
int fbx_version(const std::string& head) {
  static const char kMagic[] = "Kaydara FBX Binary  ";
  if (head.size() >= 27 && head.compare(0, sizeof kMagic - 1, kMagic) == 0) {
    // FBXHeaderExtension's FBXVersion (an 'I' property after the record
    // name), which is what exporters and Assimp call the version; the header's
    // own number (bytes 23..26) lags behind in old files (3000 for FBX 5000).
    std::uint32_t v = 0;  // little-endian on every platform Debian builds dtx for
    const auto at = head.find("FBXVersion");
    if (at != std::string::npos && at + 15 <= head.size() && head[at + 10] == 'I') {
      std::memcpy(&v, head.data() + at + 11, 4);
      return int(v);
    }
    std::memcpy(&v, head.data() + 23, 4);
    return int(v);
  }
  std::smatch m;
  static const std::regex kAscii(R"(FBXVersion:\s*(\d+))");
  if (std::regex_search(head, m, kAscii)) return std::stoi(m[1].str());
  return 0;
}

constexpr double kFbxTicksPerSecond = 46186158000.0;

//! One blend-shape channel of a mesh geometry as the file stores it: its
//! shapes' control-point indexes and deltas (3 per index), and FullWeights.
struct FbxShape {
  std::vector<double> indexes, deltas;
};
struct FbxChannel {
  std::string name;
  std::vector<double> full_weights;
  std::vector<FbxShape> shapes;
};
struct FbxBlendGeometry {
  std::string name;
  std::vector<double> points;  //!< control points, 3 per point
  std::vector<FbxChannel> channels;
};

//! What Assimp 5.2 drops or reads wrong, from the file's own record tree
//! (src/read/assimp_fbx_tree.h):
//! * LocalStart of every AnimationStack, by take name, in seconds: Assimp
//!   gives keys relative to it and drops it, so the reader puts it back (clips
//!   keep the file's own times); none when the file has none.
//! * Model InheritType, which Assimp ignores (see scale_inheritance_gap).
//! * Blend shapes (Geometry Mesh < Deformer BlendShape < BlendShapeChannel <
//!   Geometry Shape, by OO connections), for their FullWeights, which Assimp
//!   ignores (see per_vertex_weights).
struct FbxFacts {
  std::map<std::string, double> take_starts;  //!< AnimationStack LocalStart, seconds
  std::map<std::string, int> inherit_type;    //!< Model InheritType (0 RrSs, 1 RSrs, 2 Rrs)
  std::vector<FbxBlendGeometry> blend_geometries;
};

FbxFacts fbx_facts(const std::string& path) {
  FbxFacts facts;
  std::ifstream in(path, std::ios::binary);
  std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const fbx::Tree tree(std::move(data), path);
  const fbx::Node* objects = tree.root().child("Objects");
  if (!objects) return facts;
  // Objects by id (FBX 7: an integer first property; FBX 6: the name string).
  auto key = [](const fbx::Property& p) { return p.type == 'S' ? p.s : std::to_string(p.i); };
  auto name_of = [](const fbx::Node& n) {
    for (const fbx::Property& p : n.props)
      if (p.type == 'S') return fbx::object_name(p.s);
    return std::string();
  };
  auto class_of = [](const fbx::Node& n) {
    for (auto p = n.props.rbegin(); p != n.props.rend(); ++p)
      if (p->type == 'S') return p->s;
    return std::string();
  };
  std::map<std::string, const fbx::Node*> by_id;
  for (const fbx::Node& obj : objects->children) {
    if (obj.props.empty()) continue;
    by_id[key(obj.props[0])] = &obj;
    if (obj.name != "AnimationStack" && obj.name != "Model") continue;
    const std::string name = name_of(obj);
    const fbx::Node* p70 = obj.child("Properties70");
    if (!p70) continue;
    for (const fbx::Node& p : p70->children) {
      if (p.name != "P" || p.props.size() < 5 || p.props[0].type != 'S') continue;
      const fbx::Property& v = p.props.back();
      if (v.type != 'L' && v.type != 'D') continue;
      if (obj.name == "AnimationStack" && p.props[0].s == "LocalStart") facts.take_starts[name] = v.number() / kFbxTicksPerSecond;
      if (obj.name == "Model" && p.props[0].s == "InheritType") facts.inherit_type[name] = int(v.number());
    }
  }
  // OO connections: the objects connected to each object, in file order.
  std::map<std::string, std::vector<const fbx::Node*>> sources;
  if (const fbx::Node* connections = tree.root().child("Connections"))
    for (const fbx::Node& c : connections->children) {
      if ((c.name != "C" && c.name != "Connect") || c.props.size() < 3 || c.props[0].type != 'S' || c.props[0].s != "OO")
        continue;
      auto child = by_id.find(key(c.props[1]));
      if (child != by_id.end()) sources[key(c.props[2])].push_back(child->second);
    }
  auto connected = [&](const fbx::Node& to, const char* record, const char* cls) {
    std::vector<const fbx::Node*> out;
    auto it = sources.find(key(to.props[0]));
    if (it != sources.end())
      for (const fbx::Node* n : it->second)
        if (n->name == record && class_of(*n) == cls) out.push_back(n);
    return out;
  };
  auto numbers = [&](const fbx::Node& n, const char* record) {
    const fbx::Node* r = n.child(record);
    return r ? tree.numbers(*r) : std::vector<double>{};
  };
  for (const fbx::Node& obj : objects->children) {
    if (obj.name != "Geometry" || obj.props.empty() || class_of(obj) != "Mesh") continue;
    FbxBlendGeometry g;
    for (const fbx::Node* bs : connected(obj, "Deformer", "BlendShape"))
      for (const fbx::Node* ch : connected(*bs, "Deformer", "BlendShapeChannel")) {
        FbxChannel c;
        c.name = name_of(*ch);
        c.full_weights = numbers(*ch, "FullWeights");
        for (const fbx::Node* shape : connected(*ch, "Geometry", "Shape"))
          c.shapes.push_back({numbers(*shape, "Indexes"), numbers(*shape, "Vertices")});
        g.channels.push_back(std::move(c));
      }
    if (g.channels.empty()) continue;
    g.name = name_of(obj);
    g.points = numbers(obj, "Vertices");
    facts.blend_geometries.push_back(std::move(g));
  }
  return facts;
}

std::string axis_name(int axis, int sign) {
  return std::string(sign < 0 ? "-" : "+") + char('X' + axis);
}

Eigen::Matrix4d to_eigen(const aiMatrix4x4& m) {
  Eigen::Matrix4d e;
  e << m.a1, m.a2, m.a3, m.a4, m.b1, m.b2, m.b3, m.b4, m.c1, m.c2, m.c3, m.c4, m.d1, m.d2, m.d3, m.d4;
  return e;
}

Eigen::Matrix4d trs_matrix(const Node& n) {
  if (n.matrix) return *n.matrix;
  Eigen::Affine3d a = Eigen::Translation3d(n.translation) * n.rotation * Eigen::Scaling(n.scale);
  return a.matrix();
}

//! The file's declared units and axes as the similarity that takes file
//! coordinates to glTF's (metres, +X right, +Y up, +Z front): C = s P, with P
//! a signed axis permutation of determinant +1.
struct Conversion {
  double s = 1.0;
  Eigen::Matrix3d P = Eigen::Matrix3d::Identity();
  Eigen::Matrix4d C() const {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = s * P;
    return m;
  }
  Eigen::Matrix4d C_inv() const {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = P.transpose() / s;
    return m;
  }
  bool identity() const { return s == 1.0 && P.isIdentity(0.0); }
  Eigen::Vector3d point(const Eigen::Vector3d& p) const { return s * (P * p); }
  Eigen::Vector3d direction(const Eigen::Vector3d& d) const { return P * d; }
  Eigen::Quaterniond rotation(const Eigen::Quaterniond& q) const {
    return Eigen::Quaterniond(P * q.toRotationMatrix() * P.transpose());
  }
  Eigen::Vector3d scale(const Eigen::Vector3d& sc) const {
    return (P * sc.asDiagonal() * P.transpose()).diagonal();
  }
};

class AssimpConverter {
 public:
  AssimpConverter(const aiScene& scene, const std::string& file, const std::string& format, Diagnostics& diag,
                  const ReadOptions& options)
      : scene_(scene), file_(file), format_(format), diag_(diag), options_(options) {}

  [[noreturn]] void fail(const std::string& problem) const { throw InputError(file_ + ": " + problem); }
  [[noreturn]] void unsupported(const std::string& problem) const { throw UnsupportedError(file_ + ": " + problem); }

  template <class T>
  bool meta(const char* key, T& out) const {
    const aiMetadata* md = scene_.mMetaData;
    if (!md) return false;
    for (unsigned i = 0; i < md->mNumProperties; ++i) {
      if (std::strcmp(md->mKeys[i].C_Str(), key) != 0) continue;
      const aiMetadataEntry& e = md->mValues[i];
      switch (e.mType) {
        case AI_INT32: out = T(*static_cast<const std::int32_t*>(e.mData)); return true;
        case AI_UINT64: out = T(*static_cast<const std::uint64_t*>(e.mData)); return true;
        case AI_FLOAT: out = T(*static_cast<const float*>(e.mData)); return true;
        case AI_DOUBLE: out = T(*static_cast<const double*>(e.mData)); return true;
        default: return false;
      }
    }
    return false;
  }

  //! FBX: GlobalSettings through Assimp's metadata; Assimp applies none of it.
  void fbx_conversion(Asset& asset) {
    double unit = 1.0;  // centimetres per file unit
    if (meta("UnitScaleFactor", unit)) {
      if (!(unit > 0) || !std::isfinite(unit)) fail("GlobalSettings UnitScaleFactor " + std::to_string(unit) + " is not a positive number");
    }
    conv_.s = unit / 100.0;
    asset.declared_unit_metres = conv_.s;
    int up = 1, up_sign = 1, front = 2, front_sign = 1, coord = 0, coord_sign = 1;
    meta("UpAxis", up);
    meta("UpAxisSign", up_sign);
    meta("FrontAxis", front);
    meta("FrontAxisSign", front_sign);
    meta("CoordAxis", coord);
    meta("CoordAxisSign", coord_sign);
    for (int a : {up, front, coord})
      if (a < 0 || a > 2) fail("GlobalSettings axis " + std::to_string(a) + " is not 0, 1 or 2");
    if (up == front || up == coord || front == coord)
      fail("GlobalSettings UpAxis, FrontAxis and CoordAxis are not three different axes");
    up_sign = up_sign < 0 ? -1 : 1;
    front_sign = front_sign < 0 ? -1 : 1;
    coord_sign = coord_sign < 0 ? -1 : 1;
    asset.declared_up_axis = axis_name(up, up_sign);
    asset.declared_front_axis = axis_name(front, front_sign);
    // Rows: glTF's right, up and front in file coordinates.
    Eigen::Matrix3d P = Eigen::Matrix3d::Zero();
    P(0, coord) = coord_sign;
    P(1, up) = up_sign;
    P(2, front) = front_sign;
    if (P.determinant() < 0)
      unsupported("GlobalSettings declares a left-handed axis system (right " + axis_name(coord, coord_sign) +
                  ", up " + axis_name(up, up_sign) + ", front " + axis_name(front, front_sign) +
                  "); converting it to glTF would mirror the scene");
    conv_.P = P;
  }

  //! COLLADA: Assimp itself applies <unit meter> and <up_axis> (on the root
  //! node); record what the file declares, from its <asset> header.
  void collada_declaration(Asset& asset) {
    const std::string head = head_of(file_, 1 << 16);
    std::smatch m;
    static const std::regex kUnit(R"(<unit\b[^>]*\bmeter\s*=\s*["']([^"']+)["'])");
    static const std::regex kUp(R"(<up_axis>\s*([XYZ])_UP\s*</up_axis>)");
    asset.declared_unit_metres = 1.0;
    if (std::regex_search(head, m, kUnit)) {
      try {
        asset.declared_unit_metres = std::stod(m[1].str());
      } catch (const std::exception&) {
        fail("<unit meter=\"" + m[1].str() + "\"> is not a number");
      }
    }
    asset.declared_up_axis = "+Y";
    if (std::regex_search(head, m, kUp)) asset.declared_up_axis = "+" + m[1].str();
    asset.declared_front_axis = asset.declared_up_axis == "+Z" ? "-Y" : "+Z";
  }

  // -- nodes
  int add_node(const aiNode* src, int parent, Asset& asset) {
    const int index = int(asset.nodes.size());
    asset.nodes.emplace_back();
    Node node;
    node.name = src->mName.C_Str();
    node.parent = parent;
    const Eigen::Matrix4d M = conv_.C() * to_eigen(src->mTransformation) * conv_.C_inv();
    if (!M.allFinite()) fail("node '" + node.name + "' has a transform that is not finite");
    set_transform(node, M);
    by_name_[node.name].push_back(index);
    if (parent >= 0) asset.nodes[std::size_t(parent)].children.push_back(index);
    asset.nodes[std::size_t(index)] = std::move(node);
    // One dtx mesh per Assimp mesh reference; a node with several (one per
    // material) gets a child node for each but the first.
    for (unsigned k = 0; k < src->mNumMeshes; ++k) {
      int holder = index;
      if (k > 0) {
        holder = int(asset.nodes.size());
        Node child;
        child.name = asset.nodes[std::size_t(index)].name + "/" + scene_.mMeshes[src->mMeshes[k]]->mName.C_Str();
        child.parent = index;
        asset.nodes.push_back(std::move(child));
        asset.nodes[std::size_t(index)].children.push_back(holder);
      }
      mesh_refs_.push_back({src, k, holder});
    }
    for (unsigned c = 0; c < src->mNumChildren; ++c) add_node(src->mChildren[c], index, asset);
    return index;
  }

  //! TRS when the matrix is one (glTF animates TRS only), else the matrix.
  static void set_transform(Node& node, const Eigen::Matrix4d& M) {
    const Eigen::Matrix3d A = M.topLeftCorner<3, 3>();
    Eigen::Vector3d sc(A.col(0).norm(), A.col(1).norm(), A.col(2).norm());
    if (A.determinant() < 0) sc.x() = -sc.x();
    bool trs = (sc.array().abs() > 1e-300).all() && M.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1), 1e-12);
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    if (trs) {
      R = A * sc.cwiseInverse().asDiagonal();
      trs = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-6;
    }
    if (!trs) {
      node.matrix = M;
      return;
    }
    node.translation = M.topRightCorner<3, 1>();
    node.rotation = Eigen::Quaterniond(R).normalized();
    node.scale = sc;
  }

  int find_node(const std::string& name, const std::string& what) const {
    auto it = by_name_.find(name);
    if (it == by_name_.end()) fail(what + ": no node named '" + name + "'");
    if (it->second.size() > 1)
      unsupported(what + ": " + std::to_string(it->second.size()) + " nodes are named '" + name +
                  "'; Assimp links bones and animation channels by name, so which one is meant is ambiguous");
    return it->second.front();
  }

  std::vector<Eigen::Matrix4d> world(const Asset& asset) const {
    std::vector<Eigen::Matrix4d> W(asset.nodes.size());
    for (std::size_t i = 0; i < asset.nodes.size(); ++i) {  // parents precede children (depth-first)
      const Node& n = asset.nodes[i];
      W[i] = n.parent >= 0 ? Eigen::Matrix4d(W[std::size_t(n.parent)] * trs_matrix(n)) : trs_matrix(n);
    }
    return W;
  }

  // -- meshes
  void meshes(Asset& asset) {
    const std::vector<Eigen::Matrix4d> W = world(asset);
    std::size_t triangles = 0;
    for (const MeshRef& ref : mesh_refs_) {
      const aiMesh& src = *scene_.mMeshes[ref.node->mMeshes[ref.slot]];
      Node& node = asset.nodes[std::size_t(ref.holder)];
      const std::string what = "node '" + node.name + "' mesh '" + src.mName.C_Str() + "'";
      if (src.mNumVertices > options_.max_elements)
        fail(what + ": " + std::to_string(src.mNumVertices) + " vertices exceed the limit of " +
             std::to_string(options_.max_elements));
      Primitive prim;
      const Eigen::Index nv = Eigen::Index(src.mNumVertices);
      prim.position.resize(nv, 3);
      for (Eigen::Index v = 0; v < nv; ++v) {
        const aiVector3D& p = src.mVertices[v];
        prim.position.row(v) = conv_.point(Eigen::Vector3d(p.x, p.y, p.z)).transpose();
      }
      if (!prim.position.allFinite()) fail(what + ": vertex positions are not finite");
      prim.attributes.push_back("POSITION");
      if (src.mNormals) {
        prim.normal.resize(nv, 3);
        for (Eigen::Index v = 0; v < nv; ++v) {
          const aiVector3D& n = src.mNormals[v];
          prim.normal.row(v) = conv_.direction(Eigen::Vector3d(n.x, n.y, n.z)).transpose();
        }
        if (!prim.normal.allFinite()) prim.normal.resize(0, 3);
        else prim.attributes.push_back("NORMAL");
      }
      std::vector<std::array<int, 3>> tris;
      long other = 0;
      for (unsigned f = 0; f < src.mNumFaces; ++f) {
        const aiFace& face = src.mFaces[f];
        if (face.mNumIndices != 3) {
          ++other;
          continue;
        }
        std::array<int, 3> t{};
        for (int k = 0; k < 3; ++k) {
          if (face.mIndices[k] >= src.mNumVertices)
            fail(what + ": face " + std::to_string(f) + " index " + std::to_string(face.mIndices[k]) + " out of range");
          t[std::size_t(k)] = int(face.mIndices[k]);
        }
        tris.push_back(t);
      }
      if (other) diag_.warn(file_ + ": " + what + ": " + std::to_string(other) + " point or line faces skipped");
      prim.triangles.resize(Eigen::Index(tris.size()), 3);
      for (std::size_t f = 0; f < tris.size(); ++f)
        for (int k = 0; k < 3; ++k) prim.triangles(Eigen::Index(f), k) = tris[f][std::size_t(k)];
      triangles += tris.size();

      Mesh mesh;
      mesh.name = src.mName.C_Str();
      morph_targets(src, what, prim, mesh);
      const int mesh_index = int(asset.meshes.size());
      node.mesh = mesh_index;
      if (src.mNumBones > 0) skin(src, what, ref.holder, W[std::size_t(ref.holder)], prim, asset);
      mesh.primitives.push_back(std::move(prim));
      asset.meshes.push_back(std::move(mesh));
      mesh_of_[{ref.node, ref.slot}] = ref.holder;
    }
    if (triangles == 0) fail("no triangles in any mesh (" + std::to_string(scene_.mNumMeshes) + " meshes)");
  }

  void morph_targets(const aiMesh& src, const std::string& what, Primitive& prim, Mesh& mesh) {
    if (src.mNumAnimMeshes == 0) return;
    std::map<std::string, int> count;
    for (unsigned a = 0; a < src.mNumAnimMeshes; ++a) ++count[src.mAnimMeshes[a]->mName.C_Str()];
    for (const auto& [name, n] : count)
      if (n > 1)
        unsupported(what + ": blend-shape channel '" + name + "' has " + std::to_string(n) +
                    " shapes (in-between blend shapes); Assimp 5.2 gives them without their full weights, "
                    "so they cannot be played back faithfully");
    const Eigen::Index nv = prim.position.rows();
    for (unsigned a = 0; a < src.mNumAnimMeshes; ++a) {
      const aiAnimMesh& am = *src.mAnimMeshes[a];
      const std::string name = am.mName.C_Str();
      if (am.mNumVertices != src.mNumVertices || !am.mVertices)
        unsupported(what + ": blend shape '" + name + "' has " + std::to_string(am.mNumVertices) +
                    " vertices for the mesh's " + std::to_string(src.mNumVertices));
      MorphTarget t;
      t.name = name;
      t.position.resize(nv, 3);
      for (Eigen::Index v = 0; v < nv; ++v) {
        const aiVector3D& p = am.mVertices[v];
        t.position.row(v) = conv_.point(Eigen::Vector3d(p.x, p.y, p.z)).transpose() - prim.position.row(v);
      }
      if (!t.position.allFinite()) fail(what + ": blend shape '" + name + "' is not finite");
      if (am.mNormals && prim.normal.rows() == nv) {
        t.normal.resize(nv, 3);
        for (Eigen::Index v = 0; v < nv; ++v) {
          const aiVector3D& n = am.mNormals[v];
          t.normal.row(v) = conv_.direction(Eigen::Vector3d(n.x, n.y, n.z)).transpose() - prim.normal.row(v);
        }
        if (!t.normal.allFinite()) t.normal.resize(0, 3);
      }
      if (const auto [g, ch] = fbx_channel(src, name, what); ch) per_vertex_weights(src, am, *g, *ch, what, t);
      mesh.target_names.push_back(name);
      prim.targets.push_back(std::move(t));
    }
  }

  //! The file's channel behind an Assimp blend shape, where its FullWeights
  //! are not all 100 (the only case Assimp reads wrong); null otherwise.
  std::pair<const FbxBlendGeometry*, const FbxChannel*> fbx_channel(const aiMesh& src, const std::string& name,
                                                                    const std::string& what) {
    const FbxBlendGeometry* geometry = nullptr;
    const FbxChannel* channel = nullptr;
    for (const FbxBlendGeometry& g : fbx.blend_geometries) {
      if (g.name != src.mName.C_Str()) continue;
      for (const FbxChannel& c : g.channels) {
        if (c.name != name || std::all_of(c.full_weights.begin(), c.full_weights.end(), [](double w) { return w == 100.0; }))
          continue;
        if (channel)
          unsupported(what + ": blend-shape channel '" + name + "' has FullWeights other than 100 and " +
                      "several geometries named '" + g.name + "' have it, so which one Assimp read is ambiguous");
        geometry = &g, channel = &c;
      }
    }
    if (channel) weighted_.insert(channel);
    return {geometry, channel};
  }

  //! Blender writes a shape key's vertex-group weights as the channel's
  //! FullWeights, one per shape index (percent); Blender plays shape index j
  //! at DeformPercent/100 * FullWeights[j]/100 of its delta. The FBX SDK's
  //! FullWeights are one per in-between shape instead. Assimp 5.2 ignores
  //! both, so the shape is re-read from the file: each of Assimp's vertices
  //! is matched to its control point by position (Assimp copies them as
  //! floats), the match confirmed by Assimp's own delta there.
  void per_vertex_weights(const aiMesh& src, const aiAnimMesh& am, const FbxBlendGeometry& g, const FbxChannel& ch,
                          const std::string& what, MorphTarget& t) {
    const std::string cwhat = what + ": blend-shape channel '" + ch.name + "'";
    if (ch.shapes.size() != 1)
      unsupported(cwhat + " has " + std::to_string(ch.shapes.size()) + " shapes and FullWeights other than 100 "
                  "(in-between blend shapes); Assimp 5.2 ignores their full weights");
    const FbxShape& shape = ch.shapes[0];
    const std::size_t n = shape.indexes.size();
    if (ch.full_weights.size() != n || n < 2 || shape.deltas.size() != 3 * n)
      unsupported(cwhat + " has " + std::to_string(ch.full_weights.size()) + " FullWeights for a shape of " +
                  std::to_string(n) + " vertices, not 100; Assimp 5.2 ignores FullWeights, so the shape would "
                  "play back at the wrong strength");
    const std::vector<double>& P = g.points;
    const std::size_t np = P.size() / 3;
    // control point -> (unweighted, weighted) delta
    std::map<std::size_t, std::pair<Eigen::Vector3d, Eigen::Vector3d>> delta;
    for (std::size_t j = 0; j < n; ++j) {
      const double c = shape.indexes[j];
      if (!(c >= 0 && c < double(np)) || c != std::floor(c))
        fail(cwhat + ": shape index " + std::to_string(c) + " is not a control point (" + std::to_string(np) + ")");
      const Eigen::Vector3d d(shape.deltas[3 * j], shape.deltas[3 * j + 1], shape.deltas[3 * j + 2]);
      auto& [u, w] = delta.try_emplace(std::size_t(c), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()).first->second;
      u += d;
      w += ch.full_weights[j] / 100.0 * d;
    }
    std::map<std::array<float, 3>, std::vector<std::size_t>> at;
    for (std::size_t c = 0; c < np; ++c) at[{float(P[3 * c]), float(P[3 * c + 1]), float(P[3 * c + 2])}].push_back(c);
    for (unsigned v = 0; v < src.mNumVertices; ++v) {
      const aiVector3D& r = src.mVertices[v];
      const Eigen::Vector3d assimp(am.mVertices[v].x - r.x, am.mVertices[v].y - r.y, am.mVertices[v].z - r.z);
      auto it = at.find({r.x, r.y, r.z});
      if (it == at.end())
        unsupported(cwhat + ": vertex " + std::to_string(v) + " is at no control point of the file's geometry, so its "
                    "FullWeights (which Assimp 5.2 ignores) cannot be applied");
      std::optional<Eigen::Vector3d> chosen;
      for (std::size_t c : it->second) {
        auto d = delta.find(c);
        const Eigen::Vector3d u = d == delta.end() ? Eigen::Vector3d::Zero() : d->second.first;
        const Eigen::Vector3d w = d == delta.end() ? Eigen::Vector3d::Zero() : d->second.second;
        if ((u - assimp).norm() > 1e-5 * (1.0 + u.norm())) continue;  // not the control point Assimp used
        if (chosen && (*chosen - w).norm() > 1e-12 * (1.0 + w.norm()))
          unsupported(cwhat + ": vertex " + std::to_string(v) + " lies on several control points with different "
                      "FullWeights, so which one Assimp read is ambiguous");
        chosen = w;
      }
      if (!chosen)
        unsupported(cwhat + ": Assimp's shape at vertex " + std::to_string(v) + " is not the file's, so its "
                    "FullWeights (which Assimp 5.2 ignores) cannot be applied");
      t.position.row(v) = conv_.point(*chosen).transpose();
    }
    t.normal.resize(0, 3);  // re-derived by the writer from the shape
  }

  // Skinned vertices are stored in world space at bind (W v) with inverse bind
  // matrices offset W^-1, so that skinning at bind reproduces them wherever
  // the mesh node sits (glTF ignores a skinned node's own transform).
  void skin(const aiMesh& src, const std::string& what, int holder, const Eigen::Matrix4d& W, Primitive& prim,
            Asset& asset) {
    const Eigen::Index nv = prim.position.rows();
    if (!(std::abs(W.topLeftCorner<3, 3>().determinant()) > 1e-300))
      unsupported(what + ": the skinned mesh's node has a singular world transform");
    const Eigen::Matrix4d W_inv = W.inverse();
    for (Eigen::Index v = 0; v < nv; ++v)
      prim.position.row(v) = (W.topLeftCorner<3, 3>() * prim.position.row(v).transpose() + W.topRightCorner<3, 1>()).transpose();
    const Eigen::Matrix3d N = W_inv.topLeftCorner<3, 3>().transpose();
    for (Eigen::Index v = 0; v < prim.normal.rows(); ++v) {
      Eigen::Vector3d n = N * prim.normal.row(v).transpose();
      if (n.norm() > 0) n.normalize();
      prim.normal.row(v) = n.transpose();
    }
    for (MorphTarget& t : prim.targets) {
      t.position = (t.position * W.topLeftCorner<3, 3>().transpose()).eval();
      t.normal.resize(0, 3);  // re-derived by the writer from the shapes
    }

    Skin skin;
    skin.name = std::string(src.mName.C_Str()) + " skin";
    std::vector<std::vector<std::pair<int, double>>> influences(static_cast<std::size_t>(nv));
    for (unsigned b = 0; b < src.mNumBones; ++b) {
      const aiBone& bone = *src.mBones[b];
      const int joint = find_node(bone.mName.C_Str(), what + " bone " + std::to_string(b));
      skin.joints.push_back(joint);
      const Eigen::Matrix4d offset = conv_.C() * to_eigen(bone.mOffsetMatrix) * conv_.C_inv();
      if (!offset.allFinite()) fail(what + ": bone '" + std::string(bone.mName.C_Str()) + "' offset matrix is not finite");
      skin.inverse_bind_matrices.push_back(offset * W_inv);
      for (unsigned w = 0; w < bone.mNumWeights; ++w) {
        const aiVertexWeight& vw = bone.mWeights[w];
        if (vw.mVertexId >= src.mNumVertices)
          fail(what + ": bone '" + std::string(bone.mName.C_Str()) + "' weights vertex " +
               std::to_string(vw.mVertexId) + " of " + std::to_string(src.mNumVertices));
        if (!std::isfinite(vw.mWeight)) fail(what + ": bone '" + std::string(bone.mName.C_Str()) + "' weight is not finite");
        if (vw.mWeight > 0) influences[vw.mVertexId].push_back({int(b), double(vw.mWeight)});
      }
    }
    std::size_t most = 1;
    for (const auto& inf : influences) most = std::max(most, inf.size());
    const Eigen::Index cols = Eigen::Index(4 * ((most + 3) / 4));
    prim.joints.setZero(nv, cols);
    prim.weights.setZero(nv, cols);
    long unweighted = 0, off = 0;
    for (Eigen::Index v = 0; v < nv; ++v) {
      auto& inf = influences[std::size_t(v)];
      std::sort(inf.begin(), inf.end(), [](auto& a, auto& b) { return a.second > b.second; });
      double sum = 0;
      for (const auto& [j, w] : inf) sum += w;
      if (inf.empty() || !(sum > 0)) {
        ++unweighted;
        prim.weights(v, 0) = 1.0;
        continue;
      }
      if (std::abs(sum - 1.0) > 1e-4) ++off;
      for (std::size_t k = 0; k < inf.size(); ++k) {
        prim.joints(v, Eigen::Index(k)) = inf[k].first;
        prim.weights(v, Eigen::Index(k)) = inf[k].second / sum;
      }
    }
    if (unweighted || off)
      diag_.warn(file_ + ": " + what + ": skin weights of " + std::to_string(unweighted + off) + " of " +
                 std::to_string(nv) + " vertices did not sum to 1" +
                 (unweighted ? " (" + std::to_string(unweighted) + " unweighted, bound to the first bone)" : "") +
                 "; renormalized");
    for (Eigen::Index c = 0; c < cols; c += 4)
      prim.attributes.push_back("JOINTS_" + std::to_string(c / 4)), prim.attributes.push_back("WEIGHTS_" + std::to_string(c / 4));
    std::sort(prim.attributes.begin(), prim.attributes.end());
    asset.nodes[std::size_t(holder)].skin = int(asset.skins.size());
    asset.skins.push_back(std::move(skin));
  }

  //! A channel whose FullWeights matter but that no Assimp blend shape was
  //! matched to would play back wrong: refused.
  void check_full_weights() const {
    for (const FbxBlendGeometry& g : fbx.blend_geometries)
      for (const FbxChannel& c : g.channels)
        if (!weighted_.count(&c) &&
            !std::all_of(c.full_weights.begin(), c.full_weights.end(), [](double w) { return w == 100.0; }))
          unsupported("geometry '" + g.name + "' blend-shape channel '" + c.name +
                      "' has FullWeights other than 100 and Assimp 5.2 gave no blend shape that could be matched to "
                      "it, so it would play back at the wrong strength");
  }

  // -- animations
  FbxFacts fbx;  //!< what Assimp drops: take starts, inherit types

  template <class Key, class F>
  Channel keys(int node, AnimPath path, const Key* k, unsigned n, double tps, int cols, F value,
               const std::string& what) const {
    Channel c;
    c.node = node;
    c.path = path;
    c.interpolation = Interpolation::Linear;
    std::vector<Eigen::VectorXd> rows;
    for (unsigned i = 0; i < n; ++i) {
      const double t = k[i].mTime / tps + start_;
      if (!std::isfinite(t)) fail(what + ": key time is not finite");
      if (!c.input.empty() && !(t > c.input.back())) continue;  // Assimp repeats keys at shared times
      c.input.push_back(t);
      rows.push_back(value(k[i]));
      if (!rows.back().allFinite()) fail(what + ": key " + std::to_string(i) + " is not finite");
    }
    c.output.resize(Eigen::Index(rows.size()), cols);
    for (std::size_t r = 0; r < rows.size(); ++r) c.output.row(Eigen::Index(r)) = rows[r].transpose();
    return c;
  }

  void animations(Asset& asset) {
    for (unsigned a = 0; a < scene_.mNumAnimations; ++a) {
      const aiAnimation& src = *scene_.mAnimations[a];
      Animation anim;
      anim.name = src.mName.C_Str();
      const std::string awhat = "animation " + std::to_string(a) + " '" + anim.name + "'";
      double tps = src.mTicksPerSecond;
      if (!(tps > 0) || !std::isfinite(tps)) {
        diag_.warn(file_ + ": " + awhat + ": no ticks per second given; key times read as seconds");
        tps = 1.0;
      }
      auto st = fbx.take_starts.find(anim.name);
      start_ = st != fbx.take_starts.end() ? st->second : 0.0;
      if (src.mNumMeshChannels > 0)
        unsupported(awhat + ": vertex (mesh) animation channels are not supported, only node and blend-shape weight animation");
      for (unsigned c = 0; c < src.mNumChannels; ++c) {
        const aiNodeAnim& ch = *src.mChannels[c];
        const std::string what = awhat + " channel for node '" + std::string(ch.mNodeName.C_Str()) + "'";
        const int node = find_node(ch.mNodeName.C_Str(), what);
        if (asset.nodes[std::size_t(node)].matrix)
          unsupported(what + ": the node's transform has shear, which glTF cannot animate");
        if (ch.mNumPositionKeys)
          anim.channels.push_back(keys(node, AnimPath::Translation, ch.mPositionKeys, ch.mNumPositionKeys, tps, 3,
                                       [&](const aiVectorKey& k) -> Eigen::VectorXd {
                                         return conv_.point(Eigen::Vector3d(k.mValue.x, k.mValue.y, k.mValue.z));
                                       }, what));
        if (ch.mNumRotationKeys)
          anim.channels.push_back(keys(node, AnimPath::Rotation, ch.mRotationKeys, ch.mNumRotationKeys, tps, 4,
                                       [&](const aiQuatKey& k) -> Eigen::VectorXd {
                                         const Eigen::Quaterniond q = conv_.rotation(
                                             Eigen::Quaterniond(k.mValue.w, k.mValue.x, k.mValue.y, k.mValue.z).normalized());
                                         return Eigen::Vector4d(q.x(), q.y(), q.z(), q.w());
                                       }, what));
        if (ch.mNumScalingKeys)
          anim.channels.push_back(keys(node, AnimPath::Scale, ch.mScalingKeys, ch.mNumScalingKeys, tps, 3,
                                       [&](const aiVectorKey& k) -> Eigen::VectorXd {
                                         return conv_.scale(Eigen::Vector3d(k.mValue.x, k.mValue.y, k.mValue.z));
                                       }, what));
      }
      for (unsigned c = 0; c < src.mNumMorphMeshChannels; ++c) anim.channels.push_back(weights(src, c, tps, awhat, asset));
      if (const std::string why = scale_inheritance_gap(anim, asset); !why.empty()) {
        diag_.warn(file_ + ": " + awhat + " skipped: " + why);
        continue;
      }
      asset.animations.push_back(std::move(anim));
    }
  }

  //! Assimp composes every node as parent * child (FBX InheritType RSrs); a
  //! child that does not inherit its parent's scale (InheritType Rrs: Maya's
  //! segment scale compensation) under a parent this clip scales would move
  //! wrongly, so the clip is refused with the nodes named.
  std::string scale_inheritance_gap(const Animation& anim, const Asset& asset) const {
    for (const Channel& c : anim.channels) {
      if (c.path != AnimPath::Scale || ((c.output.array() - 1.0).abs() < 1e-6).all()) continue;
      for (int child : asset.nodes[std::size_t(c.node)].children) {
        auto it = fbx.inherit_type.find(asset.nodes[std::size_t(child)].name);
        if (it != fbx.inherit_type.end() && it->second == 2)
          return "it scales node '" + asset.nodes[std::size_t(c.node)].name + "', whose child '" +
                 asset.nodes[std::size_t(child)].name +
                 "' does not inherit that scale (FBX InheritType Rrs, Maya's segment scale compensation); "
                 "Assimp 5.2 ignores the inherit type, so the clip's motion would be wrong";
      }
    }
    return {};
  }

  //! A blend-shape weight track: Assimp names it "<node>*<mesh slot>" (FBX)
  //! or "<node>" (COLLADA); each key lists (target, weight) pairs.
  Channel weights(const aiAnimation& src, unsigned c, double tps, const std::string& awhat, const Asset& asset) {
    const aiMeshMorphAnim& ch = *src.mMorphMeshChannels[c];
    const std::string name = ch.mName.C_Str();
    const std::string what = awhat + " blend-shape weights '" + name + "'";
    std::string node_name = name;
    unsigned slot = 0;
    if (!by_name_.count(name)) {
      const auto star = name.rfind('*');
      if (star != std::string::npos) {
        node_name = name.substr(0, star);
        try {
          slot = unsigned(std::stoul(name.substr(star + 1)));
        } catch (const std::exception&) {
          fail(what + ": cannot tell which mesh it animates");
        }
      }
    }
    find_node(node_name, what);
    const aiNode* an = scene_.mRootNode->FindNode(node_name.c_str());
    auto it = an ? mesh_of_.find({an, slot}) : mesh_of_.end();
    if (it == mesh_of_.end()) fail(what + ": node '" + node_name + "' has no mesh " + std::to_string(slot));
    const int node = it->second;
    const Mesh& mesh = asset.meshes[std::size_t(asset.nodes[std::size_t(node)].mesh)];
    const int nt = int(mesh.primitives[0].targets.size());
    if (nt == 0) fail(what + ": node '" + node_name + "' has no blend shapes");
    return keys(node, AnimPath::Weights, ch.mKeys, ch.mNumKeys, tps, nt,
                [&](const aiMeshMorphKey& k) -> Eigen::VectorXd {
                  Eigen::VectorXd w = Eigen::VectorXd::Zero(nt);
                  for (unsigned i = 0; i < k.mNumValuesAndWeights; ++i) {
                    if (k.mValues[i] >= unsigned(nt))
                      unsupported(what + ": a key weights blend shape " + std::to_string(k.mValues[i]) + " of " +
                                  std::to_string(nt));
                    w(k.mValues[i]) = k.mWeights[i];
                  }
                  return w;
                }, what);
  }

 private:
  struct MeshRef {
    const aiNode* node;
    unsigned slot;
    int holder;
  };
  const aiScene& scene_;
  const std::string& file_;
  const std::string& format_;
  Diagnostics& diag_;
  const ReadOptions& options_;
  Conversion conv_;
  double start_ = 0;  // the animation being read: its take's start, seconds
  std::map<std::string, std::vector<int>> by_name_;
  std::vector<MeshRef> mesh_refs_;
  std::map<std::pair<const aiNode*, unsigned>, int> mesh_of_;
  std::set<const FbxChannel*> weighted_;  // channels with FullWeights that a mesh's blend shape took

 public:
  bool collada() const { return format_ == "dae"; }
};

}  // namespace

Asset read_assimp(const std::string& path, const std::string& ext, Diagnostics& diag, const ReadOptions& options) {
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw InputError(path + ": cannot open file");
  }
  if (ext == "fbx") {
    const int version = fbx_version(head_of(path, 1 << 14));
    if (version > 0 && version < kOldestFbx)
      throw UnsupportedError(path + ": FBX version " + std::to_string(version) + "; Assimp 5.2 reads FBX " +
                             std::to_string(kOldestFbx) + " (FBX 2011) and later; re-export the file as FBX 2011 or newer");
  }
  Assimp::Importer importer;
  importer.SetPropertyBool(AI_CONFIG_IMPORT_FBX_PRESERVE_PIVOTS, false);  // one node per FBX model where Assimp can
  importer.SetPropertyBool(AI_CONFIG_IMPORT_FBX_READ_CAMERAS, false);
  importer.SetPropertyBool(AI_CONFIG_IMPORT_FBX_READ_LIGHTS, false);
  importer.SetPropertyBool(AI_CONFIG_IMPORT_FBX_READ_TEXTURES, false);
  const aiScene* scene = importer.ReadFile(path, aiProcess_Triangulate | aiProcess_SortByPType | aiProcess_ValidateDataStructure);
  if (!scene || !scene->mRootNode) throw InputError(path + ": " + std::string(importer.GetErrorString()));
  if (scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE)
    throw InputError(path + ": Assimp read an incomplete scene (no meshes)");

  Asset asset;
  asset.path = path;
  asset.format = ext;
  AssimpConverter conv(*scene, path, ext, diag, options);
  if (ext == "fbx") conv.fbx_conversion(asset), conv.fbx = fbx_facts(path);
  else conv.collada_declaration(asset);
  conv.add_node(scene->mRootNode, -1, asset);
  asset.roots = {0};
  conv.meshes(asset);
  if (ext == "fbx") conv.check_full_weights();
  conv.animations(asset);
  return asset;
}

}  // namespace dtx
