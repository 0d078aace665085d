#pragma once
//! \file write.h
//! Write stage: the target's scene as glTF 2.0 (.glb, or .gltf + .bin) with
//! the retargeted animation stored as morph targets on the selected meshes
//! and weights animations that play them. See docs/output.md.

#include <cstddef>
#include <string>
#include <vector>

#include "dtx/asset.h"
#include "dtx/diagnostics.h"
#include "dtx/mesh.h"
#include "dtx/sample.h"

namespace dtx {

struct WriteOptions {
  enum class Mode {
    Frames,   //!< one morph target per frame; per clip a weights animation playing them in order
    Targets,  //!< one morph target per source morph target; source weights animations copied
  };
  Mode mode = Mode::Frames;
  //! Frames mode: Linear blends consecutive frames, Step holds each frame
  //! (CubicSpline is refused: UsageError).
  Interpolation interpolation = Interpolation::Linear;
  //! KHR_mesh_quantization: POSITION deltas as normalized int16 with a per-mesh
  //! scale carried by the node (or the inverse bind matrices); NORMAL/TANGENT
  //! deltas as normalized int8 where they fit.
  bool quantize = false;
  //! Frames mode: > 0 replaces the per-frame targets by the smallest SVD basis
  //! reproducing every frame within max_error times the rest bbox diagonal
  //! (worst vertex); the weights animations then hold basis coefficients.
  double max_error = 0;
  enum class Weights {
    Signed,       //!< basis coefficients as they come, in [-1, 1]
    Nonnegative,  //!< every weight in [0, 1] (importers that clamp shape keys play it): negative
                  //!< coefficient columns shifted, the shift folded into one more target at weight 1
  };
  //! With a basis (max_error > 0 and a basis smaller than the frames): how its weights are written.
  Weights weights = Weights::Nonnegative;
  //! Skinned targets: keep the skin (joints set to the bind pose, weights
  //! renormalized) instead of writing the bind-pose mesh without it.
  bool keep_target_rig = false;
  //! Write each morph accessor (and weights output) sparse where that is smaller.
  bool sparse = true;
  //! Delta rows whose largest component is at most this times the rest bbox
  //! diagonal are written as exact zeros (so they can be left out of sparse
  //! accessors).
  double zero_tolerance = 1e-7;
};

//! Frames mode: one clip of posed copies of the SceneMesh (world space, the
//! SceneMesh's vertex order), one per time.
struct OutputClip {
  std::string name;
  std::vector<double> times;   //!< seconds, strictly increasing
  std::vector<Points> frames;  //!< each #V(SceneMesh) by 3
};

//! Targets mode: the SceneMesh with one morph target fully applied.
struct OutputTarget {
  std::string name;
  Points shape;  //!< #V(SceneMesh) by 3, world space
};

//! Frames mode, streamed: the frames of every clip in order (clip 0's first,
//! then clip 1's...), read back a block at a time, so the writer never holds a
//! whole clip. Given in OutputContent::frames, the clips' `frames` stay empty
//! and their `times` say how many frames each has.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  //! Frames in all.
  virtual std::size_t size() const = 0;
  //! Frames [first, first + out.size()) into out, each #V(SceneMesh) by 3.
  //! \throw WriteError (or the error of whatever holds them) when they cannot be read
  virtual void read(std::size_t first, std::vector<Points>& out) const = 0;
};

struct OutputContent {
  std::vector<OutputClip> clips;             //!< frames mode
  //! Frames mode: when set, every frame comes from here (OutputClip::frames empty).
  const FrameSource* frames = nullptr;
  std::vector<OutputTarget> targets;         //!< targets mode
  //! Targets mode: the source's weights animations, played on every
  //! retargeted node. Each animation's first Weights channel is used (node
  //! ignored): input key times, output one row per key (three per key for
  //! CUBICSPLINE: in-tangent, value, out-tangent), one column per target.
  std::vector<Animation> animations;
  std::vector<double> default_weights;       //!< targets mode: mesh.weights (empty: zeros)
};

struct WriteStats {
  std::size_t bytes = 0;         //!< total bytes written (.glb, or .gltf + .bin)
  int morph_targets = 0;         //!< morph targets per retargeted mesh
  int frames = 0;                //!< frames written (frames mode)
  int basis_size = 0;            //!< max_error > 0: basis targets written (with nonnegative weights, the offset target included); 0 when no basis smaller than the frames meets max_error
  double basis_error = 0;        //!< max_error > 0: worst vertex error / bbox diagonal
  std::size_t bytes_saved = 0;   //!< max_error > 0: bytes saved against one target per frame
  int sparse_accessors = 0;      //!< morph/weights accessors written sparse
  int zero_accessors = 0;        //!< morph accessors all zero (written without data)
  std::vector<int> instance_nodes;   //!< per SceneMesh instance: output node index
  std::vector<int> instance_meshes;  //!< per SceneMesh instance: output mesh index
};

//! Writes the target's scene with the retargeted animation to path: `.glb`
//! or `.gltf` (+ `<stem>.bin` beside it), chosen by extension. Atomic: on any
//! failure nothing is left at path (nor at the .bin).
//! \param target the target asset as read (its document carries materials,
//!   textures and the rest; static formats get a default material)
//! \param target_mesh the target's selected instances (sample::scene_mesh)
//! \throw UsageError (content does not match mode/mesh), UnsupportedError,
//!   WriteError
WriteStats write_gltf(const std::string& path, const Asset& target, const SceneMesh& target_mesh,
                      const OutputContent& content, const WriteOptions& options, Diagnostics& diag);

//! The same file as write_gltf, as bytes (GLB when binary, else the .gltf JSON
//! with its buffer embedded as a data URI); nothing is written to disk.
std::string gltf_bytes(const Asset& target, const SceneMesh& target_mesh, const OutputContent& content,
                       const WriteOptions& options, bool binary, Diagnostics& diag,
                       WriteStats* stats = nullptr);

}  // namespace dtx
