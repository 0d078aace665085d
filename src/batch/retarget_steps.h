#pragma once
// The steps of retarget() (src/batch/pipeline.cpp), declared in the order it
// calls them: load sides -> select clips -> sample -> correspondence ->
// transfer -> quality gate -> write. Each step takes what it needs and
// returns what it makes; a step that records figures takes the RunReport.

#include <Eigen/Core>
#include <functional>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "frame_spill.h"
#include "pipeline_util.h"
#include "dtx/correspond.h"
#include "dtx/correspondence.h"
#include "dtx/pipeline.h"
#include "dtx/transfer.h"
#include "dtx/sample.h"
#include "dtx/write.h"

namespace dtx {

// Values computed once per process and shared by every job that needs them.
class SharedWork {
 public:
  template <class T>
  std::shared_ptr<const T> get(const std::string& key, const std::function<std::shared_ptr<const T>()>& make) {
    std::shared_future<std::shared_ptr<const void>> future;
    std::promise<std::shared_ptr<const void>> promise;
    bool mine = false;
    {
      std::lock_guard lock(mutex_);
      auto it = items_.find(key);
      if (it == items_.end()) {
        future = promise.get_future().share();
        items_.emplace(key, future);
        mine = true;
      } else {
        future = it->second;
      }
    }
    if (mine) {
      try {
        promise.set_value(make());
      } catch (...) {
        promise.set_exception(std::current_exception());
        std::lock_guard lock(mutex_);
        items_.erase(key);  // a later job may retry (e.g. after a transient write error)
      }
    }
    return std::static_pointer_cast<const T>(future.get());
  }

 private:
  std::mutex mutex_;
  std::map<std::string, std::shared_future<std::shared_ptr<const void>>> items_;
};

}  // namespace dtx

namespace dtx::detail {

// --- load sides (read + prepare) -------------------------------------------

struct Sides {
  Side source, target;
};

// Reads both files within the memory budget; when nothing selects the
// target's nodes and the target has the source's topology in the source's
// nodes, the target takes that node set (a self-transfer needs no options).
// Records the inputs and the mesh counts.
Sides load_sides(const RetargetSettings& s, Diagnostics& diag, RunReport& report);

// --- select clips -----------------------------------------------------------

struct ClipSelection {
  std::vector<int> animations;  // of the source asset; empty with --source-frames
  bool targets_mode = false;    // transfer the morph targets (and keep the weights animations)
};

// \throw UsageError naming an unknown --animation
ClipSelection select_clips(const RetargetSettings& s, const Side& source);

// Refuses (ResourceError) frames that would not fit the memory budget.
void check_frame_budget(const RetargetSettings& s, const Side& src, const Side& tgt, double budget);

// --- sample -----------------------------------------------------------------

struct Frames {
  // frames mode: the clips' names and times; their frames are made a block at
  // a time by stream_frames, from the samplers or the pose files
  std::vector<OutputClip> clips;
  std::vector<ClipSampler> samplers;       // sampled clips, one per clip
  std::vector<std::string> pose_files;     // --source-frames: one clip, one file a frame
  std::vector<std::string> target_names;     // targets mode
  std::vector<Points> target_poses;          // targets mode: source poses, then transferred
  std::vector<Animation> weight_animations;  // targets mode: the source's weights clips
  std::vector<double> default_weights;       // targets mode: the source mesh's mesh.weights
  bool targets_mode = false;
  //! Frames (targets mode: morph targets) to transfer.
  long count() const;
};

// The posed source frames' plan: --source-frames, the morph targets one at a
// time (targets mode, posed here), or the sampled clips (their samplers).
// Checks their key times.
Frames sample_frames(const RetargetSettings& s, const Side& src, const ClipSelection& clips, Diagnostics& diag,
                     RunReport& report);

// --- correspondence ---------------------------------------------------------

struct CorrespondenceStep {
  std::shared_ptr<const Correspondence> pairs;
  std::string key;                                   // names the pairs in SharedWork
  std::string source_hash, target_hash;              // hash_mesh of the welded meshes
  std::optional<Eigen::Matrix3d> measured_rotation;  // from the markers' pre-alignment
};

// From --correspondence, --markers (computed, or cached in --cache-dir) or
// the identity (same topology), whichever the settings give.
CorrespondenceStep find_correspondence(const RetargetSettings& s, const Sides& sides, SharedWork& shared,
                                       Diagnostics& diag, RunReport& report);
CorrespondenceStep file_correspondence(const RetargetSettings& s, const Sides& sides, SharedWork& shared,
                                       RunReport& report);
CorrespondenceStep marker_correspondence(const RetargetSettings& s, const Sides& sides, SharedWork& shared,
                                         Diagnostics& diag, RunReport& report);
CorrespondenceStep same_topology_correspondence(const RetargetSettings& s, const Sides& sides, SharedWork& shared);

// --- transfer ---------------------------------------------------------------

// Factors once per (target, correspondence, pins, orientation), shared.
std::shared_ptr<const DeformationTransfer> factor_transfer(const RetargetSettings& s, const Sides& sides,
                                                           const CorrespondenceStep& corr, SharedWork& shared,
                                                           Diagnostics& diag, RunReport& report);

// Worst frame's inverted triangles, source and target.
struct Folds {
  int source = 0, target = 0;
};

// What streaming the frames through the transfer left: the transferred
// frames (frames mode: spilled, targets mode: in Frames::target_poses) and
// the folds.
struct Transferred {
  Folds folds;
  std::unique_ptr<FrameSpill> spill;
};

// Frames (or morph targets) through the transfer a block of
// RetargetSettings::block_frames at a time: sample (or read) the block,
// weld, solve, count folds, unweld, then spill it (frames mode). Peak memory
// is one block whatever the clip's length.
Transferred transfer_frames(const RetargetSettings& s, const DeformationTransfer& engine, const Sides& sides,
                            Frames& frames, Diagnostics& diag, RunReport& report);

// --- quality gate -----------------------------------------------------------

// \throw QualityError above --max-fit-distance; warns above kWarnFitDistance
void check_fit(const RetargetSettings& s, const CorrespondReport& fit, Diagnostics& diag);
// \throw QualityError above --max-folds; warns above the allowance
void check_folds(const RetargetSettings& s, const Side& target, const Folds& folds, Diagnostics& diag);

// --- write ------------------------------------------------------------------

// --frames-obj: one OBJ per transferred frame (atomic each), read back from
// the spill a block at a time; after the quality gate, so a refused run
// writes none.
void write_frames_obj(const RetargetSettings& s, const Side& target, const Frames& frames, const FrameSpill* spill,
                      RunReport& report);
// The glTF output, from the spilled frames (frames mode) or the targets.
void write_output(const RetargetSettings& s, const Side& target, Frames&& frames, const FrameSpill* spill,
                  Diagnostics& diag, RunReport& report);

}  // namespace dtx::detail
