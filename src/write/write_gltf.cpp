#include "dtx/write.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <optional>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "dtx/atomic_file.h"
#include "dtx/error.h"
#include "dtx/version.h"
#include "read/gltf_document.h"
#include "write/accessor_io.h"
#include "write/basis.h"
#include "write/buffer_builder.h"
#include "write/check_finite.h"
#include "write/morph_normals.h"

namespace dtx {

namespace {

namespace fs = std::filesystem;
using Eigen::Index;

Eigen::Matrix4d node_local(const tinygltf::Node& n) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  if (n.matrix.size() == 16) {
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) M(r, c) = n.matrix[c * 4 + r];
    return M;
  }
  Eigen::Affine3d a = Eigen::Affine3d::Identity();
  if (n.translation.size() == 3) a.translate(Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]));
  if (n.rotation.size() == 4)
    a.rotate(Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]).normalized());
  if (n.scale.size() == 3) a.scale(Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]));
  return a.matrix();
}

std::vector<int> parents_of(const tinygltf::Model& m) {
  std::vector<int> parent(m.nodes.size(), -1);
  for (std::size_t i = 0; i < m.nodes.size(); ++i)
    for (int c : m.nodes[i].children)
      if (c >= 0 && c < int(m.nodes.size())) parent[c] = int(i);
  return parent;
}

std::vector<Eigen::Matrix4d> world_transforms(const tinygltf::Model& m) {
  const std::vector<int> parent = parents_of(m);
  std::vector<Eigen::Matrix4d> world(m.nodes.size());
  std::vector<int> state(m.nodes.size(), 0);
  std::function<const Eigen::Matrix4d&(int)> get = [&](int i) -> const Eigen::Matrix4d& {
    if (state[i] == 2) return world[i];
    if (state[i] == 1) throw InputError("node hierarchy has a cycle through node " + std::to_string(i));
    state[i] = 1;
    world[i] = parent[i] >= 0 ? Eigen::Matrix4d(get(parent[i]) * node_local(m.nodes[i])) : node_local(m.nodes[i]);
    state[i] = 2;
    return world[i];
  };
  for (std::size_t i = 0; i < m.nodes.size(); ++i) get(int(i));
  return world;
}

void set_trs(tinygltf::Node& n, const Eigen::Matrix4d& M) {
  Eigen::Matrix3d L = M.topLeftCorner<3, 3>();
  Eigen::Vector3d s(L.col(0).norm(), L.col(1).norm(), L.col(2).norm());
  if (L.determinant() < 0) s(0) = -s(0);
  Eigen::Matrix3d R = L;
  for (int c = 0; c < 3; ++c)
    if (s(c) != 0) R.col(c) /= s(c);
  Eigen::Quaterniond q(R);
  q.normalize();
  n.matrix.clear();
  n.translation = {M(0, 3), M(1, 3), M(2, 3)};
  n.rotation = {q.x(), q.y(), q.z(), q.w()};
  n.scale = {s(0), s(1), s(2)};
}

// A glTF model from a static mesh asset: one primitive per Asset primitive,
// POSITION, NORMAL (as read, or area-weighted), indices, a default material.
tinygltf::Model model_from_static(const Asset& a) {
  tinygltf::Model m;
  m.asset.version = "2.0";
  m.buffers.resize(1);
  BufferBuilder bb(m);
  tinygltf::Material mat;
  mat.name = "default";
  mat.pbrMetallicRoughness.baseColorFactor = {0.8, 0.8, 0.8, 1.0};
  mat.pbrMetallicRoughness.metallicFactor = 0.0;
  mat.pbrMetallicRoughness.roughnessFactor = 0.8;
  m.materials.push_back(mat);
  for (const Mesh& mesh : a.meshes) {
    tinygltf::Mesh gm;
    gm.name = mesh.name;
    for (const Primitive& p : mesh.primitives) {
      tinygltf::Primitive gp;
      gp.mode = TINYGLTF_MODE_TRIANGLES;
      gp.material = 0;
      gp.attributes["POSITION"] = bb.add_floats(p.position, TINYGLTF_TYPE_VEC3, TINYGLTF_TARGET_ARRAY_BUFFER, true);
      Eigen::MatrixX3d N = p.normal.rows() == p.position.rows() ? Eigen::MatrixX3d(p.normal)
                                                                 : vertex_normals(TriMesh{p.position, p.triangles});
      for (Index i = 0; i < N.rows(); ++i) {
        double l = N.row(i).norm();
        if (l > 0 && std::isfinite(l)) N.row(i) /= l;
        else N.row(i) = Eigen::RowVector3d(0, 1, 0);
      }
      gp.attributes["NORMAL"] = bb.add_floats(N, TINYGLTF_TYPE_VEC3, TINYGLTF_TARGET_ARRAY_BUFFER, false);
      std::vector<unsigned char> idx(std::size_t(p.triangles.size()) * 4);
      for (Index f = 0; f < p.triangles.rows(); ++f)
        for (int c = 0; c < 3; ++c) {
          uint32_t v = uint32_t(p.triangles(f, c));
          std::memcpy(idx.data() + (f * 3 + c) * 4, &v, 4);
        }
      gp.indices = bb.add_accessor(idx, std::size_t(p.triangles.size()), TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT,
                                   TINYGLTF_TYPE_SCALAR, false, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
      gm.primitives.push_back(gp);
    }
    m.meshes.push_back(gm);
  }
  for (const Node& n : a.nodes) {
    tinygltf::Node gn;
    gn.name = n.name;
    gn.mesh = n.mesh;
    gn.children = n.children;
    if (n.matrix) {
      gn.matrix.resize(16);
      for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) gn.matrix[c * 4 + r] = (*n.matrix)(r, c);
    } else {
      if (!n.translation.isZero()) gn.translation = {n.translation.x(), n.translation.y(), n.translation.z()};
      if (!n.rotation.coeffs().isApprox(Eigen::Quaterniond::Identity().coeffs()))
        gn.rotation = {n.rotation.x(), n.rotation.y(), n.rotation.z(), n.rotation.w()};
      if (!n.scale.isOnes()) gn.scale = {n.scale.x(), n.scale.y(), n.scale.z()};
    }
    m.nodes.push_back(gn);
  }
  tinygltf::Scene scene;
  scene.nodes = a.roots;
  if (scene.nodes.empty())
    for (std::size_t i = 0; i < a.nodes.size(); ++i)
      if (a.nodes[i].parent < 0) scene.nodes.push_back(int(i));
  m.scenes.push_back(scene);
  m.defaultScene = 0;
  m.buffers[0].data = std::move(bb.data());
  return m;
}

bool starts_with(const std::string& s, const char* p) { return s.rfind(p, 0) == 0; }

// Normalized int8 holds deltas in [-1, 1], but a direction turning by more
// than 60 degrees has larger components. Renderers normalize morphed normals
// and tangents, so each row may instead move the base b to lambda * (b + d):
// the same direction at full weight. lambda = 1 where that fits, else the
// largest lambda in (0, 1) that brings every component into range.
Eigen::MatrixX3d fit_unit_range(const Eigen::MatrixXd& base, const Eigen::MatrixX3d& delta) {
  Eigen::MatrixX3d out = delta;
  for (Index v = 0; v < delta.rows(); ++v) {
    if (delta.row(v).cwiseAbs().maxCoeff() <= 1.0) continue;
    const Eigen::Vector3d b = base.row(v).head<3>().transpose();
    const Eigen::Vector3d t = b + delta.row(v).transpose();
    double lambda = 1.0;
    for (int c = 0; c < 3; ++c) {
      if (t(c) > 0) lambda = std::min(lambda, (1.0 + b(c)) / t(c));
      else if (t(c) < 0) lambda = std::min(lambda, (1.0 - b(c)) / -t(c));
    }
    lambda = std::max(lambda * (1.0 - 1e-9), 0.05);  // below 0.05 the direction is too coarse; clamp instead
    out.row(v) = (lambda * t - b).transpose().cwiseMax(-1.0).cwiseMin(1.0);
  }
  return out;
}

const char* interpolation_name(Interpolation i) {
  switch (i) {
    case Interpolation::Step: return "STEP";
    case Interpolation::CubicSpline: return "CUBICSPLINE";
    default: return "LINEAR";
  }
}

// One retargeted primitive placed by one output node.
struct Placed {
  int instance = -1;
  Eigen::Matrix3d Ainv = Eigen::Matrix3d::Identity();  // inverse linear part of the placement
  Eigen::Vector3d t = Eigen::Vector3d::Zero();          // translation of the placement
  Eigen::Matrix3d A = Eigen::Matrix3d::Identity();
  Eigen::MatrixXd position, normal, tangent;  // stored base attributes (local), normal/tangent may be empty
};

// The deltas of one morph target, rows in SceneMesh vertex order, each row in
// its instance's local space (before any quantization scale).
struct TargetDeltas {
  Eigen::MatrixX3d position, normal, tangent;  // normal/tangent: empty rows when unused
};

struct WeightsTrack {
  std::string name;
  Interpolation interpolation = Interpolation::Linear;
  std::vector<double> times;
  Eigen::MatrixXd values;  // rows: keys (x3 for CUBICSPLINE), cols: targets
};

struct Built {
  tinygltf::Model model;
  WriteStats stats;
};

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower((unsigned char)c));
  return s;
}

Built build(const Asset& target, const SceneMesh& sm, const OutputContent& content, const WriteOptions& opt,
            Diagnostics& diag, bool warn) {
  const std::string file = target.path.empty() ? std::string("write_gltf") : target.path;
  tinygltf::Model static_model;
  const tinygltf::Model* in_ptr = nullptr;
  std::string base_dir;
  if (target.document) {
    in_ptr = &target.document->model;
    base_dir = target.document->base_dir;
  } else {
    static_model = model_from_static(target);
    in_ptr = &static_model;
  }
  const tinygltf::Model& in = *in_ptr;
  const bool frames_mode = opt.mode == WriteOptions::Mode::Frames;

  // -- check the inputs
  const Index V = sm.mesh.V.rows();
  if (sm.instances.empty()) throw UsageError(file + ": write_gltf: the target mesh selects no primitive");
  for (const Instance& inst : sm.instances) {
    if (inst.node < 0 || inst.node >= int(in.nodes.size()) || in.nodes[inst.node].mesh != inst.mesh ||
        inst.mesh < 0 || inst.mesh >= int(in.meshes.size()) || inst.primitive < 0 ||
        inst.primitive >= int(in.meshes[inst.mesh].primitives.size()))
      throw UsageError(file + ": write_gltf: instance (node " + std::to_string(inst.node) + ", mesh " +
                       std::to_string(inst.mesh) + ", primitive " + std::to_string(inst.primitive) +
                       ") does not match the document");
    const auto& prim = in.meshes[inst.mesh].primitives[inst.primitive];
    auto it = prim.attributes.find("POSITION");
    if (it == prim.attributes.end() || int(in.accessors.at(it->second).count) != inst.vertex_count ||
        inst.first_vertex + inst.vertex_count > V)
      throw UsageError(file + ": write_gltf: mesh " + std::to_string(inst.mesh) + " primitive " +
                       std::to_string(inst.primitive) + " vertex count does not match the scene mesh");
  }
  if (opt.max_error < 0 || !std::isfinite(opt.max_error)) throw UsageError("write_gltf: max_error must be >= 0");

  std::vector<const Points*> shapes;
  std::vector<std::string> names;
  std::vector<WeightsTrack> tracks;
  auto check_times = [&](const std::vector<double>& t, const std::string& what) {
    for (std::size_t i = 0; i < t.size(); ++i) {
      if (!std::isfinite(t[i]) || (i > 0 && !(float(t[i]) > float(t[i - 1]))))
        throw UsageError("write_gltf: " + what + ": key times must be finite and strictly increasing "
                         "(also in single precision)");
    }
  };
  if (frames_mode) {
    if (opt.interpolation == Interpolation::CubicSpline)
      throw UsageError("write_gltf: frames mode plays frames with LINEAR or STEP interpolation, not CUBICSPLINE");
    if (content.clips.empty()) throw UsageError("write_gltf: frames mode needs at least one clip");
    for (const OutputClip& c : content.clips) {
      if (c.frames.empty() || c.frames.size() != c.times.size())
        throw UsageError("write_gltf: clip '" + c.name + "' has " + std::to_string(c.frames.size()) +
                         " frames and " + std::to_string(c.times.size()) + " times");
      check_times(c.times, "clip '" + c.name + "'");
      for (std::size_t i = 0; i < c.frames.size(); ++i) {
        if (c.frames[i].rows() != V)
          throw UsageError("write_gltf: clip '" + c.name + "' frame " + std::to_string(i) + " has " +
                           std::to_string(c.frames[i].rows()) + " vertices, the target mesh " + std::to_string(V));
        if (!c.frames[i].allFinite())
          throw UsageError("write_gltf: clip '" + c.name + "' frame " + std::to_string(i) + " is not finite");
        shapes.push_back(&c.frames[i]);
        names.push_back(c.name + "/" + std::to_string(i));
      }
    }
  } else {
    if (content.targets.empty()) throw UsageError("write_gltf: targets mode needs at least one target");
    for (const OutputTarget& t : content.targets) {
      if (t.shape.rows() != V)
        throw UsageError("write_gltf: target '" + t.name + "' has " + std::to_string(t.shape.rows()) +
                         " vertices, the target mesh " + std::to_string(V));
      if (!t.shape.allFinite()) throw UsageError("write_gltf: target '" + t.name + "' is not finite");
      shapes.push_back(&t.shape);
      names.push_back(t.name);
    }
    const Index T = Index(content.targets.size());
    for (const Animation& a : content.animations) {
      const Channel* ch = nullptr;
      for (const Channel& c : a.channels)
        if (c.path == AnimPath::Weights) { ch = &c; break; }
      if (!ch) continue;
      const Index keys = Index(ch->input.size()) * (ch->interpolation == Interpolation::CubicSpline ? 3 : 1);
      if (ch->input.empty() || ch->output.rows() != keys || ch->output.cols() != T)
        throw UsageError("write_gltf: weights animation '" + a.name + "' has " + std::to_string(ch->output.rows()) +
                         " by " + std::to_string(ch->output.cols()) + " values for " +
                         std::to_string(ch->input.size()) + " keys and " + std::to_string(T) + " targets");
      check_times(ch->input, "animation '" + a.name + "'");
      tracks.push_back({a.name, ch->interpolation, ch->input, ch->output});
    }
    if (opt.max_error > 0 && warn) diag.warn("write_gltf: max_error applies to frames mode only; ignored");
  }
  if (!content.default_weights.empty() && content.default_weights.size() != shapes.size())
    throw UsageError("write_gltf: " + std::to_string(content.default_weights.size()) + " default weights for " +
                     std::to_string(shapes.size()) + " targets");

  const double diag_len = bbox_diagonal(sm.mesh.V);
  const double zero_tol = opt.zero_tolerance * diag_len;

  // -- placement of every instance and its stored base attributes
  const std::vector<Eigen::Matrix4d> world = world_transforms(in);
  std::vector<Placed> placed(sm.instances.size());
  bool any_normals = false, any_tangents = false;
  Eigen::MatrixX3d rest_normals = Eigen::MatrixX3d::Zero(V, 3);
  for (std::size_t i = 0; i < sm.instances.size(); ++i) {
    const Instance& inst = sm.instances[i];
    Placed& p = placed[i];
    p.instance = int(i);
    if (!inst.skinned) {
      p.A = world[inst.node].topLeftCorner<3, 3>();
      p.t = world[inst.node].topRightCorner<3, 1>();
      if (!(std::abs(p.A.determinant()) > 1e-300))
        throw UnsupportedError(file + ": node " + std::to_string(inst.node) +
                               " has a singular world transform; its mesh cannot carry morph targets");
      p.Ainv = p.A.inverse();
    }
    const auto& prim = in.meshes[inst.mesh].primitives[inst.primitive];
    p.position = accessor_values(in, prim.attributes.at("POSITION"), file);
    if (auto it = prim.attributes.find("NORMAL"); it != prim.attributes.end()) {
      p.normal = accessor_values(in, it->second, file);
      any_normals = true;
      const Eigen::Matrix3d Nm = p.Ainv.transpose();
      for (int v = 0; v < inst.vertex_count; ++v) {
        Eigen::Vector3d n = Nm * p.normal.row(v).transpose().head<3>();
        if (n.norm() > 0) rest_normals.row(inst.first_vertex + v) = n.normalized();
      }
      if (auto tt = prim.attributes.find("TANGENT"); tt != prim.attributes.end()) {
        p.tangent = accessor_values(in, tt->second, file);
        any_tangents = true;
      }
    }
  }

  // -- per-target deltas (Sumner's frames back in each primitive's local space)
  std::optional<NormalRotator> rotator;
  if (any_normals) rotator.emplace(sm.mesh, rest_normals, 1e-6 * diag_len);
  auto deltas_of = [&](const Points& shape) {
    TargetDeltas d;
    d.position.setZero(V, 3);
    if (any_normals) d.normal.setZero(V, 3);
    if (any_tangents) d.tangent.setZero(V, 3);
    std::vector<Eigen::Quaterniond> R;
    if (rotator) R = rotator->rotations(shape);
    for (const Placed& p : placed) {
      const Instance& inst = sm.instances[p.instance];
      for (int v = 0; v < inst.vertex_count; ++v) {
        const Index g = inst.first_vertex + v;
        if ((shape.row(g) - sm.mesh.V.row(g)).cwiseAbs().maxCoeff() > zero_tol)
          d.position.row(g) = (p.Ainv * (shape.row(g).transpose() - p.t)).transpose() - p.position.row(v);
        if (p.normal.rows()) {
          const Eigen::Vector3d n0 = p.normal.row(v).transpose().head<3>();
          const Eigen::Vector3d nw = rest_normals.row(g).transpose();
          if (nw.squaredNorm() > 0 && !R[g].coeffs().isApprox(Eigen::Quaterniond::Identity().coeffs(), 1e-12)) {
            Eigen::Vector3d n1 = p.A.transpose() * (R[g] * nw);
            n1 = n1.normalized() * n0.norm();
            d.normal.row(g) = (n1 - n0).transpose();
            if (p.tangent.rows()) {
              const Eigen::Vector3d t0 = p.tangent.row(v).transpose().head<3>();
              Eigen::Vector3d t1 = p.Ainv * (R[g] * (p.A * t0));
              if (t1.norm() > 0) t1 = t1.normalized() * t0.norm();
              d.tangent.row(g) = (t1 - t0).transpose();
            }
          }
        }
      }
    }
    return d;
  };

  std::vector<TargetDeltas> deltas;
  deltas.reserve(shapes.size());
  for (std::size_t s = 0; s < shapes.size(); ++s) {
    Diagnostics::check_interrupt();
    deltas.push_back(deltas_of(*shapes[s]));
    diag.progress("write targets", long(s + 1), long(shapes.size()));
  }

  WriteStats stats;
  Eigen::MatrixXd coefficients;  // frames by targets (basis); empty: one target per frame
  if (frames_mode && opt.max_error > 0) {
    const Index F = Index(shapes.size());
    Eigen::MatrixXd D(3 * V, F);
    for (Index f = 0; f < F; ++f) {
      const Points d = *shapes[f] - sm.mesh.V;
      for (Index v = 0; v < V; ++v) D.block(3 * v, f, 3, 1) = d.row(v).transpose();
    }
    const DeltaBasis basis = fit_basis(D, opt.max_error * diag_len);
    const Index k = basis.vectors.cols();
    if (k >= F) {
      if (warn)
        diag.warn("write_gltf: max_error " + std::to_string(opt.max_error) + ": no basis smaller than the " +
                  std::to_string(F) + " frames meets it (" + std::to_string(F - 1) + " vectors: " +
                  std::to_string(basis.errors.size() >= std::size_t(F - 1) && F > 1
                                     ? basis.errors[std::size_t(F - 2)] / diag_len
                                     : 0.0) +
                  " of the bbox diagonal); writing one target per frame");
    } else {
    coefficients = basis.coefficients;
    // normals/tangents: least-squares combination of the per-frame deltas
    // with the same coefficients, M = C (C^T C)^-1
    const Eigen::MatrixXd M =
        (basis.coefficients.transpose() * basis.coefficients).ldlt().solve(basis.coefficients.transpose()).transpose();
    std::vector<TargetDeltas> out(k);
    for (Index j = 0; j < k; ++j) {
      TargetDeltas& t = out[j];
      t.position.setZero(V, 3);
      for (const Placed& p : placed) {
        const Instance& inst = sm.instances[p.instance];
        for (int v = 0; v < inst.vertex_count; ++v) {
          const Index g = inst.first_vertex + v;
          const Eigen::Vector3d b = basis.vectors.block(3 * g, j, 3, 1);
          if (b.cwiseAbs().maxCoeff() > zero_tol) t.position.row(g) = (p.Ainv * b).transpose();
        }
      }
      if (any_normals) {
        t.normal.setZero(V, 3);
        for (Index f = 0; f < F; ++f) t.normal += M(f, j) * deltas[f].normal;
      }
      if (any_tangents) {
        t.tangent.setZero(V, 3);
        for (Index f = 0; f < F; ++f) t.tangent += M(f, j) * deltas[f].tangent;
      }
    }
    deltas = std::move(out);
    stats.basis_size = int(k);
    stats.basis_error = diag_len > 0 ? basis.error / diag_len : 0;
    }
  }
  const Index T = Index(deltas.size());
  if (frames_mode) {
    std::size_t offset = 0;
    for (const OutputClip& c : content.clips) {
      WeightsTrack w;
      w.name = c.name;
      w.interpolation = opt.interpolation;
      w.times = c.times;
      const Index n = Index(c.times.size());
      if (coefficients.size()) {
        w.values = coefficients.middleRows(Index(offset), n);
      } else {
        w.values.setZero(n, T);
        for (Index i = 0; i < n; ++i) w.values(i, Index(offset) + i) = 1.0;
      }
      offset += c.times.size();
      tracks.push_back(std::move(w));
    }
    stats.frames = int(offset);
  }
  if (coefficients.size()) {
    names.clear();
    for (Index j = 0; j < T; ++j) names.push_back("basis_" + std::to_string(j));
  }
  stats.morph_targets = int(T);

  // -- the output document: the target's, with new buffers
  Built built;
  tinygltf::Model& out = built.model;
  out = in;
  out.accessors.clear();
  out.bufferViews.clear();
  out.buffers.assign(1, tinygltf::Buffer());
  out.animations.clear();
  BufferBuilder bb(out);
  for (const char* ext : {"EXT_mesh_gpu_instancing", "EXT_meshopt_compression"})
    if (std::find(in.extensionsUsed.begin(), in.extensionsUsed.end(), ext) != in.extensionsUsed.end())
      throw UnsupportedError(file + ": uses " + ext + ", which the writer does not carry through");
  bool was_draco = false;
  for (auto* list : {&out.extensionsUsed, &out.extensionsRequired}) {
    auto it = std::find(list->begin(), list->end(), "KHR_draco_mesh_compression");
    if (it != list->end()) list->erase(it), was_draco = true;
  }
  for (const Mesh& m : target.meshes)
    for (const Primitive& p : m.primitives) was_draco = was_draco || p.draco;
  for (auto& m : out.meshes)
    for (auto& p : m.primitives) p.extensions.erase("KHR_draco_mesh_compression");
  if (was_draco && warn)
    diag.warn(file + ": Draco-compressed meshes are written uncompressed (morph targets cannot be Draco-compressed)");

  std::map<std::pair<int, int>, int> imported;
  auto import = [&](int src, int tgt) {
    auto key = std::make_pair(src, tgt);
    if (auto it = imported.find(key); it != imported.end()) return it->second;
    const tinygltf::Accessor& a = in.accessors.at(src);
    int idx = bb.add_accessor(accessor_bytes(in, src, file), a.count, a.componentType, a.type, a.normalized, tgt);
    tinygltf::Accessor& b = out.accessors[idx];
    b.name = a.name;
    b.minValues = a.minValues;
    b.maxValues = a.maxValues;
    b.extras = a.extras;
    imported[key] = idx;
    return idx;
  };

  // -- nodes: one mesh per retargeted node, skinned meshes at a root with identity
  if (out.scenes.empty()) {
    tinygltf::Scene s;
    const std::vector<int> parent = parents_of(in);
    for (std::size_t i = 0; i < in.nodes.size(); ++i)
      if (parent[i] < 0) s.nodes.push_back(int(i));
    out.scenes.push_back(s);
  }
  if (out.defaultScene < 0 || out.defaultScene >= int(out.scenes.size())) out.defaultScene = 0;
  tinygltf::Scene& scene = out.scenes[out.defaultScene];
  std::vector<int> users(in.meshes.size(), 0);
  for (const auto& n : in.nodes)
    if (n.mesh >= 0 && n.mesh < int(in.meshes.size())) ++users[n.mesh];
  std::map<int, std::vector<int>> by_node;  // node -> instances, in order of appearance
  std::vector<int> node_order;
  for (std::size_t i = 0; i < sm.instances.size(); ++i) {
    if (!by_node.count(sm.instances[i].node)) node_order.push_back(sm.instances[i].node);
    by_node[sm.instances[i].node].push_back(int(i));
  }
  std::map<int, int> retargeted_users;
  for (int n : node_order) ++retargeted_users[in.nodes[n].mesh];

  struct OutMesh {
    int node = -1;       // placement node
    int source_node = -1;
    bool skinned = false;
    std::vector<int> instances;
    double scale = 1.0;  // quantization scale
  };
  std::map<int, OutMesh> out_meshes;  // output mesh index -> retargeted data
  std::set<int> mesh_kept_original;
  stats.instance_nodes.assign(sm.instances.size(), -1);
  stats.instance_meshes.assign(sm.instances.size(), -1);
  auto detach = [&](int n) {
    for (auto& node : out.nodes) node.children.erase(std::remove(node.children.begin(), node.children.end(), n),
                                                     node.children.end());
    scene.nodes.erase(std::remove(scene.nodes.begin(), scene.nodes.end(), n), scene.nodes.end());
  };
  for (int n : node_order) {
    const int m = in.nodes[n].mesh;
    int om = m;
    const bool all_retargeted = retargeted_users[m] == users[m];
    if (users[m] > 1 && !(all_retargeted && !mesh_kept_original.count(m))) {
      out.meshes.push_back(in.meshes[m]);
      om = int(out.meshes.size()) - 1;
    }
    mesh_kept_original.insert(m);
    OutMesh info;
    info.source_node = n;
    info.instances = by_node[n];
    for (int i : info.instances) info.skinned = info.skinned || sm.instances[i].skinned;
    int pn = n;
    if (info.skinned) {
      if (out.nodes[n].children.empty()) {
        detach(n);
        tinygltf::Node& node = out.nodes[n];
        node.matrix.clear();
        node.translation.clear();
        node.rotation.clear();
        node.scale.clear();
      } else {
        tinygltf::Node node;
        node.name = in.nodes[n].name;
        node.skin = in.nodes[n].skin;
        out.nodes.push_back(node);
        pn = int(out.nodes.size()) - 1;
        out.nodes[n].mesh = -1;
        out.nodes[n].skin = -1;
        out.nodes[n].weights.clear();
      }
      scene.nodes.push_back(pn);
      if (!opt.keep_target_rig) out.nodes[pn].skin = -1;
    }
    out.nodes[pn].mesh = om;
    out.nodes[pn].weights.clear();
    info.node = pn;
    out_meshes[om] = info;
  }

  // -- quantization scale per mesh: the largest position delta component
  const bool quantize = opt.quantize;
  if (quantize) {
    for (auto& [om, info] : out_meshes) {
      double s = 0;
      for (const TargetDeltas& d : deltas)
        for (int i : info.instances) {
          const Instance& inst = sm.instances[i];
          s = std::max(s, d.position.middleRows(inst.first_vertex, inst.vertex_count).cwiseAbs().maxCoeff());
        }
      info.scale = s > 0 ? s : 1.0;
    }
  }

  // -- skins: bind pose for kept rigs; quantization scale folded into the
  //    inverse bind matrices (skinned node transforms are ignored)
  std::map<int, double> skin_scale;  // output skin index -> scale
  std::set<int> rig_skins;
  if (opt.keep_target_rig)
    for (auto& [om, info] : out_meshes)
      if (info.skinned && out.nodes[info.node].skin >= 0) rig_skins.insert(out.nodes[info.node].skin);
  if (!rig_skins.empty()) {
    // joints' world transforms := inverse bind matrices, parents first
    std::map<int, Eigen::Matrix4d> bind_world;
    for (int s : rig_skins) {
      const tinygltf::Skin& skin = in.skins.at(s);
      Eigen::MatrixXd ibm;
      if (skin.inverseBindMatrices >= 0) ibm = accessor_values(in, skin.inverseBindMatrices, file);
      for (std::size_t j = 0; j < skin.joints.size(); ++j) {
        Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
        if (ibm.rows() > Index(j))
          for (int c = 0; c < 4; ++c)
            for (int r = 0; r < 4; ++r) M(r, c) = ibm(Index(j), c * 4 + r);
        if (!bind_world.count(skin.joints[j])) bind_world[skin.joints[j]] = M.inverse();
      }
    }
    const std::vector<int> parent = parents_of(out);
    std::vector<Eigen::Matrix4d> new_world(out.nodes.size());
    std::vector<int> state(out.nodes.size(), 0);
    std::function<const Eigen::Matrix4d&(int)> get = [&](int i) -> const Eigen::Matrix4d& {
      if (state[i]) return new_world[i];
      state[i] = 1;
      const Eigen::Matrix4d P = parent[i] >= 0 ? get(parent[i]) : Eigen::Matrix4d::Identity();
      if (auto it = bind_world.find(i); it != bind_world.end()) {
        new_world[i] = it->second;
        set_trs(out.nodes[i], P.inverse() * it->second);
      } else {
        new_world[i] = P * node_local(out.nodes[i]);
      }
      return new_world[i];
    };
    for (std::size_t i = 0; i < out.nodes.size(); ++i) get(int(i));
  }
  if (quantize) {
    for (auto& [om, info] : out_meshes) {
      const double s = info.scale;
      tinygltf::Node& node = out.nodes[info.node];
      if (info.skinned && opt.keep_target_rig && node.skin >= 0) {
        int sk = node.skin;
        bool shared = false;
        for (std::size_t i = 0; i < out.nodes.size(); ++i)
          if (int(i) != info.node && out.nodes[i].skin == sk) shared = true;
        if (shared || skin_scale.count(sk)) {
          out.skins.push_back(out.skins[sk]);
          sk = int(out.skins.size()) - 1;
          node.skin = sk;
        }
        skin_scale[sk] = s;
      } else if (node.children.empty()) {
        if (node.matrix.size() == 16) {
          for (int k = 0; k < 12; ++k) node.matrix[k] *= s;
        } else {
          if (node.scale.size() != 3) node.scale = {1.0, 1.0, 1.0};
          for (double& c : node.scale) c *= s;
        }
      } else {
        tinygltf::Node child;
        child.name = node.name + "_quantized";
        child.mesh = om;
        child.scale = {s, s, s};
        node.mesh = -1;
        const int parent_node = info.node;
        out.nodes.push_back(child);  // invalidates `node`
        info.node = int(out.nodes.size()) - 1;
        out.nodes[parent_node].children.push_back(info.node);
      }
    }
  }
  for (auto& [om, info] : out_meshes)
    for (int i : info.instances) {
      stats.instance_nodes[i] = info.node;
      stats.instance_meshes[i] = om;
    }

  // -- skins: drop the ones no node uses any more
  {
    std::vector<int> remap(out.skins.size(), -1);
    std::vector<tinygltf::Skin> kept;
    for (std::size_t s = 0; s < out.skins.size(); ++s) {
      bool used = false;
      for (const auto& n : out.nodes) used = used || n.skin == int(s);
      if (!used) continue;
      remap[s] = int(kept.size());
      kept.push_back(out.skins[s]);
    }
    for (auto& n : out.nodes)
      if (n.skin >= 0) n.skin = remap[n.skin];
    std::map<int, double> scale2;
    for (auto [s, v] : skin_scale)
      if (remap[s] >= 0) scale2[remap[s]] = v;
    skin_scale = scale2;
    out.skins = kept;
    for (std::size_t s = 0; s < out.skins.size(); ++s) {
      tinygltf::Skin& skin = out.skins[s];
      if (skin.inverseBindMatrices < 0) {
        if (skin_scale.count(int(s))) {
          Eigen::MatrixXd ibm(skin.joints.size(), 16);
          for (std::size_t j = 0; j < skin.joints.size(); ++j) {
            Eigen::Matrix4d M = Eigen::Matrix4d::Identity() * skin_scale[int(s)];
            M(3, 3) = 1;
            for (int c = 0; c < 4; ++c)
              for (int r = 0; r < 4; ++r) ibm(Index(j), c * 4 + r) = M(r, c);
          }
          skin.inverseBindMatrices = bb.add_floats(ibm, TINYGLTF_TYPE_MAT4, 0, false);
        }
        continue;
      }
      if (auto it = skin_scale.find(int(s)); it != skin_scale.end()) {
        Eigen::MatrixXd ibm = accessor_values(in, skin.inverseBindMatrices, file);
        for (Index j = 0; j < ibm.rows(); ++j)
          for (int c = 0; c < 3; ++c)
            for (int r = 0; r < 4; ++r) ibm(j, c * 4 + r) *= it->second;
        skin.inverseBindMatrices = bb.add_floats(ibm, TINYGLTF_TYPE_MAT4, 0, false);
      } else {
        skin.inverseBindMatrices = import(skin.inverseBindMatrices, 0);
      }
    }
  }

  // -- meshes
  const std::vector<double> default_weights =
      content.default_weights.empty() ? std::vector<double>(std::size_t(T), 0.0) : content.default_weights;
  for (std::size_t mi = 0; mi < out.meshes.size(); ++mi) {
    tinygltf::Mesh& mesh = out.meshes[mi];
    auto rit = out_meshes.find(int(mi));
    if (rit == out_meshes.end()) {
      for (auto& p : mesh.primitives) {
        for (auto& [name, acc] : p.attributes) acc = import(acc, TINYGLTF_TARGET_ARRAY_BUFFER);
        if (p.indices >= 0) p.indices = import(p.indices, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
        for (auto& t : p.targets)
          for (auto& [name, acc] : t) acc = import(acc, TINYGLTF_TARGET_ARRAY_BUFFER);
      }
      continue;
    }
    const OutMesh& info = rit->second;
    const bool drop_rig = info.skinned && !opt.keep_target_rig;
    const double s = info.scale;
    for (std::size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
      tinygltf::Primitive& p = mesh.primitives[pi];
      int inst_index = -1;
      for (int i : info.instances)
        if (sm.instances[i].primitive == int(pi)) inst_index = i;
      std::map<std::string, int> attrs;
      // skin weights renormalized over all WEIGHTS_n sets; unused joints zeroed
      Eigen::MatrixXd weights;
      int weight_sets = 0;
      if (!drop_rig && info.skinned) {
        while (p.attributes.count("WEIGHTS_" + std::to_string(weight_sets))) ++weight_sets;
        for (int k = 0; k < weight_sets; ++k) {
          Eigen::MatrixXd w = accessor_values(in, p.attributes.at("WEIGHTS_" + std::to_string(k)), file);
          if (k == 0) weights.resize(w.rows(), 4 * weight_sets);
          if (w.rows() == weights.rows() && w.cols() == 4) weights.middleCols(4 * k, 4) = w;
        }
        for (Index v = 0; v < weights.rows(); ++v) {
          double sum = weights.row(v).sum();
          if (sum > 0) weights.row(v) /= sum;
          else weights(v, 0) = 1.0;
          // make the single-precision sum as close to 1 as it gets
          Eigen::VectorXf wf = weights.row(v).transpose().cast<float>();
          Index big;
          wf.maxCoeff(&big);
          float rest = 0;
          for (Index c = 0; c < wf.size(); ++c)
            if (c != big) rest += wf(c);
          wf(big) = 1.0f - rest;
          weights.row(v) = wf.cast<double>().transpose();
        }
      }
      for (auto& [name, acc] : p.attributes) {
        if (drop_rig && (starts_with(name, "JOINTS_") || starts_with(name, "WEIGHTS_"))) continue;
        if (name == "POSITION") {
          Eigen::MatrixXd P = accessor_values(in, acc, file) / s;
          attrs[name] = bb.add_floats(P, TINYGLTF_TYPE_VEC3, TINYGLTF_TARGET_ARRAY_BUFFER, true);
        } else if (weight_sets && starts_with(name, "WEIGHTS_")) {
          const int k = std::stoi(name.substr(8));
          attrs[name] = bb.add_floats(weights.middleCols(4 * k, 4), TINYGLTF_TYPE_VEC4, TINYGLTF_TARGET_ARRAY_BUFFER,
                                      false);
        } else if (weight_sets && starts_with(name, "JOINTS_")) {
          const int k = std::stoi(name.substr(7));
          const tinygltf::Accessor& a = in.accessors.at(acc);
          std::vector<unsigned char> bytes = accessor_bytes(in, acc, file);
          const int cs = component_size(a.componentType);
          for (std::size_t v = 0; v < a.count && Index(v) < weights.rows(); ++v)
            for (int c = 0; c < 4; ++c)
              if (weights(Index(v), 4 * k + c) == 0.0) std::memset(bytes.data() + (v * 4 + c) * cs, 0, cs);
          attrs[name] = bb.add_accessor(bytes, a.count, a.componentType, a.type, a.normalized,
                                        TINYGLTF_TARGET_ARRAY_BUFFER);
        } else {
          attrs[name] = import(acc, TINYGLTF_TARGET_ARRAY_BUFFER);
        }
      }
      const int vcount = int(in.accessors.at(p.attributes.at("POSITION")).count);
      const bool has_normal = p.attributes.count("NORMAL") > 0, has_tangent = p.attributes.count("TANGENT") > 0;
      p.attributes = attrs;
      if (p.indices >= 0) p.indices = import(p.indices, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
      p.targets.clear();
      for (Index t = 0; t < T; ++t) {
        std::map<std::string, int> target;
        DeltaFormat pos_format;
        pos_format.component_type = quantize ? TINYGLTF_COMPONENT_TYPE_SHORT : TINYGLTF_COMPONENT_TYPE_FLOAT;
        pos_format.allow_sparse = opt.sparse;
        pos_format.min_max = true;
        Eigen::MatrixX3d pd = Eigen::MatrixX3d::Zero(vcount, 3), nd, td;
        if (inst_index >= 0) {
          const Instance& inst = sm.instances[inst_index];
          pd = deltas[t].position.middleRows(inst.first_vertex, inst.vertex_count) / s;
          if (has_normal && deltas[t].normal.rows()) {
            nd = deltas[t].normal.middleRows(inst.first_vertex, inst.vertex_count);
            for (Index v = 0; v < nd.rows(); ++v)
              if (nd.row(v).cwiseAbs().maxCoeff() <= 1e-6) nd.row(v).setZero();
          }
          if (has_tangent && deltas[t].tangent.rows()) {
            td = deltas[t].tangent.middleRows(inst.first_vertex, inst.vertex_count);
            for (Index v = 0; v < td.rows(); ++v)
              if (td.row(v).cwiseAbs().maxCoeff() <= 1e-6) td.row(v).setZero();
          }
        }
        auto add = [&](const char* name, const Eigen::MatrixX3d& d, const DeltaFormat& f) {
          DeltaResult r = bb.add_delta(d, f);
          stats.sparse_accessors += r.sparse;
          stats.zero_accessors += r.zero;
          target[name] = r.accessor;
        };
        add("POSITION", pd, pos_format);
        for (auto [name, d] : {std::pair<const char*, Eigen::MatrixX3d*>{"NORMAL", &nd}, {"TANGENT", &td}}) {
          if (!d->rows()) continue;
          DeltaFormat f;
          f.allow_sparse = opt.sparse;
          f.component_type = TINYGLTF_COMPONENT_TYPE_FLOAT;
          if (quantize) {
            f.component_type = TINYGLTF_COMPONENT_TYPE_BYTE;
            const Eigen::MatrixXd& base = d == &nd ? placed[inst_index].normal : placed[inst_index].tangent;
            *d = fit_unit_range(base, *d);
          }
          add(name, *d, f);
        }
        p.targets.push_back(target);
      }
      p.extensions.erase("KHR_draco_mesh_compression");
    }
    mesh.weights = default_weights;
    tinygltf::Value::Object extras;
    if (mesh.extras.IsObject())
      for (const auto& key : mesh.extras.Keys()) extras[key] = mesh.extras.Get(key);
    tinygltf::Value::Array tn;
    for (const std::string& n : names) tn.push_back(tinygltf::Value(n));
    extras["targetNames"] = tinygltf::Value(tn);
    mesh.extras = tinygltf::Value(extras);
  }

  // -- images embedded as buffer views
  for (std::size_t i = 0; i < out.images.size(); ++i) {
    std::string mime;
    std::vector<unsigned char> bytes;
    try {
      bytes = image_bytes(in, int(i), base_dir, file, &mime);
    } catch (const InputError& e) {
      // an unreadable external image stays a reference, as in the input
      if (in.images[i].uri.empty() || tinygltf::IsDataURI(in.images[i].uri)) throw;
      if (warn) diag.warn(std::string(e.what()) + "; the output keeps its URI '" + in.images[i].uri + "'");
      continue;
    }
    tinygltf::Image& img = out.images[i];
    img.bufferView = bb.add_view(bytes.data(), bytes.size());
    img.mimeType = mime;
    img.uri.clear();
    img.image.clear();
  }

  // -- weights animations on every retargeted node
  for (const WeightsTrack& w : tracks) {
    tinygltf::Animation anim;
    anim.name = w.name;
    Eigen::MatrixXd times(Index(w.times.size()), 1);
    for (std::size_t i = 0; i < w.times.size(); ++i) times(Index(i), 0) = w.times[i];
    const int input = bb.add_floats(times, TINYGLTF_TYPE_SCALAR, 0, true);
    std::vector<float> values(std::size_t(w.values.size()));
    for (Index r = 0; r < w.values.rows(); ++r)
      for (Index c = 0; c < w.values.cols(); ++c) values[std::size_t(r * w.values.cols() + c)] = float(w.values(r, c));
    DeltaResult output = bb.add_scalars(values, opt.sparse);
    stats.sparse_accessors += output.sparse;
    for (auto& [om, info] : out_meshes) {
      tinygltf::AnimationSampler sampler;
      sampler.input = input;
      sampler.output = output.accessor;
      sampler.interpolation = interpolation_name(w.interpolation);
      anim.samplers.push_back(sampler);
      tinygltf::AnimationChannel ch;
      ch.sampler = int(anim.samplers.size()) - 1;
      ch.target_node = info.node;
      ch.target_path = "weights";
      anim.channels.push_back(ch);
    }
    out.animations.push_back(anim);
  }

  if (quantize) {
    for (auto* list : {&out.extensionsUsed, &out.extensionsRequired})
      if (std::find(list->begin(), list->end(), "KHR_mesh_quantization") == list->end())
        list->push_back("KHR_mesh_quantization");
  }
  out.asset.version = "2.0";
  out.asset.generator = std::string("dtx ") + version();
  out.buffers[0].data = std::move(bb.data());
  built.stats = stats;
  return built;
}

std::string percent_encode(const std::string& s) {
  std::string out;
  const char* hex = "0123456789ABCDEF";
  for (unsigned char c : s) {
    if (std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == '~') out += char(c);
    else out += '%', out += hex[c >> 4], out += hex[c & 15];
  }
  return out;
}

// JSON of the model with buffer 0 named by uri (or embedded when uri is
// empty and embed is set); GLB when binary.
std::string serialize(tinygltf::Model& model, bool binary, const std::string& bin_uri) {
  tinygltf::TinyGLTF io;
  std::ostringstream ss;
  if (binary) {
    if (model.buffers[0].data.size() > 0xFFFFFFFFull - (64u << 20))
      throw UnsupportedError("write_gltf: " + std::to_string(model.buffers[0].data.size()) +
                             " bytes of binary data exceed what a GLB holds (4 GiB): write .gltf instead");
    model.buffers[0].uri.clear();
    if (!io.WriteGltfSceneToStream(&model, ss, false, true))
      throw WriteError("write_gltf: serializing the GLB failed");
    return ss.str();
  }
  if (bin_uri.empty()) {
    io.WriteGltfSceneToStream(&model, ss, true, false);
    return ss.str();
  }
  std::vector<unsigned char> data;
  data.swap(model.buffers[0].data);
  io.WriteGltfSceneToStream(&model, ss, true, false);
  data.swap(model.buffers[0].data);
  nlohmann::json j = nlohmann::json::parse(ss.str());
  j["buffers"][0] = {{"byteLength", model.buffers[0].data.size()}, {"uri", bin_uri}};
  return j.dump(2);
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), std::streamsize(bytes.size()));
  f.close();
  if (!f) throw WriteError(path + ": cannot write " + std::to_string(bytes.size()) + " bytes");
}

std::size_t output_size(tinygltf::Model& model, bool binary) {
  if (binary) return serialize(model, true, "").size();
  return serialize(model, false, "x.bin").size() + model.buffers[0].data.size();
}

}  // namespace

std::string gltf_bytes(const Asset& target, const SceneMesh& target_mesh, const OutputContent& content,
                       const WriteOptions& options, bool binary, Diagnostics& diag, WriteStats* stats) {
  Built b = build(target, target_mesh, content, options, diag, true);
  check_output_finite(b.model, target.path.empty() ? std::string("gltf_bytes") : target.path);
  std::string bytes = serialize(b.model, binary, "");
  b.stats.bytes = bytes.size();
  if (stats) *stats = b.stats;
  return bytes;
}

WriteStats write_gltf(const std::string& path, const Asset& target, const SceneMesh& target_mesh,
                      const OutputContent& content, const WriteOptions& options, Diagnostics& diag) {
  const std::string ext = lower(fs::path(path).extension().string());
  if (ext != ".glb" && ext != ".gltf")
    throw UsageError(path + ": the output must end in .glb or .gltf");
  const bool binary = ext == ".glb";
  Built b = build(target, target_mesh, content, options, diag, true);
  check_output_finite(b.model, path);
  if (options.mode == WriteOptions::Mode::Frames && options.max_error > 0) {
    WriteOptions full = options;
    full.max_error = 0;
    Diagnostics quiet;
    Built f = build(target, target_mesh, content, full, quiet, false);
    const std::size_t a = output_size(f.model, binary), c = output_size(b.model, binary);
    b.stats.bytes_saved = a > c ? a - c : 0;
  }
  if (binary) {
    const std::string bytes = serialize(b.model, true, "");
    AtomicFile file(path);
    write_bytes(file.temp_path(), bytes);
    file.commit();
    b.stats.bytes = bytes.size();
  } else {
    const fs::path p(path);
    const std::string bin_name = p.stem().string() + ".bin";
    const std::string bin_path = (p.parent_path() / bin_name).string();
    const std::string json = serialize(b.model, false, percent_encode(bin_name));
    const auto& data = b.model.buffers[0].data;
    AtomicFile bin(bin_path), gltf(path);
    write_bytes(bin.temp_path(), std::string(reinterpret_cast<const char*>(data.data()), data.size()));
    write_bytes(gltf.temp_path(), json);
    commit_together({&bin, &gltf});  // a failed .gltf puts the previous .bin back
    b.stats.bytes = json.size() + data.size();
  }
  return b.stats;
}

}  // namespace dtx
