#pragma once
//! \file pipeline.h
//! The retarget pipeline assembled from the stages, shared by the `dtx`
//! command and the batch runner: read -> prepare -> sample -> correspond ->
//! transfer -> write.

#include <map>
#include <memory>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "dtx/asset.h"
#include "dtx/diagnostics.h"
#include "dtx/transfer.h"

namespace dtx {

//! What the output's morph targets hold (`--mode`).
enum class OutputMode {
  Auto,     //!< targets for a morph-animated, unskinned source without a --max-error > 0; else frames
  Frames,   //!< one morph target per frame (WriteOptions::Mode::Frames)
  Targets,  //!< one per source morph target, the weights animations copied (WriteOptions::Mode::Targets)
};

//! How the weights of a basis are written (`--weights`, WriteOptions::Weights).
enum class BasisWeights {
  Nonnegative,  //!< every weight in [0, 1]: one more target holds the shift (importers that clamp play it)
  Signed,       //!< the coefficients as they come, in [-1, 1]
};

//! Frames mode without --max-error: clips of more than kBasisFrames frames in
//! all get a basis at kDefaultBasisError of the bbox diagonal, shorter ones one
//! target per frame (docs/transfer.md, "Long clips: the default basis").
inline constexpr long kBasisFrames = 64;
inline constexpr double kDefaultBasisError = 1e-4;
//! Frames a block of the streamed pipeline holds (RetargetSettings::block_frames).
inline constexpr int kDefaultBlockFrames = 64;

//! Options of one retarget job, named as the `dtx retarget` flags are (the
//! batch manifest uses the same names without the leading dashes). Each
//! option is a row of the table in dtx/options.h, which makes the flags,
//! the manifest keys, their checks and the batch job hash.
struct RetargetSettings {
  std::string source;                      //!< glTF/GLB or OBJ/PLY/OFF/STL
  std::string target;                      //!< glTF/GLB or OBJ/PLY/OFF/STL
  std::string output;                      //!< .glb or .gltf
  std::vector<std::string> source_frames;  //!< posed meshes of a static source, in order
  std::string markers;                     //!< markers JSON or .cons, or kAutoMarkers
  std::string correspondence;              //!< explicit correspondence file
  std::string cache_dir;                   //!< correspondence cache folder
  std::string pins;                        //!< pins file (markers format): target vertices that follow source vertices
  std::string frames_obj;                  //!< folder for one OBJ per transferred frame
  std::string fitted;                      //!< write the fitted source mesh here (OBJ)
  std::vector<std::string> animations;     //!< clip names or indices; empty = all
  std::vector<std::string> source_nodes;   //!< empty = every mesh node of the source scene
  std::vector<std::string> target_nodes;   //!< empty = every mesh node of the target scene
  double fps = 0;                          //!< 0 = keyframe times
  OutputMode mode = OutputMode::Auto;
  Interpolation interpolation = Interpolation::Linear;  //!< Linear or Step (frames mode)
  bool quantize = false;
  //! Basis error, relative to the bbox diagonal; 0 = one target per frame;
  //! < 0 (not given) = kDefaultBasisError beyond kBasisFrames frames, else 0.
  double max_error = -1;
  BasisWeights weights = BasisWeights::Nonnegative;  //!< with a basis: weights in [0, 1] or signed
  bool keep_target_rig = false;
  double threshold = 0;                    //!< compatible-triangle threshold, mean target edge lengths; 0 = default (1)
  Orientation orientation = Orientation::Auto;  //!< Auto, Identity or Fitted: gradient rotation (docs/transfer.md)
  //! Quality gate: fail (QualityError, no output) when the fit's mean distance
  //! (fraction of the target's bbox diagonal) exceeds this; < 0 = no limit.
  double max_fit_distance = -1;
  //! Quality gate: fail when a transferred frame folds more target triangles than this; < 0 = no limit.
  int max_folds = -1;
  //! Frames sampled, transferred and spilled a block at a time (the memory of
  //! one block, whatever the clip's length); 0 = kDefaultBlockFrames; rounded
  //! up to a multiple of DeformationTransfer::block_frames(), so the output
  //! does not depend on it.
  int block_frames = 0;
  bool force = false;                      //!< allow outputs that are inputs or other outputs
  double max_memory = 0;                   //!< bytes the decoded work may take; 0 = kDefaultMaxMemory
};

//! `--markers auto` (manifest `"markers": "auto"`): no markers, the
//! closest-point fit alone where the rest meshes overlap (docs/markers.md).
//! Also what a job with no markers and different topologies does.
inline constexpr const char* kAutoMarkers = "auto";

//! Warning levels of the quality gate (docs/transfer.md, "Quality gate"):
//! good markers give a mean fit distance of 0.0011-0.0016 of the diagonal,
//! markers in the wrong axes 0.008.
inline constexpr double kWarnFitDistance = 0.004;
//! A frame folding more than the source's own worst frame plus this fraction
//! of the target's triangles (at least kWarnFoldsMin) is warned about.
inline constexpr double kWarnFoldsFraction = 0.005;
inline constexpr int kWarnFoldsMin = 10;

//! Default memory budget of one job (8 GiB): the decoded vertices x
//! instances x targets of each input, and the frames to transfer, are
//! estimated before anything is allocated and refused above it (ResourceError).
constexpr double kDefaultMaxMemory = 8.0 * 1024 * 1024 * 1024;

//! Refuses, before any work, outputs that are inputs (or their buffers and
//! images) or other outputs, unless settings.force, and outputs that cannot
//! be written. `report` is the --report path, if any. \throw UsageError, WriteError
void check_paths(const RetargetSettings& settings, const std::string& report = {});

//! Validates option values and combinations. \throw UsageError
void validate(const RetargetSettings& settings);

//! One named figure of a report: an integer where it counts things
//! (frames, clips, triangles), a real where it measures (distances, seconds).
//! The type follows the value assigned: `counts["clips"] = n` stays an integer.
class Figure {
 public:
  Figure() = default;
  template <class T, std::enable_if_t<std::is_integral_v<T>, int> = 0>
  Figure(T v) : value_(static_cast<long long>(v)) {}  // NOLINT(google-explicit-constructor)
  template <class T, std::enable_if_t<std::is_floating_point_v<T>, int> = 0>
  Figure(T v) : value_(static_cast<double>(v)) {}  // NOLINT(google-explicit-constructor)
  bool is_integer() const { return std::holds_alternative<long long>(value_); }
  long long integer() const { return is_integer() ? std::get<long long>(value_) : static_cast<long long>(real()); }
  double real() const { return is_integer() ? static_cast<double>(std::get<long long>(value_)) : std::get<double>(value_); }

 private:
  std::variant<long long, double> value_{0LL};
};

//! Timings, counts and file facts of one run, for `--report`.
struct RunReport {
  struct Input {
    std::string role, path, hash;
  };
  std::vector<Input> inputs;
  std::vector<std::string> outputs;
  std::vector<std::pair<std::string, double>> timings;  //!< phase, seconds (in order)
  std::map<std::string, Figure> counts;                 //!< named figures
  std::map<std::string, std::string> choices;           //!< named decisions (e.g. orientation)
  std::vector<std::string> warnings;
  void time(const std::string& phase, double seconds) { timings.emplace_back(phase, seconds); }
};

//! Work shared between jobs of one process (batch): correspondences and
//! target factorizations keyed by content hashes, each computed once.
class SharedWork;
std::shared_ptr<SharedWork> make_shared_work();

//! Runs one retarget job. \throw dtx::Error subclasses
RunReport retarget(const RetargetSettings& settings, Diagnostics& diag, SharedWork* shared = nullptr);

struct CorrespondSettings {
  std::string source, target, markers, output, fitted;
  std::vector<std::string> source_nodes, target_nodes;
  double threshold = 0;
  bool force = false;  //!< allow outputs that are inputs or other outputs
};
//! As check_paths for retarget. \throw UsageError, WriteError
void check_paths(const CorrespondSettings& settings, const std::string& report = {});
//! Computes a correspondence from markers and writes the cache file.
RunReport correspond(const CorrespondSettings& settings, Diagnostics& diag);

struct PreviewSettings {
  std::string file;    //!< animated glTF to render (typically dtx's output)
  std::string source;  //!< optional: source drawn beside it (glTF clip, or a reference mesh with source_frames)
  std::vector<std::string> source_frames;  //!< posed meshes of a static source, in frame order (as for retarget)
  std::string output;  //!< .png
  std::vector<int> frames;  //!< frame indices into the chosen clip; empty = up to 12 spread evenly
  std::string animation;    //!< clip name or index, in the file and in a glTF source; empty = first
  int width = 320, height = 240;  //!< per panel
};
RunReport preview(const PreviewSettings& settings, Diagnostics& diag);

//! Writes a report as JSON (schemas/report.schema.json). \throw WriteError
void write_report(const std::string& path, const std::string& command, const RunReport& report,
                  const std::string& status, const std::string& error = {});

}  // namespace dtx
