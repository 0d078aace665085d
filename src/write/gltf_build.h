#pragma once
// Internal: the steps of the glTF writer (write_gltf.cpp's build() calls them
// in this order; each reads what the earlier ones left in GltfBuild). The
// geometry comes from the Asset and the transferred content only; the
// target's document (when it has one) is copied for what the Asset does not
// hold (materials, textures, images, extensions, extras).

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "dtx/write.h"
#include "tinygltf.h"
#include "buffer_builder.h"

namespace dtx {

using Eigen::Index;

// One retargeted primitive placed by one output node. A world-space delta d
// of vertex v is stored as inv(v) * d: the placement's linear part is one
// matrix for a node-placed mesh, one per vertex for a skinned mesh that keeps
// its rig (the blended joint matrices at rest), the identity for a skinned
// mesh written without its rig (its base is rewritten as the world rest).
struct Placed {
  int instance = -1;
  Eigen::Matrix3d Ainv = Eigen::Matrix3d::Identity();  // inverse linear part of the placement
  Eigen::Matrix3d A = Eigen::Matrix3d::Identity();
  std::vector<Eigen::Matrix3d> Av, Avinv;  // per vertex (skinned, rig kept); empty: A for every vertex
  bool world_base = false;                 // base attributes below are world space and replace the stored ones
  Eigen::MatrixXd position, normal, tangent;  // base attributes, normal/tangent may be empty
  const Eigen::Matrix3d& lin(Index v) const { return Av.empty() ? A : Av[std::size_t(v)]; }
  const Eigen::Matrix3d& inv(Index v) const { return Avinv.empty() ? Ainv : Avinv[std::size_t(v)]; }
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
  // one target per frame: values is empty and key i plays target one_hot + i
  // alone (of targets), so frames x frames weights are never held dense
  Index one_hot = -1, targets = 0;
};

// A retargeted output mesh: the node that places it and its instances.
struct OutMesh {
  int node = -1;  // placement node
  int source_node = -1;
  bool skinned = false;
  std::vector<int> instances;
  double scale = 1.0;  // quantization scale
};

// What the document's JSON gets beyond the tinygltf model (document_json
// writes it in): the targets' buffer views and accessors, each retargeted
// primitive's targets and each retargeted mesh's extras.targetNames, as JSON
// text, one element a line, so that a long clip's thousands of targets are
// never tinygltf objects nor a JSON tree.
struct DeferredJson {
  BufferBuilder::Deferred arrays;  // appended to bufferViews and accessors
  struct List {
    int mesh = -1, primitive = -1;
    std::string elements;
  };
  std::vector<List> targets;     // meshes[mesh].primitives[primitive].targets
  std::vector<int> name_meshes;  // meshes[m].extras.targetNames = names
  std::string names;
  std::optional<BufferBuilder::NonFinite> nonfinite;  // the first non-finite float of the deferred accessors
};

// What the steps share, filled top to bottom.
struct GltfBuild {
  //! sink: where the buffer's bytes go as they are made (null: in memory)
  GltfBuild(const Asset& input, const SceneMesh& scene, const OutputContent& c, const WriteOptions& o, Diagnostics& d,
            bool w, detail::ScratchFile* sink = nullptr);
  GltfBuild(const GltfBuild&) = delete;

  // inputs
  Asset normals_added;  // static formats: the target with area-weighted normals
  const Asset& target;  // the Asset every step reads geometry from
  const SceneMesh& sm;
  const OutputContent& content;
  const WriteOptions& opt;
  Diagnostics& diag;
  bool warn;          // false: no warnings (a measuring build)
  std::string file;   // for messages
  bool frames_mode;

  // check_content
  Index V = 0;
  std::vector<const Points*> shapes;  // targets mode: one per target
  // frames mode: every frame, read a block at a time (read_frames), from
  // OutputContent::frames or the clips' frames in memory (owned_frames)
  const FrameSource* frames = nullptr;
  std::unique_ptr<FrameSource> owned_frames;
  Index F = 0;                        // frames (frames mode)
  std::vector<std::size_t> clip_end;  // frames mode: per clip, the index after its last frame
  std::vector<std::string> names;     // target names
  std::vector<WeightsTrack> tracks;   // targets mode: the source's weights animations
  double diag_len = 0, zero_tol = 0;
  // place_instances
  std::vector<Placed> placed;  // per instance
  bool any_normals = false, any_tangents = false;
  Eigen::MatrixX3d rest_normals;  // world rest normals, SceneMesh order
  // compute_deltas, fit_delta_basis, weights_tracks
  std::vector<TargetDeltas> deltas;        // one per written target (none when stream_targets)
  // frames mode, one target per frame: each frame's deltas are made from the
  // frames as its targets are written (for_each_target), never all held
  bool stream_targets = false;
  std::vector<TargetDeltas> frame_deltas;  // with a basis: up to 64 of the per-frame deltas it replaced, evenly spread (bytes_saved)
  Eigen::MatrixXd coefficients;            // frames by targets (basis); empty: one target per frame
  bool basis_offset = false;               // nonnegative weights: the last basis target is the offset (weight 1)
  Index T = 0;                             // targets written per retargeted mesh
  WriteStats stats;
  // start_document onwards
  tinygltf::Model out;
  BufferBuilder bb;
  std::map<int, OutMesh> out_meshes;  // output mesh index -> retargeted data
  std::vector<int> mesh_source;       // output mesh -> Asset mesh
  std::vector<int> skin_source;       // output skin -> Asset skin
  std::map<int, double> skin_scale;   // output skin index -> quantization scale
  // write_meshes: the retargeted primitives, whose targets write_targets adds last
  struct Retargeted {
    int mesh = -1, primitive = -1;  // output mesh and primitive
    const Primitive* source = nullptr;
    int inst_index = -1;  // -1: a primitive of a retargeted mesh outside the selection (zero targets)
    double scale = 1.0;
  };
  std::vector<Retargeted> retargeted;
  DeferredJson deferred;
};

//! Frames mode: frames [first, first + out.size()) of all clips, each checked
//! (vertex count, finite). \throw UsageError naming the clip and frame
void read_frames(const GltfBuild& b, std::size_t first, std::vector<Points>& out);
//! Frames read per block by the steps that visit every frame.
constexpr std::size_t kWriteBlock = 64;

//! Checks the instances against the Asset and the content against the mode;
//! collects the target shapes, their names and (targets mode) weights tracks.
void check_content(GltfBuild& b);
//! Per instance: the placement (node world matrix, per-vertex rest joint
//! blend, or the world rest for a rig-less skinned mesh) and base attributes.
void place_instances(GltfBuild& b);
//! Per target: position deltas in stored space, normals and tangents rotated
//! with their triangles (morph_normals.h); with one target per frame, only
//! stream_targets set (the deltas are made as they are written).
void compute_deltas(GltfBuild& b);
//! max_error > 0: replaces the per-frame deltas by the smallest SVD basis.
void fit_delta_basis(GltfBuild& b);
//! Frames mode: one weights track per clip (one-hot per frame, or basis coefficients).
void weights_tracks(GltfBuild& b);
//! The output document: the target's (or one built from the Asset), no data.
void start_document(GltfBuild& b);
//! One mesh per retargeted node (shared meshes copied), skinned ones at a root.
void assign_nodes(GltfBuild& b);
//! opt.quantize: per retargeted mesh, the largest position delta component.
void quantization_scales(GltfBuild& b);
//! opt.quantize: the scale carried by each mesh's node (or a child, or the skin).
void place_quantized_meshes(GltfBuild& b);
//! Drops unused skins; inverse bind matrices from the Asset, times any scale.
void write_skins(GltfBuild& b);
//! Every primitive from the Asset's decoded data (the retargeted ones' targets
//! are write_targets').
void write_meshes(GltfBuild& b);
//! Images embedded as buffer views (an unreadable external one keeps its URI).
void embed_images(GltfBuild& b);
//! One weights animation per track, one channel per retargeted node.
void write_animations(GltfBuild& b);
//! The retargeted primitives' morph targets, target by target (each target's
//! accessors for every primitive together, so streamed frames are visited
//! once), last: their views and accessors are deferred (DeferredJson).
void write_targets(GltfBuild& b);
//! Extensions, generator, the buffer.
void finish_document(GltfBuild& b);

//! The accessors of one morph target of one retargeted primitive (inst_index
//! < 0: a primitive of a retargeted mesh outside the selection, all zero).
std::map<std::string, int> add_target(BufferBuilder& bb, const GltfBuild& b, const TargetDeltas& deltas,
                                      int inst_index, const Primitive& prim, double scale, WriteStats& stats);

//! With a basis: the bytes one target per frame would take beyond what the
//! basis takes (targets' accessors, weights outputs and their JSON), from
//! encoding both sets of targets once more into scratch buffers, not from a
//! second build. 0 without a basis.
std::size_t basis_bytes_saved(const GltfBuild& b);

}  // namespace dtx
