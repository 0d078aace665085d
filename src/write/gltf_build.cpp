#include "gltf_build.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <optional>
#include <set>
#include <sstream>

#include <Eigen/QR>
#include <Eigen/SVD>
#include <nlohmann/json.hpp>

#include "dtx/error.h"
#include "dtx/parallel.h"
#include "dtx/version.h"
#include "gltf_document.h"
#include "basis.h"
#include "image_bytes.h"
#include "morph_normals.h"

namespace dtx {

namespace {
// A node's stored transform, as the Asset holds it (matrix, or TRS with
// defaults left out).
void put_transform(tinygltf::Node& gn, const Node& n) {
  gn.matrix.clear();
  gn.translation.clear();
  gn.rotation.clear();
  gn.scale.clear();
  if (n.matrix) {
    gn.matrix.resize(16);
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) gn.matrix[std::size_t(c * 4 + r)] = (*n.matrix)(r, c);
    return;
  }
  if (!n.translation.isZero()) gn.translation = {n.translation.x(), n.translation.y(), n.translation.z()};
  if (!n.rotation.coeffs().isApprox(Eigen::Quaterniond::Identity().coeffs()))
    gn.rotation = {n.rotation.x(), n.rotation.y(), n.rotation.z(), n.rotation.w()};
  if (!n.scale.isOnes()) gn.scale = {n.scale.x(), n.scale.y(), n.scale.z()};
}

// The output document before any data is added: the target's document when
// it has one (materials, textures, images, samplers, cameras, extensions and
// extras carried through), else a scene graph built from the Asset with a
// default material. Either way without accessors, buffers or animations, and
// with every node transform, hierarchy and skin taken from the Asset: the
// writer reads nothing geometric from the document.
tinygltf::Model carried_document(const Asset& a) {
  tinygltf::Model m;
  if (a.document) {
    m = a.document->model;
    m.accessors.clear();
    m.bufferViews.clear();
    m.animations.clear();
  } else {
    m.asset.version = "2.0";
    tinygltf::Material mat;
    mat.name = "default";
    mat.pbrMetallicRoughness.baseColorFactor = {0.8, 0.8, 0.8, 1.0};
    mat.pbrMetallicRoughness.metallicFactor = 0.0;
    mat.pbrMetallicRoughness.roughnessFactor = 0.8;
    m.materials.push_back(mat);
    for (const Mesh& mesh : a.meshes) {
      tinygltf::Mesh gm;
      gm.name = mesh.name;
      gm.weights = mesh.weights;
      gm.primitives.resize(mesh.primitives.size());
      for (std::size_t p = 0; p < mesh.primitives.size(); ++p) {
        gm.primitives[p].mode = mesh.primitives[p].mode;
        gm.primitives[p].material = 0;
      }
      m.meshes.push_back(gm);
    }
    m.nodes.resize(a.nodes.size());
    m.skins.resize(a.skins.size());
    for (std::size_t i = 0; i < a.skins.size(); ++i) m.skins[i].name = a.skins[i].name;
    tinygltf::Scene scene;
    scene.nodes = a.roots;
    m.scenes.push_back(scene);
    m.defaultScene = 0;
  }
  m.buffers.assign(1, tinygltf::Buffer());
  if (m.nodes.size() != a.nodes.size() || m.meshes.size() != a.meshes.size() || m.skins.size() != a.skins.size())
    throw UsageError((a.path.empty() ? std::string("write_gltf") : a.path) +
                     ": write_gltf: the asset's nodes, meshes or skins do not match its document");
  for (std::size_t i = 0; i < a.nodes.size(); ++i) {
    const Node& n = a.nodes[i];
    tinygltf::Node& gn = m.nodes[i];
    gn.name = n.name;
    gn.mesh = n.mesh;
    gn.skin = n.skin;
    gn.children = n.children;
    gn.weights = n.weights;
    put_transform(gn, n);
  }
  for (std::size_t s = 0; s < a.skins.size(); ++s) {
    m.skins[s].joints = a.skins[s].joints;
    m.skins[s].skeleton = a.skins[s].skeleton;
    m.skins[s].inverseBindMatrices = -1;  // written from the Asset
  }
  for (std::size_t i = 0; i < a.meshes.size(); ++i)
    if (m.meshes[i].primitives.size() != a.meshes[i].primitives.size())
      throw UsageError((a.path.empty() ? std::string("write_gltf") : a.path) + ": write_gltf: mesh " +
                       std::to_string(i) + " primitives do not match its document");
  return m;
}

// Static formats carry no normals: area-weighted ones (unit, +Y where
// undefined), so the output shades as the input does in viewers.
Asset with_normals(const Asset& a) {
  Asset out = a;
  for (Mesh& mesh : out.meshes)
    for (Primitive& p : mesh.primitives) {
      if (p.normal.rows() == p.position.rows()) continue;
      Eigen::MatrixX3d N = vertex_normals(TriMesh{p.position, p.triangles});
      for (Index i = 0; i < N.rows(); ++i) {
        const double l = N.row(i).norm();
        if (l > 0 && std::isfinite(l)) N.row(i) /= l;
        else N.row(i) = Eigen::RowVector3d(0, 1, 0);
      }
      p.normal = N;
      if (std::find(p.attributes.begin(), p.attributes.end(), "NORMAL") == p.attributes.end()) {
        p.attributes.push_back("NORMAL");
        std::sort(p.attributes.begin(), p.attributes.end());
      }
    }
  return out;
}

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

}  // namespace

GltfBuild::GltfBuild(const Asset& input, const SceneMesh& scene, const OutputContent& c, const WriteOptions& o,
                     Diagnostics& d, bool w, detail::ScratchFile* sink)
    : normals_added(input.document ? Asset() : with_normals(input)),
      target(input.document ? input : normals_added),
      sm(scene),
      content(c),
      opt(o),
      diag(d),
      warn(w),
      file(input.path.empty() ? std::string("write_gltf") : input.path),
      frames_mode(o.mode == WriteOptions::Mode::Frames),
      bb(out, sink) {}

namespace {

// The clips' frames in memory, as a FrameSource.
class ClipFrames : public FrameSource {
 public:
  explicit ClipFrames(const std::vector<OutputClip>& clips) {
    for (const OutputClip& c : clips)
      for (const Points& p : c.frames) frames_.push_back(&p);
  }
  std::size_t size() const override { return frames_.size(); }
  void read(std::size_t first, std::vector<Points>& out) const override {
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = *frames_.at(first + i);
  }

 private:
  std::vector<const Points*> frames_;
};

// Frames mode: the clips against the frames (in memory, or streamed), names.
void check_clips(GltfBuild& b) {
  const OutputContent& content = b.content;
  if (content.clips.empty()) throw UsageError("write_gltf: frames mode needs at least one clip");
  std::size_t total = 0;
  for (const OutputClip& c : content.clips) {
    const std::size_t n = c.times.size();
    if (n == 0 || (content.frames ? !c.frames.empty() : c.frames.size() != n))
      throw UsageError("write_gltf: clip '" + c.name + "' has " + std::to_string(c.frames.size()) + " frames and " +
                       std::to_string(n) + " times" + (content.frames ? " (its frames are streamed)" : ""));
    const std::size_t width = std::max<std::size_t>(3, std::to_string(n - 1).size());
    for (std::size_t i = 0; i < n; ++i) {
      std::string index = std::to_string(i);
      if (index.size() < width) index.insert(0, width - index.size(), '0');
      b.names.push_back(c.name + "/frame_" + index);
    }
    total += n;
    b.clip_end.push_back(total);
  }
  if (!content.frames) b.owned_frames = std::make_unique<ClipFrames>(content.clips);
  b.frames = content.frames ? content.frames : b.owned_frames.get();
  if (b.frames->size() != total)
    throw UsageError("write_gltf: the clips have " + std::to_string(total) + " times and the frames source " +
                     std::to_string(b.frames->size()) + " frames");
  b.F = Index(total);
}

}  // namespace

void read_frames(const GltfBuild& b, std::size_t first, std::vector<Points>& out) {
  b.frames->read(first, out);
  for (std::size_t i = 0; i < out.size(); ++i) {
    const std::size_t f = first + i;
    if (out[i].rows() == b.V && out[i].allFinite()) continue;
    const std::size_t c = std::size_t(std::upper_bound(b.clip_end.begin(), b.clip_end.end(), f) - b.clip_end.begin());
    const std::string where = "write_gltf: clip '" + b.content.clips.at(c).name + "' frame " +
                              std::to_string(f - (c ? b.clip_end[c - 1] : 0));
    if (out[i].rows() != b.V)
      throw UsageError(where + " has " + std::to_string(out[i].rows()) + " vertices, the target mesh " +
                       std::to_string(b.V));
    throw UsageError(where + " is not finite");
  }
}

void check_content(GltfBuild& b) {
  auto& file = b.file;
  auto& target = b.target;
  auto& sm = b.sm;
  auto& content = b.content;
  auto& opt = b.opt;
  auto& diag = b.diag;
  auto& warn = b.warn;
  auto& frames_mode = b.frames_mode;
  auto& V = b.V;
  auto& shapes = b.shapes;
  auto& names = b.names;
  auto& tracks = b.tracks;
  auto& diag_len = b.diag_len;
  auto& zero_tol = b.zero_tol;
  V = sm.mesh.V.rows();
  if (sm.instances.empty()) throw UsageError(file + ": write_gltf: the target mesh selects no primitive");
  for (const Instance& inst : sm.instances) {
    if (inst.node < 0 || inst.node >= int(target.nodes.size()) || target.nodes[inst.node].mesh != inst.mesh ||
        inst.mesh < 0 || inst.mesh >= int(target.meshes.size()) || inst.primitive < 0 ||
        inst.primitive >= int(target.meshes[inst.mesh].primitives.size()))
      throw UsageError(file + ": write_gltf: instance (node " + std::to_string(inst.node) + ", mesh " +
                       std::to_string(inst.mesh) + ", primitive " + std::to_string(inst.primitive) +
                       ") does not match the asset");
    const Primitive& prim = target.meshes[inst.mesh].primitives[inst.primitive];
    if (inst.vertex_count != prim.position.rows() || inst.first_vertex + inst.vertex_count > V)
      throw UsageError(file + ": write_gltf: mesh " + std::to_string(inst.mesh) + " primitive " +
                       std::to_string(inst.primitive) + " vertex count does not match the scene mesh");
  }
  if (sm.rest_transform.size() != std::size_t(V))
    throw UsageError(file + ": write_gltf: the scene mesh has " + std::to_string(sm.rest_transform.size()) +
                     " rest transforms for " + std::to_string(V) + " vertices (build it with scene_mesh)");
  if (opt.max_error < 0 || !std::isfinite(opt.max_error)) throw UsageError("write_gltf: max_error must be >= 0");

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
    check_clips(b);
    for (const OutputClip& c : content.clips) check_times(c.times, "clip '" + c.name + "'");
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
  const std::size_t targets = frames_mode ? std::size_t(b.F) : shapes.size();
  if (!content.default_weights.empty() && content.default_weights.size() != targets)
    throw UsageError("write_gltf: " + std::to_string(content.default_weights.size()) + " default weights for " +
                     std::to_string(targets) + " targets");

  diag_len = bbox_diagonal(sm.mesh.V);
  zero_tol = opt.zero_tolerance * diag_len;
}

void place_instances(GltfBuild& b) {
  auto& file = b.file;
  auto& target = b.target;
  auto& sm = b.sm;
  auto& opt = b.opt;
  auto& V = b.V;
  auto& placed = b.placed;
  auto& any_normals = b.any_normals;
  auto& any_tangents = b.any_tangents;
  auto& rest_normals = b.rest_normals;
  const std::vector<Eigen::Affine3d> world = world_transforms(target, rest_state(target));
  placed.resize(sm.instances.size());
  rest_normals = Eigen::MatrixX3d::Zero(V, 3);
  for (std::size_t i = 0; i < sm.instances.size(); ++i) {
    const Instance& inst = sm.instances[i];
    Placed& p = placed[i];
    p.instance = int(i);
    if (!inst.skinned) {
      p.A = world[inst.node].linear();
      if (!(std::abs(p.A.determinant()) > 1e-300))
        throw UnsupportedError(file + ": node " + std::to_string(inst.node) +
                               " has a singular world transform; its mesh cannot carry morph targets");
      p.Ainv = p.A.inverse();
    } else if (opt.keep_target_rig) {
      // The joints stay at rest, so a vertex shows rest_transform * stored.
      p.Av.resize(std::size_t(inst.vertex_count));
      p.Avinv.resize(std::size_t(inst.vertex_count));
      for (int v = 0; v < inst.vertex_count; ++v) {
        p.Av[v] = sm.rest_transform[std::size_t(inst.first_vertex + v)].leftCols<3>();
        if (!(std::abs(p.Av[v].determinant()) > 1e-300))
          throw UnsupportedError(file + ": mesh " + std::to_string(inst.mesh) + " vertex " + std::to_string(v) +
                                 " is skinned to a singular transform at rest; with --keep-target-rig it cannot "
                                 "carry morph targets (write it without its rig)");
        p.Avinv[v] = p.Av[v].inverse();
      }
    } else {
      p.world_base = true;  // without its rig: the world rest becomes the stored base
    }
    const Primitive& prim = target.meshes[inst.mesh].primitives[inst.primitive];
    p.position = prim.position;
    if (p.world_base) p.position = sm.mesh.V.middleRows(inst.first_vertex, inst.vertex_count);
    if (prim.normal.rows()) {
      p.normal = prim.normal;
      any_normals = true;
      for (int v = 0; v < inst.vertex_count; ++v) {
        Eigen::Matrix3d Nm = p.inv(v).transpose();
        if (p.world_base)
          Nm = Eigen::Matrix3d(sm.rest_transform[std::size_t(inst.first_vertex + v)].leftCols<3>()).inverse().transpose();
        Eigen::Vector3d n = Nm * p.normal.row(v).transpose().head<3>();
        if (n.norm() > 0 && std::isfinite(n.norm())) rest_normals.row(inst.first_vertex + v) = n.normalized();
      }
      if (p.world_base) p.normal = rest_normals.middleRows(inst.first_vertex, inst.vertex_count);
      if (prim.tangent.rows()) {
        p.tangent = prim.tangent;
        any_tangents = true;
        if (p.world_base)
          for (int v = 0; v < inst.vertex_count; ++v) {
            const Eigen::Vector3d t =
                sm.rest_transform[std::size_t(inst.first_vertex + v)].leftCols<3>() * p.tangent.row(v).head<3>().transpose();
            if (t.norm() > 0 && std::isfinite(t.norm())) p.tangent.row(v).head<3>() = t.normalized().transpose();
          }
      }
    }
  }
}

namespace {

// The position delta of vertex v (SceneMesh vertex g) of placement p in its
// stored space; zero where the world delta is within the zero tolerance.
Eigen::RowVector3d position_delta(const GltfBuild& b, const Placed& p, int v, Index g, const Points& shape) {
  const Eigen::RowVector3d world = shape.row(g) - b.sm.mesh.V.row(g);
  if (!(world.cwiseAbs().maxCoeff() > b.zero_tol)) return Eigen::RowVector3d::Zero();
  return (p.inv(v) * world.transpose()).transpose();
}

// The morph deltas of one posed shape: positions in each instance's stored
// space, normals and tangents rotated with the surface (rotator: null
// without normals).
TargetDeltas deltas_of(const GltfBuild& b, const NormalRotator* rotator, const Points& shape) {
  const auto& sm = b.sm;
  const Index V = b.V;
  TargetDeltas d;
  d.position.setZero(V, 3);
  if (b.any_normals) d.normal.setZero(V, 3);
  if (b.any_tangents) d.tangent.setZero(V, 3);
  std::vector<Eigen::Quaterniond> R;
  if (rotator) R = rotator->rotations(shape);
  for (const Placed& p : b.placed) {
    const Instance& inst = sm.instances[p.instance];
    for (int v = 0; v < inst.vertex_count; ++v) {
      const Index g = inst.first_vertex + v;
      d.position.row(g) = position_delta(b, p, v, g, shape);
      if (p.normal.rows()) {
        const Eigen::Vector3d n0 = p.normal.row(v).transpose().head<3>();
        const Eigen::Vector3d nw = b.rest_normals.row(g).transpose();
        if (nw.squaredNorm() > 0 && !R[g].coeffs().isApprox(Eigen::Quaterniond::Identity().coeffs(), 1e-12)) {
          Eigen::Vector3d n1 = p.lin(v).transpose() * (R[g] * nw);
          n1 = n1.normalized() * n0.norm();
          d.normal.row(g) = (n1 - n0).transpose();
          if (p.tangent.rows()) {
            const Eigen::Vector3d t0 = p.tangent.row(v).transpose().head<3>();
            Eigen::Vector3d t1 = p.inv(v) * (R[g] * (p.lin(v) * t0));
            if (t1.norm() > 0) t1 = t1.normalized() * t0.norm();
            d.tangent.row(g) = (t1 - t0).transpose();
          }
        }
      }
    }
  }
  return d;
}

std::optional<NormalRotator> normal_rotator(const GltfBuild& b) {
  std::optional<NormalRotator> rotator;
  if (b.any_normals) rotator.emplace(b.sm.mesh, b.rest_normals, 1e-6 * b.diag_len);
  return rotator;
}

// Calls fn(f, deltas of frame f) in frame order for the frames f that
// need(f) selects, until fn returns false. The frames are read kWriteBlock at
// a time and their deltas (the costly part: the normals' rotations) made on
// every core; each frame's alone, so the result does not depend on the cores.
template <class Need, class Fn>
void for_frame_deltas(const GltfBuild& b, const NormalRotator* r, Need&& need, Fn&& fn) {
  std::vector<Points> block;
  std::vector<TargetDeltas> d;
  std::vector<std::size_t> todo;
  const int threads = detail::default_threads(0);
  for (std::size_t at = 0; at < std::size_t(b.F); at += block.size()) {
    Diagnostics::check_interrupt();
    block.resize(std::min(kWriteBlock, std::size_t(b.F) - at));
    todo.clear();
    for (std::size_t i = 0; i < block.size(); ++i)
      if (need(at + i)) todo.push_back(i);
    if (!todo.empty()) read_frames(b, at, block);
    d.assign(block.size(), TargetDeltas{});
    detail::parallel_for_each(int(todo.size()), threads,
                              [&](int k) { d[todo[std::size_t(k)]] = deltas_of(b, r, block[todo[std::size_t(k)]]); });
    for (std::size_t i : todo)
      if (!fn(at + i, std::move(d[i]))) return;
    b.diag.progress("write targets", long(at + block.size()), long(b.F));
  }
}

// fn(t, deltas of target t) for every written target in order: held
// (b.deltas), or made from the frames a block at a time (stream_targets).
template <class Fn>
void for_each_target(const GltfBuild& b, Fn&& fn) {
  if (!b.stream_targets) {
    for (std::size_t t = 0; t < b.deltas.size(); ++t) fn(t, b.deltas[t]);
    return;
  }
  const std::optional<NormalRotator> rotator = normal_rotator(b);
  for_frame_deltas(b, rotator ? &*rotator : nullptr, [](std::size_t) { return true; },
                   [&](std::size_t f, TargetDeltas&& d) {
                     fn(f, d);
                     return true;
                   });
}

// The frames' position deltas from the rest as the basis's columns (x0 y0 z0
// x1 ...), read from the frames a block at a time.
class FrameDeltas : public DeltaColumns {
 public:
  explicit FrameDeltas(const GltfBuild& b) : b_(b) {}
  Index rows() const override { return 3 * b_.V; }
  Index cols() const override { return b_.F; }
  void read(Index first, Eigen::Ref<Eigen::MatrixXd> out) const override {
    block_.resize(std::size_t(out.cols()));
    read_frames(b_, std::size_t(first), block_);
    const Points& rest = b_.sm.mesh.V;
    for (Index f = 0; f < out.cols(); ++f) {
      const Points& p = block_[std::size_t(f)];
      double* col = out.col(f).data();
      for (Index c = 0; c < 3; ++c) {
        const double *a = p.col(c).data(), *r = rest.col(c).data();
        for (Index v = 0; v < b_.V; ++v) col[3 * v + c] = a[v] - r[v];
      }
    }
  }

 private:
  const GltfBuild& b_;
  mutable std::vector<Points> block_;
};

// pinv(C)^T of a tall F by T matrix, from its thin SVD: U S^+ V^T, singular
// values below Eigen's rank threshold (the largest times F epsilon) dropped.
// (CompleteOrthogonalDecomposition::pseudoInverse forms an F x F matrix:
// 800 MB at 10 000 frames.)
Eigen::MatrixXd pinv_transpose(const Eigen::MatrixXd& C) {
  const Eigen::BDCSVD<Eigen::MatrixXd> svd(C, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd& s = svd.singularValues();
  const double cut = s.size() ? s(0) * double(std::max(C.rows(), C.cols())) * Eigen::NumTraits<double>::epsilon() : 0;
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(s.size());
  for (Index i = 0; i < s.size(); ++i)
    if (s(i) > cut) inv(i) = 1.0 / s(i);
  return svd.matrixU() * inv.asDiagonal() * svd.matrixV().transpose();
}

// bytes_saved encodes at most this many per-frame targets, evenly spread, and scales the figure
constexpr std::size_t kMeasuredFrames = 64;

// A basis's normals and tangents are fitted on at most this many frames (or
// 4 per basis target, if more): the normals pass rotates every vertex of each
// frame it visits, most of a long clip's write time (docs/output.md).
constexpr Index kNormalFrames = 128;

// The frames that fit the basis targets' normals: every frame up to the
// limit; beyond it, the frames a column-pivoted QR of C^T ranks first (so the
// coefficients restricted to them keep their rank), then evenly spread ones.
// Sorted.
std::vector<Index> normal_frames(const Eigen::MatrixXd& C) {
  const Index F = C.rows(), T = C.cols(), m = std::min(F, std::max(kNormalFrames, 4 * T));
  std::vector<Index> out;
  if (m == F) {
    for (Index f = 0; f < F; ++f) out.push_back(f);
    return out;
  }
  std::vector<char> in(std::size_t(F), 0);
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(C.transpose());
  for (Index i = 0; i < std::min(T, qr.rank()); ++i) in[std::size_t(qr.colsPermutation().indices()(i))] = 1;
  for (Index i = 0; Index(std::count(in.begin(), in.end(), 1)) < m && i < F; ++i)
    in[std::size_t(i * (F - 1) / std::max<Index>(1, m - 1))] = 1;
  for (Index f = 0; f < F && Index(out.size()) < m; ++f)
    if (in[std::size_t(f)]) out.push_back(f);
  return out;
}

}  // namespace

void compute_deltas(GltfBuild& b) {
  // with a basis the frames' deltas are made (and dropped) while the basis
  // targets are assembled: fit_delta_basis
  if (b.frames_mode && b.opt.max_error > 0) return;
  if (b.frames_mode) {
    b.stream_targets = true;
    return;
  }
  const std::optional<NormalRotator> rotator = normal_rotator(b);
  for (const Points* shape : b.shapes) b.deltas.push_back(deltas_of(b, rotator ? &*rotator : nullptr, *shape));
}

void fit_delta_basis(GltfBuild& b) {
  auto& sm = b.sm;
  auto& opt = b.opt;
  auto& diag = b.diag;
  auto& warn = b.warn;
  auto& frames_mode = b.frames_mode;
  auto& V = b.V;
  auto& diag_len = b.diag_len;
  auto& zero_tol = b.zero_tol;
  auto& placed = b.placed;
  auto& any_normals = b.any_normals;
  auto& any_tangents = b.any_tangents;
  auto& deltas = b.deltas;
  auto& frame_deltas = b.frame_deltas;
  auto& coefficients = b.coefficients;
  auto& stats = b.stats;
  if (frames_mode && opt.max_error > 0) {
    const Index F = b.F;
    const DeltaBasis basis = fit_basis(FrameDeltas(b), opt.max_error * diag_len);
    const Index k = basis.vectors.cols();
    if (k + (opt.weights == WriteOptions::Weights::Nonnegative ? 1 : 0) >= F) {
      if (warn)
        diag.warn("write_gltf: max_error " + std::to_string(opt.max_error) + ": no basis smaller than the " +
                  std::to_string(F) + " frames meets it (" + std::to_string(F - 1) + " vectors: " +
                  std::to_string(basis.errors.size() >= std::size_t(F - 1) && F > 1
                                     ? basis.errors[std::size_t(F - 2)] / diag_len
                                     : 0.0) +
                  " of the bbox diagonal); writing one target per frame");
      b.stream_targets = true;
    } else {
    Eigen::MatrixXd vectors = basis.vectors;
    coefficients = basis.coefficients;
    if (opt.weights == WriteOptions::Weights::Nonnegative) {
      // Shift each coefficient column with negative values into [0, 1]:
      // c = lo + w (hi - lo), so C V^T = offset + W ((hi - lo) V)^T with
      // offset = sum lo_j v_j, one more target played at weight 1 throughout.
      // (Columns peak at |c| = 1, so a column without negative values is already in [0, 1].)
      Eigen::VectorXd offset = Eigen::VectorXd::Zero(3 * V);
      bool shifted = false;
      for (Index j = 0; j < k; ++j) {
        const double lo = coefficients.col(j).minCoeff(), hi = coefficients.col(j).maxCoeff();
        if (!(lo < 0)) continue;
        shifted = true;
        offset += lo * vectors.col(j);
        coefficients.col(j) = ((coefficients.col(j).array() - lo) / (hi - lo)).cwiseMax(0.0).cwiseMin(1.0).matrix();
        vectors.col(j) *= hi - lo;
      }
      if (shifted) {
        vectors.conservativeResize(Eigen::NoChange, k + 1);
        vectors.col(k) = offset;
        coefficients.conservativeResize(Eigen::NoChange, k + 1);
        coefficients.col(k).setOnes();
        b.basis_offset = true;
      }
    }
    const Index T = vectors.cols();
    // normals/tangents: least-squares combination of the per-frame deltas
    // with the same coefficients, M = pinv(C)^T (the offset's column of ones
    // may be close to the span of the others: no normal equations)
    const std::vector<Index> fit = normal_frames(coefficients);
    std::vector<Index> fit_row(std::size_t(F), -1);  // row of M of each fitting frame
    Eigen::MatrixXd C_fit(Index(fit.size()), T);
    for (std::size_t i = 0; i < fit.size(); ++i) {
      fit_row[std::size_t(fit[i])] = Index(i);
      C_fit.row(Index(i)) = coefficients.row(fit[i]);
    }
    const Eigen::MatrixXd M = pinv_transpose(C_fit);
    std::vector<TargetDeltas> out(T);
    for (Index j = 0; j < T; ++j) {
      TargetDeltas& t = out[j];
      t.position.setZero(V, 3);
      if (any_normals) t.normal.setZero(V, 3);
      if (any_tangents) t.tangent.setZero(V, 3);
      for (const Placed& p : placed) {
        const Instance& inst = sm.instances[p.instance];
        for (int v = 0; v < inst.vertex_count; ++v) {
          const Index g = inst.first_vertex + v;
          const Eigen::Vector3d b = vectors.block(3 * g, j, 3, 1);
          // rows dropped as zero add up over the targets: each gets its share of the tolerance
          if (b.cwiseAbs().maxCoeff() > zero_tol / double(T)) t.position.row(g) = (p.inv(v) * b).transpose();
        }
      }
    }
    // each frame's deltas once: its normals and tangents added to every
    // target's, a few frames kept to measure bytes_saved
    const std::optional<NormalRotator> rotator = normal_rotator(b);
    const std::size_t measured = std::min(std::size_t(F), kMeasuredFrames);
    std::vector<bool> kept(std::size_t(F), false);  // the frames kept, evenly spread
    for (std::size_t i = 0; i < measured; ++i)
      kept[std::size_t(F) <= kMeasuredFrames ? i : i * (std::size_t(F) - 1) / (kMeasuredFrames - 1)] = true;
    // the normals' fitting frames (with normals or tangents) and the kept ones
    const auto need = [&](std::size_t f) { return ((any_normals || any_tangents) && fit_row[f] >= 0) || kept[f]; };
    for_frame_deltas(b, rotator ? &*rotator : nullptr, need, [&](std::size_t f, TargetDeltas&& d) {
      if (const Index r = fit_row[f]; r >= 0)
        for (Index j = 0; j < T; ++j) {
          if (any_normals) out[j].normal += M(r, j) * d.normal;
          if (any_tangents) out[j].tangent += M(r, j) * d.tangent;
        }
      if (kept[f]) frame_deltas.push_back(std::move(d));
      return true;
    });
    deltas = std::move(out);
    stats.basis_size = int(T);
    stats.basis_error = diag_len > 0 ? basis.error / diag_len : 0;
    }
  }
}

void weights_tracks(GltfBuild& b) {
  auto& content = b.content;
  auto& opt = b.opt;
  auto& frames_mode = b.frames_mode;
  auto& names = b.names;
  auto& tracks = b.tracks;
  auto& deltas = b.deltas;
  auto& coefficients = b.coefficients;
  auto& stats = b.stats;
  auto& T = b.T;
  T = b.stream_targets ? b.F : Index(deltas.size());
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
        w.one_hot = Index(offset);
        w.targets = T;
      }
      offset += c.times.size();
      tracks.push_back(std::move(w));
    }
    stats.frames = int(offset);
  }
  if (coefficients.size()) {
    names.clear();
    for (Index j = 0; j < T; ++j)
      names.push_back(b.basis_offset && j + 1 == T ? std::string("basis_offset") : "basis_" + std::to_string(j));
  }
  stats.morph_targets = int(T);
}

void start_document(GltfBuild& b) {
  auto& file = b.file;
  auto& target = b.target;
  auto& diag = b.diag;
  auto& warn = b.warn;
  auto& out = b.out;
  out = carried_document(target);
  for (const char* ext : {"EXT_mesh_gpu_instancing", "EXT_meshopt_compression"})
    if (std::find(target.extensions_used.begin(), target.extensions_used.end(), ext) != target.extensions_used.end())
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
}

void assign_nodes(GltfBuild& b) {
  auto& target = b.target;
  auto& sm = b.sm;
  auto& opt = b.opt;
  auto& stats = b.stats;
  auto& out = b.out;
  auto& out_meshes = b.out_meshes;
  auto& mesh_source = b.mesh_source;
  if (out.scenes.empty()) {
    tinygltf::Scene s;
    for (std::size_t i = 0; i < target.nodes.size(); ++i)
      if (target.nodes[i].parent < 0) s.nodes.push_back(int(i));
    out.scenes.push_back(s);
  }
  if (out.defaultScene < 0 || out.defaultScene >= int(out.scenes.size())) out.defaultScene = 0;
  tinygltf::Scene& scene = out.scenes[out.defaultScene];
  std::vector<int> users(target.meshes.size(), 0);
  for (const Node& n : target.nodes)
    if (n.mesh >= 0 && n.mesh < int(target.meshes.size())) ++users[n.mesh];
  mesh_source.resize(out.meshes.size());
  for (std::size_t m = 0; m < mesh_source.size(); ++m) mesh_source[m] = int(m);
  std::map<int, std::vector<int>> by_node;  // node -> instances, in order of appearance
  std::vector<int> node_order;
  for (std::size_t i = 0; i < sm.instances.size(); ++i) {
    if (!by_node.count(sm.instances[i].node)) node_order.push_back(sm.instances[i].node);
    by_node[sm.instances[i].node].push_back(int(i));
  }
  std::map<int, int> retargeted_users;
  for (int n : node_order) ++retargeted_users[target.nodes[n].mesh];

  std::set<int> mesh_kept_original;
  stats.instance_nodes.assign(sm.instances.size(), -1);
  stats.instance_meshes.assign(sm.instances.size(), -1);
  auto detach = [&](int n) {
    for (auto& node : out.nodes) node.children.erase(std::remove(node.children.begin(), node.children.end(), n),
                                                     node.children.end());
    scene.nodes.erase(std::remove(scene.nodes.begin(), scene.nodes.end(), n), scene.nodes.end());
  };
  for (int n : node_order) {
    const int m = target.nodes[n].mesh;
    int om = m;
    const bool all_retargeted = retargeted_users[m] == users[m];
    if (users[m] > 1 && !(all_retargeted && !mesh_kept_original.count(m))) {
      tinygltf::Mesh copy = out.meshes[m];
      out.meshes.push_back(std::move(copy));
      mesh_source.push_back(m);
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
        node.name = target.nodes[n].name;
        node.skin = target.nodes[n].skin;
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
}

void quantization_scales(GltfBuild& b) {
  auto& sm = b.sm;
  auto& opt = b.opt;
  auto& deltas = b.deltas;
  auto& out_meshes = b.out_meshes;
  const bool quantize = opt.quantize;
  if (!quantize) return;
  for (auto& [om, info] : out_meshes) {
    double s = 0;  // the largest stored position delta component of the mesh's instances
    if (!b.stream_targets) {
      for (const TargetDeltas& d : deltas)
        for (int i : info.instances) {
          const Instance& inst = sm.instances[std::size_t(i)];
          s = std::max(s, d.position.middleRows(inst.first_vertex, inst.vertex_count).cwiseAbs().maxCoeff());
        }
    }
    info.scale = s;
  }
  if (b.stream_targets) {
    // the positions alone, a block of frames at a time: a pass before the
    // targets are written (they are stored divided by the scale)
    std::vector<Points> block;
    for (std::size_t at = 0; at < std::size_t(b.F); at += block.size()) {
      Diagnostics::check_interrupt();
      block.resize(std::min(kWriteBlock, std::size_t(b.F) - at));
      read_frames(b, at, block);
      for (const Points& shape : block)
        for (auto& [om, info] : out_meshes)
          for (int i : info.instances) {
            const Instance& inst = sm.instances[std::size_t(i)];
            for (int v = 0; v < inst.vertex_count; ++v)
              info.scale = std::max(info.scale, position_delta(b, b.placed[std::size_t(i)], v, inst.first_vertex + v,
                                                               shape).cwiseAbs().maxCoeff());
          }
    }
  }
  for (auto& [om, info] : out_meshes)
    if (!(info.scale > 0)) info.scale = 1.0;
}

void place_quantized_meshes(GltfBuild& b) {
  auto& opt = b.opt;
  auto& stats = b.stats;
  auto& out = b.out;
  auto& out_meshes = b.out_meshes;
  auto& skin_source = b.skin_source;
  auto& skin_scale = b.skin_scale;
  skin_source.resize(out.skins.size());
  for (std::size_t k = 0; k < skin_source.size(); ++k) skin_source[k] = int(k);
  if (opt.quantize) {
    for (auto& [om, info] : out_meshes) {
      const double s = info.scale;
      tinygltf::Node& node = out.nodes[info.node];
      if (info.skinned && opt.keep_target_rig && node.skin >= 0) {
        int sk = node.skin;
        bool shared = false;
        for (std::size_t i = 0; i < out.nodes.size(); ++i)
          if (int(i) != info.node && out.nodes[i].skin == sk) shared = true;
        if (shared || skin_scale.count(sk)) {
          tinygltf::Skin copy = out.skins[std::size_t(sk)];
          out.skins.push_back(std::move(copy));
          skin_source.push_back(skin_source[std::size_t(sk)]);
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
}

void write_skins(GltfBuild& b) {
  auto& target = b.target;
  auto& out = b.out;
  auto& bb = b.bb;
  auto& skin_source = b.skin_source;
  auto& skin_scale = b.skin_scale;
  {
    std::vector<int> remap(out.skins.size(), -1), kept_source;
    std::vector<tinygltf::Skin> kept;
    for (std::size_t s = 0; s < out.skins.size(); ++s) {
      bool used = false;
      for (const auto& n : out.nodes) used = used || n.skin == int(s);
      if (!used) continue;
      remap[s] = int(kept.size());
      kept.push_back(out.skins[s]);
      kept_source.push_back(skin_source[s]);
    }
    for (auto& n : out.nodes)
      if (n.skin >= 0) n.skin = remap[n.skin];
    std::map<int, double> scale2;
    for (auto [s, v] : skin_scale)
      if (remap[s] >= 0) scale2[remap[s]] = v;
    skin_scale = scale2;
    out.skins = kept;
    // inverse bind matrices from the Asset, times the quantization scale
    for (std::size_t s = 0; s < out.skins.size(); ++s) {
      const Skin& skin = target.skins[std::size_t(kept_source[s])];
      const auto it = skin_scale.find(int(s));
      const double scale = it == skin_scale.end() ? 1.0 : it->second;
      Eigen::MatrixXd ibm(Index(skin.joints.size()), 16);
      for (std::size_t j = 0; j < skin.joints.size(); ++j) {
        Eigen::Matrix4d M = skin.inverse_bind_matrices[j];
        M.leftCols<3>() *= scale;
        ibm.row(Index(j)) = Eigen::Map<const Eigen::RowVectorXd>(M.data(), 16);  // column-major, as glTF
      }
      out.skins[s].inverseBindMatrices = bb.add_floats(ibm, TINYGLTF_TYPE_MAT4, 0, false);
    }
  }
}

void write_meshes(GltfBuild& b) {
  auto& target = b.target;
  auto& sm = b.sm;
  auto& content = b.content;
  auto& opt = b.opt;
  auto& placed = b.placed;
  auto& T = b.T;
  auto& out = b.out;
  auto& bb = b.bb;
  auto& out_meshes = b.out_meshes;
  auto& mesh_source = b.mesh_source;
  const std::vector<double> default_weights =
      content.default_weights.empty() ? std::vector<double>(std::size_t(T), 0.0) : content.default_weights;
  for (std::size_t mi = 0; mi < out.meshes.size(); ++mi) {
    tinygltf::Mesh& mesh = out.meshes[mi];
    const Mesh& source = target.meshes[std::size_t(mesh_source[mi])];
    auto rit = out_meshes.find(int(mi));
    const OutMesh* info = rit == out_meshes.end() ? nullptr : &rit->second;
    const bool drop_rig = info && info->skinned && !opt.keep_target_rig;
    const double s = info ? info->scale : 1.0;
    for (std::size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
      tinygltf::Primitive& p = mesh.primitives[pi];
      const Primitive& ap = source.primitives[pi];
      auto format = [&](const std::string& name) {
        auto it = ap.formats.find(name);
        return it == ap.formats.end() ? AttributeFormat{} : it->second;
      };
      int inst_index = -1;
      if (info)
        for (int i : info->instances)
          if (sm.instances[i].primitive == int(pi)) inst_index = i;
      // a skinned primitive written without its rig: its base is the world rest
      const Placed* wb = inst_index >= 0 && placed[inst_index].world_base ? &placed[inst_index] : nullptr;
      p.attributes.clear();
      p.targets.clear();
      p.extensions.erase("KHR_draco_mesh_compression");
      // POSITION: retargeted meshes in float, divided by the quantization scale
      p.attributes["POSITION"] =
          info ? bb.add_floats((wb ? wb->position : Eigen::MatrixXd(ap.position)) / s, TINYGLTF_TYPE_VEC3,
                               TINYGLTF_TARGET_ARRAY_BUFFER, true)
               : bb.add_values(ap.position, TINYGLTF_TYPE_VEC3, format("POSITION"), TINYGLTF_TARGET_ARRAY_BUFFER, true);
      if (wb && wb->normal.rows())
        p.attributes["NORMAL"] =
            bb.add_floats(wb->normal.leftCols(3), TINYGLTF_TYPE_VEC3, TINYGLTF_TARGET_ARRAY_BUFFER, false);
      else if (ap.normal.rows())
        p.attributes["NORMAL"] =
            bb.add_values(ap.normal, TINYGLTF_TYPE_VEC3, format("NORMAL"), TINYGLTF_TARGET_ARRAY_BUFFER, false);
      if (wb && wb->tangent.rows() && wb->tangent.cols() == 4)
        p.attributes["TANGENT"] = bb.add_floats(wb->tangent, TINYGLTF_TYPE_VEC4, TINYGLTF_TARGET_ARRAY_BUFFER, false);
      else if (ap.tangent.rows())
        p.attributes["TANGENT"] =
            bb.add_values(ap.tangent, TINYGLTF_TYPE_VEC4, format("TANGENT"), TINYGLTF_TARGET_ARRAY_BUFFER, false);
      if (ap.joints.cols() && !drop_rig) {
        // skin weights renormalized over all sets (single-precision sums as
        // close to 1 as they get); joints of zero weights zeroed
        Eigen::MatrixXd weights = ap.weights;
        for (Index v = 0; v < weights.rows(); ++v) {
          const double sum = weights.row(v).sum();
          if (sum > 0) weights.row(v) /= sum;
          else weights(v, 0) = 1.0;
          Eigen::VectorXf wf = weights.row(v).transpose().cast<float>();
          Index big;
          wf.maxCoeff(&big);
          float rest = 0;
          for (Index c = 0; c < wf.size(); ++c)
            if (c != big) rest += wf(c);
          wf(big) = 1.0f - rest;
          weights.row(v) = wf.cast<double>().transpose();
        }
        Eigen::MatrixXd joints = ap.joints.cast<double>();
        for (Index v = 0; v < joints.rows(); ++v)
          for (Index c = 0; c < joints.cols(); ++c)
            if (weights(v, c) == 0.0) joints(v, c) = 0;
        for (Index k = 0; 4 * k < joints.cols(); ++k) {
          const std::string set = std::to_string(k);
          AttributeFormat jf = format("JOINTS_" + set);
          if (jf.component == ComponentType::Float) jf.component = ComponentType::UInt16;  // no document
          p.attributes["JOINTS_" + set] =
              bb.add_values(joints.middleCols(4 * k, 4), TINYGLTF_TYPE_VEC4, jf, TINYGLTF_TARGET_ARRAY_BUFFER, false);
          p.attributes["WEIGHTS_" + set] = bb.add_floats(weights.middleCols(4 * k, 4), TINYGLTF_TYPE_VEC4,
                                                         TINYGLTF_TARGET_ARRAY_BUFFER, false);
        }
      }
      for (const VertexAttribute& va : ap.other_attributes) {
        const Index c = va.values.cols();
        const int type = va.matrix ? (c == 4 ? TINYGLTF_TYPE_MAT2 : c == 9 ? TINYGLTF_TYPE_MAT3 : TINYGLTF_TYPE_MAT4)
                         : c == 1  ? TINYGLTF_TYPE_SCALAR
                         : c == 2  ? TINYGLTF_TYPE_VEC2
                         : c == 3  ? TINYGLTF_TYPE_VEC3
                                   : TINYGLTF_TYPE_VEC4;
        p.attributes[va.name] = bb.add_values(va.values, type, va.format, TINYGLTF_TARGET_ARRAY_BUFFER, false);
      }
      // indices: triangles (strips and fans written as triangle lists); points
      // and lines as stored
      p.indices = -1;
      if (ap.triangles.rows()) {
        std::vector<std::uint32_t> idx(std::size_t(ap.triangles.size()));
        for (Index f = 0; f < ap.triangles.rows(); ++f)
          for (int k = 0; k < 3; ++k) idx[std::size_t(3 * f + k)] = std::uint32_t(ap.triangles(f, k));
        p.indices = bb.add_indices(idx);
        p.mode = TINYGLTF_MODE_TRIANGLES;
      } else {
        p.mode = ap.mode;
        if (!ap.indices.empty()) p.indices = bb.add_indices(ap.indices);
      }

      if (!info) {
        // not retargeted: its own morph targets, as decoded
        for (const MorphTarget& t : ap.targets) {
          std::map<std::string, int> target_attrs;
          if (t.position.rows())
            target_attrs["POSITION"] = bb.add_floats(t.position, TINYGLTF_TYPE_VEC3, TINYGLTF_TARGET_ARRAY_BUFFER, true);
          if (t.normal.rows())
            target_attrs["NORMAL"] = bb.add_floats(t.normal, TINYGLTF_TYPE_VEC3, TINYGLTF_TARGET_ARRAY_BUFFER, false);
          if (t.tangent.rows())
            target_attrs["TANGENT"] = bb.add_floats(t.tangent, TINYGLTF_TYPE_VEC3, TINYGLTF_TARGET_ARRAY_BUFFER, false);
          p.targets.push_back(target_attrs);
        }
        continue;
      }
      b.retargeted.push_back({int(mi), int(pi), &ap, inst_index, s});
    }
    if (!info) continue;
    mesh.weights = default_weights;
    // extras an object, for the targetNames the document's JSON gets (write_targets)
    tinygltf::Value::Object extras;
    if (mesh.extras.IsObject())
      for (const auto& key : mesh.extras.Keys()) extras[key] = mesh.extras.Get(key);
    mesh.extras = tinygltf::Value(extras);
    b.deferred.name_meshes.push_back(int(mi));
  }
}

void write_targets(GltfBuild& b) {
  // every target's accessors and views kept as JSON text (thousands for a
  // long clip), numbered after everything the model holds
  b.bb.defer();
  b.deferred.targets.resize(b.retargeted.size());
  for (std::size_t r = 0; r < b.retargeted.size(); ++r) {
    b.deferred.targets[r].mesh = b.retargeted[r].mesh;
    b.deferred.targets[r].primitive = b.retargeted[r].primitive;
  }
  for_each_target(b, [&](std::size_t, const TargetDeltas& d) {
    for (std::size_t r = 0; r < b.retargeted.size(); ++r) {
      const GltfBuild::Retargeted& rt = b.retargeted[r];
      nlohmann::json attrs = nlohmann::json::object();
      for (const auto& [name, accessor] : add_target(b.bb, b, d, rt.inst_index, *rt.source, rt.scale, b.stats))
        attrs[name] = accessor;
      b.deferred.targets[r].elements += attrs.dump();
      b.deferred.targets[r].elements += '\n';
    }
  });
  for (const std::string& n : b.names) {
    b.deferred.names += nlohmann::json(n).dump();
    b.deferred.names += '\n';
  }
}

void embed_images(GltfBuild& b) {
  auto& file = b.file;
  auto& target = b.target;
  auto& diag = b.diag;
  auto& warn = b.warn;
  auto& out = b.out;
  auto& bb = b.bb;
  for (std::size_t i = 0; i < out.images.size(); ++i) {
    std::string mime;
    std::vector<unsigned char> bytes;
    try {
      bytes = image_bytes(target.document->model, int(i), target.document->base_dir, file, &mime);
    } catch (const InputError& e) {
      // an unreadable external image stays a reference, as in the input
      const std::string& uri = out.images[i].uri;
      if (uri.empty() || tinygltf::IsDataURI(uri)) throw;
      if (warn) diag.warn(std::string(e.what()) + "; the output keeps its URI '" + uri + "'");
      continue;
    }
    tinygltf::Image& img = out.images[i];
    img.bufferView = bb.add_view(bytes.data(), bytes.size());
    img.mimeType = mime;
    img.uri.clear();
    img.image.clear();
  }
}

void write_animations(GltfBuild& b) {
  auto& opt = b.opt;
  auto& tracks = b.tracks;
  auto& stats = b.stats;
  auto& out = b.out;
  auto& bb = b.bb;
  auto& out_meshes = b.out_meshes;
  for (const WeightsTrack& w : tracks) {
    tinygltf::Animation anim;
    anim.name = w.name;
    Eigen::MatrixXd times(Index(w.times.size()), 1);
    for (std::size_t i = 0; i < w.times.size(); ++i) times(Index(i), 0) = w.times[i];
    const int input = bb.add_floats(times, TINYGLTF_TYPE_SCALAR, 0, true);
    DeltaResult output;
    if (w.one_hot >= 0) {
      std::vector<std::pair<std::size_t, float>> ones;
      for (std::size_t i = 0; i < w.times.size(); ++i)
        ones.push_back({i * std::size_t(w.targets) + std::size_t(w.one_hot) + i, 1.0f});
      output = bb.add_scalars(w.times.size() * std::size_t(w.targets), ones, opt.sparse);
    } else {
      std::vector<float> values(std::size_t(w.values.size()));
      for (Index r = 0; r < w.values.rows(); ++r)
        for (Index c = 0; c < w.values.cols(); ++c) values[std::size_t(r * w.values.cols() + c)] = float(w.values(r, c));
      output = bb.add_scalars(values, opt.sparse);
    }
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
}

void finish_document(GltfBuild& b) {
  auto& opt = b.opt;
  auto& out = b.out;
  auto& bb = b.bb;
  if (opt.quantize) {
    for (auto* list : {&out.extensionsUsed, &out.extensionsRequired})
      if (std::find(list->begin(), list->end(), "KHR_mesh_quantization") == list->end())
        list->push_back("KHR_mesh_quantization");
  }
  out.asset.version = "2.0";
  out.asset.generator = std::string("dtx ") + version();
  out.buffers[0].data = std::move(bb.data());
  b.deferred.arrays = bb.take_deferred();
  b.deferred.nonfinite = bb.deferred_nonfinite();
}

std::map<std::string, int> add_target(BufferBuilder& bb, const GltfBuild& b, const TargetDeltas& delta,
                                      int inst_index, const Primitive& ap, double s, WriteStats& stats) {
  const SceneMesh& sm = b.sm;
  const WriteOptions& opt = b.opt;
  const std::vector<Placed>& placed = b.placed;
  const int vcount = int(ap.position.rows());
  const bool has_normal = ap.normal.rows() > 0, has_tangent = ap.tangent.rows() > 0;
  std::map<std::string, int> target_attrs;
  DeltaFormat pos_format;
  pos_format.component_type = opt.quantize ? TINYGLTF_COMPONENT_TYPE_SHORT : TINYGLTF_COMPONENT_TYPE_FLOAT;
  pos_format.allow_sparse = opt.sparse;
  pos_format.min_max = true;
  Eigen::MatrixX3d pd = Eigen::MatrixX3d::Zero(vcount, 3), nd, td;
  if (inst_index >= 0) {
    const Instance& inst = sm.instances[inst_index];
    pd = delta.position.middleRows(inst.first_vertex, inst.vertex_count) / s;
    if (has_normal && delta.normal.rows()) {
      nd = delta.normal.middleRows(inst.first_vertex, inst.vertex_count);
      for (Index v = 0; v < nd.rows(); ++v)
        if (nd.row(v).cwiseAbs().maxCoeff() <= 1e-6) nd.row(v).setZero();
    }
    if (has_tangent && delta.tangent.rows()) {
      td = delta.tangent.middleRows(inst.first_vertex, inst.vertex_count);
      for (Index v = 0; v < td.rows(); ++v)
        if (td.row(v).cwiseAbs().maxCoeff() <= 1e-6) td.row(v).setZero();
    }
  }
  auto add = [&](const char* name, const Eigen::MatrixX3d& d, const DeltaFormat& f) {
    DeltaResult r = bb.add_delta(d, f);
    stats.sparse_accessors += r.sparse;
    stats.zero_accessors += r.zero;
    target_attrs[name] = r.accessor;
  };
  add("POSITION", pd, pos_format);
  for (auto [name, d] : {std::pair<const char*, Eigen::MatrixX3d*>{"NORMAL", &nd}, {"TANGENT", &td}}) {
    if (!d->rows()) continue;
    DeltaFormat f;
    f.allow_sparse = opt.sparse;
    f.component_type = TINYGLTF_COMPONENT_TYPE_FLOAT;
    if (opt.quantize) {
      f.component_type = TINYGLTF_COMPONENT_TYPE_BYTE;
      const Eigen::MatrixXd& base = d == &nd ? placed[inst_index].normal : placed[inst_index].tangent;
      *d = fit_unit_range(base, *d);
    }
    add(name, *d, f);
  }
  return target_attrs;
}

std::size_t basis_bytes_saved(const GltfBuild& b) {
  if (b.frame_deltas.empty()) return 0;
  // the same morph accessors and weights outputs, per frame and per basis
  // vector, each set encoded into a scratch buffer and measured with its JSON
  auto measure = [&](const std::vector<TargetDeltas>& deltas, const std::vector<Eigen::MatrixXd>& weights) -> std::size_t {
    tinygltf::Model m;
    m.asset.version = "2.0";
    m.buffers.resize(1);
    BufferBuilder sb(m);
    WriteStats ignored;
    std::size_t names = 0;
    for (const auto& [om, info] : b.out_meshes) {
      const Mesh& mesh = b.target.meshes[std::size_t(b.mesh_source[std::size_t(om)])];
      tinygltf::Mesh gm;
      for (std::size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
        int inst_index = -1;
        for (int i : info.instances)
          if (b.sm.instances[std::size_t(i)].primitive == int(pi)) inst_index = i;
        tinygltf::Primitive gp;
        for (const TargetDeltas& d : deltas)
          gp.targets.push_back(add_target(sb, b, d, inst_index, mesh.primitives[pi], info.scale, ignored));
        gm.primitives.push_back(gp);
      }
      gm.weights.assign(deltas.size(), 0.0);
      m.meshes.push_back(gm);
      names += deltas.size() * 12;  // targetNames entries, "clip/frame_NNN"-sized
    }
    for (const Eigen::MatrixXd& w : weights) {
      std::vector<float> values(std::size_t(w.size()));
      for (Index r = 0; r < w.rows(); ++r)
        for (Index c = 0; c < w.cols(); ++c) values[std::size_t(r * w.cols() + c)] = float(w(r, c));
      sb.add_scalars(values, b.opt.sparse);
    }
    m.buffers[0].data = std::move(sb.data());
    const std::size_t bin = m.buffers[0].data.size();
    m.buffers[0].data.clear();
    tinygltf::TinyGLTF io;
    std::ostringstream json;
    io.WriteGltfSceneToStream(&m, json, false, false);
    return bin + json.str().size() + names;
  };
  // per frame: the targets measured a chunk at a time (bounded scratch
  // memory for long clips), the one-hot weights (one nonzero a key) counted
  std::vector<Eigen::MatrixXd> basis;
  std::size_t offset = 0, frames = 0;
  const std::size_t F = std::size_t(b.F);
  for (const OutputClip& c : b.content.clips) {
    const Index n = Index(c.times.size());
    frames += BufferBuilder::scalars_bytes(std::size_t(n) * F, std::size_t(n), b.opt.sparse);
    basis.push_back(b.coefficients.middleRows(Index(offset), n));
    offset += std::size_t(n);
  }
  // more than kMeasuredFrames frames: that many of them evenly spread
  // (fit_delta_basis kept them), scaled up: an estimate
  frames += std::size_t(double(measure(b.frame_deltas, {})) * double(F) / double(b.frame_deltas.size()));
  const std::size_t fitted = measure(b.deltas, basis);
  return frames > fitted ? frames - fitted : 0;
}

}  // namespace dtx
