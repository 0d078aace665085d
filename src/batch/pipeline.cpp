// The retarget pipeline: read -> prepare -> sample -> correspond -> transfer
// -> write, assembled from the stages' public APIs only.

#include "dtx/pipeline.h"

#include <cmath>
#include <filesystem>
#include <functional>
#include <future>
#include <mutex>
#include <optional>

#include "markerless.h"
#include "pipeline_util.h"
#include "dtx/atomic_file.h"
#include "dtx/correspond.h"
#include "dtx/correspondence_cache.h"
#include "dtx/error.h"
#include "dtx/hash.h"
#include "dtx/markers.h"
#include "dtx/path_safety.h"
#include "dtx/read.h"
#include "dtx/transfer.h"
#include "dtx/write.h"

namespace dtx {

namespace fs = std::filesystem;
using detail::Side;
using detail::Stopwatch;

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

std::shared_ptr<SharedWork> make_shared_work() { return std::make_shared<SharedWork>(); }

namespace {

std::vector<PathRole> gltf_inputs(const std::string& role, const std::string& path) {
  std::vector<PathRole> out{{role, path}};
  for (const std::string& f : referenced_files(path)) out.push_back({role + " buffer/image", f});
  return out;
}

// A .gltf output also writes <stem>.bin beside it.
std::vector<PathRole> gltf_outputs(const std::string& role, const std::string& path) {
  std::vector<PathRole> out{{role, path}};
  if (detail::extension(path) == "gltf")
    out.push_back({role + " buffer", (fs::path(path).parent_path() / (fs::path(path).stem().string() + ".bin")).string()});
  return out;
}

void check_all(const std::vector<PathRole>& inputs, const std::vector<PathRole>& outputs, bool force) {
  if (!force) check_outputs(inputs, outputs);
  for (const PathRole& o : outputs) check_writable(o.path);
}

std::string report_target(const std::string& report) { return report == "-" ? std::string("/dev/stdout") : report; }

}  // namespace

void check_paths(const RetargetSettings& s, const std::string& report) {
  std::vector<PathRole> in = gltf_inputs("SOURCE", s.source), t = gltf_inputs("TARGET", s.target);
  in.insert(in.end(), t.begin(), t.end());
  for (const auto& f : s.source_frames) in.push_back({"--source-frames", f});
  in.push_back({"--markers", s.markers == kAutoMarkers ? std::string() : s.markers});
  in.push_back({"--correspondence", s.correspondence});
  in.push_back({"--pin", s.pins});
  std::vector<PathRole> out = gltf_outputs("-o", s.output);
  out.push_back({"--fitted", s.fitted});
  out.push_back({"--frames-obj", s.frames_obj, true});
  if (!report.empty() && report != "-") out.push_back({"--report", report_target(report)});
  check_all(in, out, s.force);
}

void check_paths(const CorrespondSettings& s, const std::string& report) {
  std::vector<PathRole> in = gltf_inputs("SOURCE", s.source), t = gltf_inputs("TARGET", s.target);
  in.insert(in.end(), t.begin(), t.end());
  in.push_back({"--markers", s.markers});
  std::vector<PathRole> out{{"-o", s.output}, {"--fitted", s.fitted}};
  if (!report.empty() && report != "-") out.push_back({"--report", report_target(report)});
  check_all(in, out, s.force);
}

void validate(const RetargetSettings& s) {
  if (s.source.empty() || s.target.empty()) throw UsageError("retarget needs a SOURCE and a TARGET");
  for (const auto& [role, p] : std::vector<std::pair<const char*, const std::string*>>{
           {"SOURCE", &s.source}, {"TARGET", &s.target}, {"-o", &s.output}, {"--markers", &s.markers},
           {"--correspondence", &s.correspondence}, {"--cache-dir", &s.cache_dir}, {"--pin", &s.pins},
           {"--frames-obj", &s.frames_obj}, {"--fitted", &s.fitted}})
    check_path_characters(*p, role);
  for (const auto& f : s.source_frames) check_path_characters(f, "--source-frames");
  if (!s.fitted.empty() && detail::extension(s.fitted) != "obj")
    throw UsageError("--fitted " + s.fitted + ": the fitted mesh is written as OBJ and must end in .obj");
  if (!s.fitted.empty() && !s.correspondence.empty())
    throw UsageError("--fitted goes with --markers: a --correspondence file holds the triangle pairs, not the fitted "
                     "mesh (write it with dtx correspond --fitted)");
  if (!s.fitted.empty() && s.markers.empty())
    throw UsageError("--fitted writes the source fitted onto the target from --markers; give --markers too");
  if (s.max_memory < 0) throw UsageError("--max-memory must be >= 0");
  const std::string out_ext = detail::extension(s.output);
  if (out_ext != "glb" && out_ext != "gltf")
    throw UsageError("-o " + s.output + ": the output must end in .glb or .gltf");
  if (!s.markers.empty() && !s.correspondence.empty())
    throw UsageError("--markers and --correspondence exclude each other: a correspondence file already holds "
                     "what the markers would compute");
  if (!s.cache_dir.empty() && s.markers.empty())
    throw UsageError("--cache-dir caches correspondences computed from --markers; give --markers too");
  if (!s.source_frames.empty() && !detail::is_static_mesh(s.source))
    throw UsageError("--source-frames goes with a static reference mesh (OBJ/PLY/OFF/STL) as SOURCE, not " +
                     s.source);
  if (s.mode != "auto" && s.mode != "frames" && s.mode != "targets")
    throw UsageError("--mode must be auto, frames or targets, not '" + s.mode + "'");
  if (s.interpolation != "linear" && s.interpolation != "step")
    throw UsageError("--interpolation must be linear or step, not '" + s.interpolation + "'");
  if (s.mode == "targets" && !s.source_frames.empty())
    throw UsageError("--mode targets needs a morph-target source; a pose sequence is transferred in frames mode");
  if (s.max_error > 0 && s.mode == "targets")
    throw UsageError("--max-error builds a basis of frames; it does not apply to --mode targets");
  if (s.fps < 0 || s.max_error < 0 || s.threshold < 0) throw UsageError("--fps, --max-error, --threshold must be >= 0");
  parse_orientation(s.orientation);
  if (s.max_fit_distance >= 0 && s.markers.empty())
    throw UsageError("--max-fit-distance limits the fit computed from --markers; give --markers too");
}

namespace {

// Pins: a markers-format file (the paper's vertex constraints).
std::vector<VertexPin> load_pins(const std::string& path, const Side& source, const Side& target) {
  std::vector<VertexPin> pins;
  for (const Marker& m : resolve_pins(read_markers(path), source.welded, target.welded))
    pins.push_back({m.source, m.target});
  return pins;
}

struct Frames {
  std::vector<OutputClip> clips;             // frames mode: source-layout positions, replaced by target's
  std::vector<std::string> target_names;     // targets mode
  std::vector<Points> target_poses;          // targets mode: source poses, then transferred
  std::vector<Animation> weight_animations;  // targets mode: the source's weights clips
  std::vector<double> default_weights;       // targets mode: the source mesh's mesh.weights
  bool targets_mode = false;
};

bool has_morph_animation(const Asset& a, const SceneMesh& scene) {
  for (const Instance& in : scene.instances)
    if (!a.meshes[in.mesh].primitives[in.primitive].targets.empty()) {
      for (const Animation& an : a.animations)
        for (const Channel& c : an.channels)
          if (c.path == AnimPath::Weights && c.node == in.node) return true;
    }
  return false;
}

Frames gather_frames(const RetargetSettings& s, const Side& src, Diagnostics& diag, RunReport& report) {
  Frames fr;
  if (!s.source_frames.empty()) {
    OutputClip clip;
    clip.name = fs::path(s.source).stem().string();
    const double dt = 1.0 / (s.fps > 0 ? s.fps : 30.0);
    for (std::size_t i = 0; i < s.source_frames.size(); ++i) {
      Diagnostics::check_interrupt();
      const TriMesh m = read_mesh(s.source_frames[i], diag);
      if (m.V.rows() != src.scene.mesh.V.rows())
        throw InputError(s.source_frames[i] + ": has " + std::to_string(m.V.rows()) + " vertices, the reference " +
                         s.source + " has " + std::to_string(src.scene.mesh.V.rows()) +
                         " (posed meshes must keep the reference's vertices and their order)");
      if (m.F.rows() != src.scene.mesh.F.rows() || m.F != src.scene.mesh.F)
        diag.warn(s.source_frames[i] + ": triangles differ from the reference's; only the vertex positions are used");
      clip.times.push_back(static_cast<double>(i) * dt);
      clip.frames.push_back(m.V);
      diag.progress("read frames", static_cast<long>(i + 1), static_cast<long>(s.source_frames.size()));
    }
    fr.clips.push_back(std::move(clip));
    return fr;
  }
  const Asset& a = src.asset;
  const std::vector<int> anims = detail::select_animations(a, s.animations);
  const bool morph = has_morph_animation(a, src.scene);
  bool skinned = false;
  for (const Instance& in : src.scene.instances) skinned = skinned || in.skinned;
  fr.targets_mode = s.mode == "targets" || (s.mode == "auto" && morph && !skinned && s.max_error == 0);
  if (fr.targets_mode) {
    int mesh = -1;
    for (const Instance& in : src.scene.instances)
      if (!a.meshes[in.mesh].primitives[in.primitive].targets.empty()) {
        if (mesh >= 0 && mesh != in.mesh)
          throw UnsupportedError(s.source + ": --mode targets transfers the morph targets of one mesh, and meshes " +
                                 std::to_string(mesh) + " and " + std::to_string(in.mesh) +
                                 " both have some: pick one with --source-node, or use --mode frames");
        mesh = in.mesh;
      }
    if (mesh < 0) throw UsageError(s.source + ": --mode targets needs a source mesh with morph targets");
    const std::size_t n = a.meshes[mesh].primitives.front().targets.size();
    for (std::size_t k = 0; k < n; ++k) {
      std::vector<double> w(n, 0.0);
      w[k] = 1.0;
      fr.target_poses.push_back(pose_with_weights(a, src.scene, {{mesh, w}}));
      const auto& names = a.meshes[mesh].target_names;
      fr.target_names.push_back(k < names.size() && !names[k].empty() ? names[k] : "target_" + std::to_string(k));
    }
    for (int ai : anims) {
      Animation an;
      an.name = a.animations[ai].name.empty() ? "animation_" + std::to_string(ai) : a.animations[ai].name;
      for (const Channel& c : a.animations[ai].channels)
        if (c.path == AnimPath::Weights && c.node >= 0 && a.nodes[c.node].mesh == mesh) an.channels.push_back(c);
      if (!an.channels.empty()) fr.weight_animations.push_back(std::move(an));
    }
    fr.default_weights = a.meshes[mesh].weights;
    report.counts["morph_targets"] = n;
    return fr;
  }
  if (anims.empty()) throw InputError(s.source + ": has no animation to transfer (and no --source-frames given)");
  SampleOptions so;
  so.fps = s.fps;
  for (Clip& c : sample_animations(a, src.scene, anims, so, diag)) {
    OutputClip oc;
    oc.name = c.name;
    oc.times = std::move(c.times);
    oc.frames = std::move(c.frames);
    fr.clips.push_back(std::move(oc));
  }
  return fr;
}

// The writer stores key times as float32: refuse times it could not store
// now, before the correspondence and the transfer, not after them.
void check_key_times(const RetargetSettings& s, const Frames& fr) {
  auto check = [&](const std::vector<double>& t, const std::string& what) {
    for (std::size_t i = 0; i < t.size(); ++i)
      if (!std::isfinite(t[i]) || (i > 0 && !(static_cast<float>(t[i]) > static_cast<float>(t[i - 1]))))
        throw InputError(s.source + ": " + what + ": key " + std::to_string(i) + " at " + std::to_string(t[i]) +
                         " s does not follow key " + std::to_string(i ? i - 1 : 0) +
                         " in single precision (glTF key times are float32)");
  };
  for (const OutputClip& c : fr.clips) check(c.times, "clip '" + c.name + "'");
  for (const Animation& a : fr.weight_animations)
    for (const Channel& c : a.channels) check(c.input, "animation '" + a.name + "'");
}

std::string format_fraction(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", x);
  return buf;
}

std::string settings_key(double threshold) { return "threshold=" + std::to_string(threshold); }

std::string format_bytes(double b) {
  char t[32];
  if (b >= 1 << 30)
    std::snprintf(t, sizeof t, "%.1f GiB", b / (1 << 30));
  else if (b >= 1 << 20)
    std::snprintf(t, sizeof t, "%.0f MiB", b / (1 << 20));
  else
    std::snprintf(t, sizeof t, "%.0f KiB", b / 1024);
  return t;
}

// Upper bound of the frames the selected clips give: key times (the union is
// at most the sum of the channels' key counts) or duration x fps.
double frame_count_bound(const RetargetSettings& s, const Side& src) {
  if (!s.source_frames.empty()) return double(s.source_frames.size());
  const Asset& a = src.asset;
  double frames = 0;
  for (int ai : detail::select_animations(a, s.animations)) {
    double keys = 0, t0 = 0, t1 = 0;
    bool first = true;
    for (const Channel& c : a.animations[std::size_t(ai)].channels) {
      keys += double(c.input.size());
      if (c.input.empty()) continue;
      t0 = first ? c.input.front() : std::min(t0, c.input.front());
      t1 = first ? c.input.back() : std::max(t1, c.input.back());
      first = false;
    }
    frames += s.fps > 0 ? std::floor((t1 - t0) * s.fps) + 2 : keys;
  }
  return frames;
}

// Frames are held in memory until written (source and target positions,
// doubles, plus the output's float deltas); in frames mode the weights
// animation holds frames x frames keys. Until frames are streamed, their
// count is capped by the memory they would need.
void check_frame_budget(const RetargetSettings& s, const Side& src, const Side& tgt, double budget) {
  const double frames = frame_count_bound(s, src);
  const double vs = double(src.scene.mesh.V.rows()), vt = double(tgt.scene.mesh.V.rows());
  const double need = frames * (vs + 2 * vt) * 3 * sizeof(double) + frames * vt * 3 * sizeof(float) +
                      (s.mode == "targets" ? 0.0 : frames * frames * sizeof(float));
  if (need > budget) {
    const double per = (vs + 2 * vt) * 3 * sizeof(double) + vt * 3 * sizeof(float);  // need = f*per (+ 4 f^2)
    const double fit = s.mode == "targets" ? std::floor(budget / per)
                                           : std::floor((-per + std::sqrt(per * per + 16 * budget)) / 8);
    throw ResourceError(s.source + ": " + std::to_string(long(frames)) + " frames (onto " + s.target + ", " +
                        std::to_string(long(vt)) + " vertices) would need about " + format_bytes(need) +
                        ", above the memory budget of " + format_bytes(budget) +
                        "; select fewer clips (--animation), sample at a lower --fps, or raise --max-memory" +
                        (fit > 0 && fit < frames ? " (about " + std::to_string(long(fit)) + " frames fit)" : ""));
  }
}

}  // namespace

RunReport retarget(const RetargetSettings& s, Diagnostics& diag, SharedWork* shared) {
  validate(s);
  check_paths(s);
  RunReport report;
  Stopwatch sw;
  std::shared_ptr<SharedWork> local;
  if (!shared) local = make_shared_work(), shared = local.get();

  // read + prepare
  ReadOptions ro;
  ro.max_memory = s.max_memory > 0 ? s.max_memory : kDefaultMaxMemory;
  Side src = detail::load_side(s.source, s.source_nodes, /*animated_default=*/s.source_frames.empty(), diag, ro);
  Side tgt = detail::load_side(s.target, s.target_nodes, /*animated_default=*/false, diag, ro);
  // Same file or same topology: the target takes the source's node set (the
  // animated meshes), so a self-transfer needs no options; the target's other
  // meshes are written as they are.
  if (s.target_nodes.empty() && s.markers.empty() && s.correspondence.empty() && s.source_frames.empty() &&
      !detail::is_static_mesh(s.target) && !detail::same_topology(src.scene, tgt.scene)) {
    const std::vector<std::string> nodes = detail::scene_nodes(src);
    bool present = true;
    for (const std::string& n : nodes) {
      const int i = std::stoi(n);
      present = present && i < static_cast<int>(tgt.asset.nodes.size()) && tgt.asset.nodes[i].mesh >= 0;
    }
    if (present) {
      MeshSelection sel;
      sel.nodes = nodes;
      SceneMesh narrowed = scene_mesh(tgt.asset, sel);
      if (detail::same_topology(src.scene, narrowed)) {
        tgt.scene = std::move(narrowed);
        tgt.welded = weld(tgt.scene.mesh);
      }
    }
  }
  report.inputs.push_back({"source", s.source, hash_file(s.source)});
  report.inputs.push_back({"target", s.target, hash_file(s.target)});
  report.counts["source_vertices"] = src.welded.mesh.V.rows();
  report.counts["source_triangles"] = src.welded.mesh.F.rows();
  report.counts["target_vertices"] = tgt.welded.mesh.V.rows();
  report.counts["target_triangles"] = tgt.welded.mesh.F.rows();
  const MeshReport ta = analyze(tgt.welded.mesh);
  report.counts["target_components"] = ta.components;
  report.counts["target_degenerate_triangles"] = ta.degenerate_triangles;
  report.counts["target_non_manifold_edges"] = ta.non_manifold_edges;
  report.time("read", sw.lap());

  // sample, after checking the frames fit the memory budget
  check_frame_budget(s, src, tgt, ro.max_memory);
  Frames fr = gather_frames(s, src, diag, report);
  check_key_times(s, fr);
  for (const auto& f : s.source_frames) report.inputs.push_back({"source-frame", f, hash_file(f)});
  report.time("sample", sw.lap());

  // correspond
  const std::string src_hash = hash_mesh(src.welded.mesh), tgt_hash = hash_mesh(tgt.welded.mesh);
  std::shared_ptr<const Correspondence> corr;
  std::string corr_key;
  std::optional<Eigen::Matrix3d> measured_rotation;  // from the markers' pre-alignment
  if (!s.correspondence.empty()) {
    report.inputs.push_back({"correspondence", s.correspondence, hash_file(s.correspondence)});
    corr_key = "file:" + hash_file(s.correspondence) + src_hash + tgt_hash;
    corr = shared->get<Correspondence>(corr_key, [&]() -> std::shared_ptr<const Correspondence> {
      CorrespondenceKey recorded;
      CorrespondResult r = read_correspondence_unchecked(s.correspondence, &recorded);
      if (recorded.source_mesh != src_hash)
        throw CorrespondenceError(s.correspondence + ": made for another source mesh than " + s.source +
                                  " (source mesh hash differs); recompute it with dtx correspond");
      if (recorded.target_mesh != tgt_hash)
        throw CorrespondenceError(s.correspondence + ": made for another target mesh than " + s.target +
                                  " (target mesh hash differs); recompute it with dtx correspond");
      return std::make_shared<const Correspondence>(std::move(r.pairs));
    });
  } else if (const bool markerless = detail::markerless(s, src, tgt); !s.markers.empty() || markerless) {
    // markerless: --markers auto, or no markers and different topologies: the
    // closest-point fit alone where the rest meshes overlap (docs/markers.md).
    std::vector<Marker> markers;
    if (markerless) {
      detail::require_overlap(s, src, tgt, report);
    } else {
      report.inputs.push_back({"markers", s.markers, hash_file(s.markers)});
      markers = resolve_markers(read_markers(s.markers), src.welded, tgt.welded);
    }
    const std::string fit_name = markerless ? s.source + " -> " + s.target + " (no markers)" : s.markers;
    CorrespondOptions co;
    if (s.threshold > 0) co.threshold = s.threshold;
    corr_key = "markers:" + src_hash + tgt_hash + hash_markers(markers) + settings_key(co.threshold);
    measured_rotation = markerless ? Eigen::Matrix3d::Identity()
                                   : marker_similarity(src.welded.mesh, tgt.welded.mesh, markers).rotation;
    bool computed_here = false;  // false: another job of this process made it (shared), or the cache had it
    const auto fit = shared->get<CorrespondResult>(corr_key, [&]() -> std::shared_ptr<const CorrespondResult> {
      computed_here = true;
      return std::make_shared<const CorrespondResult>(
          s.cache_dir.empty() ? correspond(src.welded.mesh, tgt.welded.mesh, markers, co, &diag)
                              : load_or_compute(s.cache_dir, src.welded.mesh, tgt.welded.mesh, markers, co, &diag));
    });
    const CorrespondReport& fr_report = fit->report;
    report.counts["fit_mean_distance"] = fr_report.mean_distance;
    report.counts["fit_max_distance"] = fr_report.max_distance;
    report.counts["flipped_triangles"] = fr_report.flipped_triangles;
    report.counts["correspondence_from_cache"] = fr_report.from_cache || !computed_here ? 1 : 0;
    // Quality gate, fit part: before any work or output.
    if (markerless) detail::require_markerless_fit(s, fr_report);
    if (s.max_fit_distance >= 0 && fr_report.mean_distance > s.max_fit_distance)
      throw QualityError(fit_name + ": the fit of the source onto the target is poor: mean distance " +
                         format_fraction(fr_report.mean_distance) + " of the target's bbox diagonal, above " +
                         "--max-fit-distance " + format_fraction(s.max_fit_distance) +
                         " (good markers give about 0.0016); check that the markers pair the same body points, "
                         "in the same axes");
    if (fr_report.mean_distance > kWarnFitDistance)
      diag.warn(fit_name + ": the fit of the source onto the target is poor (mean distance " +
                format_fraction(fr_report.mean_distance) + " of the target's bbox diagonal; good markers give "
                "about 0.0016): check that the markers pair the same body points, in the same axes");
    if (!s.fitted.empty()) {
      std::error_code ec;
      if (fs::path(s.fitted).has_parent_path()) fs::create_directories(fs::path(s.fitted).parent_path(), ec);
      detail::write_obj(s.fitted, fit->fitted, src.welded.mesh.F);
      report.outputs.push_back(s.fitted);
    }
    corr = std::shared_ptr<const Correspondence>(fit, &fit->pairs);
  } else {
    try {
      corr_key = "identity:" + src_hash + tgt_hash;
      corr = shared->get<Correspondence>(corr_key, [&]() -> std::shared_ptr<const Correspondence> {
        return std::make_shared<const Correspondence>(identity_correspondence(src.welded.mesh, tgt.welded.mesh));
      });
    } catch (const CorrespondenceError& e) {
      throw CorrespondenceError(s.source + ": " + detail::describe_selection(src) + "; " + s.target + ": " +
                                detail::describe_selection(tgt) +
                                ": source and target differ in topology: give --markers or --correspondence (" +
                                e.what() + ")");
    }
  }
  report.counts["pairs"] = corr->size();
  report.time("correspond", sw.lap());

  // transfer: factor once per (target, correspondence, pins)
  TransferOptions to;
  to.orientation = parse_orientation(s.orientation);
  to.measured_rotation = measured_rotation;
  if (!s.pins.empty()) {
    to.pins = load_pins(s.pins, src, tgt);
    report.inputs.push_back({"pins", s.pins, hash_file(s.pins)});
  }
  std::string pin_key;
  for (const VertexPin& p : to.pins) pin_key += std::to_string(p.source) + ">" + std::to_string(p.target) + ";";
  const auto engine = shared->get<DeformationTransfer>(
      "transfer:" + corr_key + ":" + hash_bytes(pin_key) + src_hash + tgt_hash + ":" + s.orientation,
      [&]() -> std::shared_ptr<const DeformationTransfer> {
        return std::make_shared<const DeformationTransfer>(src.welded.mesh, tgt.welded.mesh, *corr, to, &diag);
      });
  const TransferStats& st = engine->stats();
  report.counts["degenerate_source_triangles"] = st.degenerate_source_triangles;
  report.counts["degenerate_target_triangles"] = st.degenerate_target_triangles;
  report.counts["unmatched_target_triangles"] = st.unmatched_target_triangles;
  report.counts["factor_seconds"] = st.factor_seconds;
  report.choices["orientation"] = orientation_name(st.orientation.used);
  report.counts["orientation_measured_degrees"] = st.orientation.measured_degrees;
  report.counts["orientation_degrees"] = st.orientation.used_degrees;
  report.time("factor", sw.lap());

  // Inverted triangles per frame, source and target, so a report shows
  // whether the transfer flips more than the source motion itself does.
  int src_flipped = 0, tgt_flipped = 0;
  auto transfer_all = [&](std::vector<Points>& poses) {
    std::vector<Points> welded(poses.size());
    for (std::size_t i = 0; i < poses.size(); ++i) welded[i] = weld_positions(src.welded, poses[i]);
    std::vector<Points> out = engine->solve(welded, &diag);
    for (std::size_t i = 0; i < poses.size(); ++i) {
      src_flipped = std::max(src_flipped, flipped_triangles(src.welded.mesh, welded[i]));
      tgt_flipped = std::max(tgt_flipped, flipped_triangles(tgt.welded.mesh, out[i]));
      poses[i] = unweld(tgt.welded, out[i]);
    }
  };
  long frames = 0;
  if (fr.targets_mode) {
    transfer_all(fr.target_poses);
    frames = static_cast<long>(fr.target_poses.size());
  } else {
    for (OutputClip& c : fr.clips) {
      transfer_all(c.frames);
      frames += static_cast<long>(c.frames.size());
    }
  }
  report.counts["frames"] = frames;
  report.counts["source_flipped_triangles_max"] = src_flipped;
  report.counts["target_flipped_triangles_max"] = tgt_flipped;
  report.counts["clips"] = fr.targets_mode ? fr.weight_animations.size() : fr.clips.size();
  report.time("transfer", sw.lap());

  // Quality gate, fold part: before anything is written.
  const int fold_allowance =
      src_flipped + std::max(kWarnFoldsMin, static_cast<int>(kWarnFoldsFraction * double(tgt.welded.mesh.F.rows())));
  const std::string folds_text = std::to_string(tgt_flipped) + " target triangles fold (crease past 90 degrees) in the worst frame, the source's own motion folds " + std::to_string(src_flipped);
  if (s.max_folds >= 0 && tgt_flipped > s.max_folds)
    throw QualityError(s.target + ": " + folds_text + ", above --max-folds " + std::to_string(s.max_folds) +
                       "; check the markers (pairs of the same body points, in the same axes)");
  if (tgt_flipped > fold_allowance)
    diag.warn(s.target + ": " + folds_text + "; the markers may be wrong (pairs of the same body points, in the same axes)");

  // write
  if (!s.frames_obj.empty()) {
    std::error_code ec;
    fs::create_directories(s.frames_obj, ec);
    if (ec) throw WriteError(s.frames_obj + ": cannot create folder: " + ec.message());
    int width = 4;
    const std::vector<Points>* all = fr.targets_mode ? &fr.target_poses : nullptr;
    std::vector<const Points*> list;
    if (all)
      for (const Points& p : *all) list.push_back(&p);
    else
      for (const OutputClip& c : fr.clips)
        for (const Points& p : c.frames) list.push_back(&p);
    while (std::pow(10.0, width) <= static_cast<double>(list.size())) ++width;
    for (std::size_t i = 0; i < list.size(); ++i) {
      char name[64];
      std::snprintf(name, sizeof name, "frame_%0*zu.obj", width, i);
      const std::string p = (fs::path(s.frames_obj) / name).string();
      detail::write_obj(p, *list[i], tgt.scene.mesh.F);
    }
    report.outputs.push_back(s.frames_obj);
  }
  {
    // Pipelines write into fresh folder trees: make the output's folder.
    std::error_code ec;
    const fs::path parent = fs::path(s.output).parent_path();
    if (!parent.empty()) fs::create_directories(parent, ec);
    if (ec) throw WriteError(s.output + ": cannot create its folder: " + ec.message());
  }
  WriteOptions wo;
  wo.mode = fr.targets_mode ? WriteOptions::Mode::Targets : WriteOptions::Mode::Frames;
  wo.interpolation = s.interpolation == "step" ? Interpolation::Step : Interpolation::Linear;
  wo.quantize = s.quantize;
  wo.max_error = s.max_error;
  wo.keep_target_rig = s.keep_target_rig;
  OutputContent content;
  if (fr.targets_mode) {
    for (std::size_t k = 0; k < fr.target_poses.size(); ++k)
      content.targets.push_back(OutputTarget{fr.target_names[k], std::move(fr.target_poses[k])});
    content.animations = std::move(fr.weight_animations);
    content.default_weights = std::move(fr.default_weights);
  } else {
    content.clips = std::move(fr.clips);
  }
  const WriteStats ws = write_gltf(s.output, tgt.asset, tgt.scene, content, wo, diag);
  report.outputs.push_back(s.output);
  report.counts["output_bytes"] = ws.bytes;
  report.counts["morph_targets_written"] = ws.morph_targets;
  report.counts["sparse_accessors"] = ws.sparse_accessors;
  if (s.max_error > 0) {
    report.counts["basis_size"] = ws.basis_size;
    report.counts["basis_error"] = ws.basis_error;
    report.counts["bytes_saved"] = ws.bytes_saved;
  }
  report.time("write", sw.lap());
  return report;
}

RunReport correspond(const CorrespondSettings& s, Diagnostics& diag) {
  if (s.markers.empty()) throw UsageError("correspond needs --markers");
  for (const std::string* p : {&s.source, &s.target, &s.markers, &s.output, &s.fitted})
    check_path_characters(*p, "correspond");
  if (!s.fitted.empty() && detail::extension(s.fitted) != "obj")
    throw UsageError("--fitted " + s.fitted + ": the fitted mesh is written as OBJ and must end in .obj");
  check_paths(s);
  RunReport report;
  Stopwatch sw;
  Side src = detail::load_side(s.source, s.source_nodes, false, diag);
  Side tgt = detail::load_side(s.target, s.target_nodes, false, diag);
  report.inputs.push_back({"source", s.source, hash_file(s.source)});
  report.inputs.push_back({"target", s.target, hash_file(s.target)});
  report.inputs.push_back({"markers", s.markers, hash_file(s.markers)});
  report.time("read", sw.lap());
  const std::vector<Marker> markers = resolve_markers(read_markers(s.markers), src.welded, tgt.welded);
  CorrespondOptions co;
  if (s.threshold > 0) co.threshold = s.threshold;
  const CorrespondResult r = dtx::correspond(src.welded.mesh, tgt.welded.mesh, markers, co, &diag);
  const CorrespondReport& cr = r.report;
  report.time("prealign", cr.prealign_seconds);
  report.time("fit setup", cr.setup_seconds);
  for (std::size_t i = 0; i < cr.steps.size(); ++i) {
    const std::string name = i == 0 ? "fit phase 1" : "fit phase 2 step " + std::to_string(i);
    report.time(name + " closest points", cr.steps[i].closest_seconds);
    report.time(name + " solve", cr.steps[i].solve_seconds);
  }
  report.time("compatible triangles", cr.compatible_seconds);
  sw.lap();
  write_correspondence(s.output, r, correspondence_key(src.welded.mesh, tgt.welded.mesh, markers, co));
  report.outputs.push_back(s.output);
  if (!s.fitted.empty()) {
    detail::write_obj(s.fitted, r.fitted, src.welded.mesh.F);
    report.outputs.push_back(s.fitted);
  }
  report.time("write", sw.lap());
  report.counts["markers"] = cr.markers;
  report.counts["pairs"] = cr.pairs;
  report.counts["source_unmatched"] = cr.source_unmatched;
  report.counts["target_fallback"] = cr.target_fallback;
  report.counts["fit_mean_distance"] = cr.mean_distance;
  report.counts["fit_max_distance"] = cr.max_distance;
  report.counts["flipped_triangles"] = cr.flipped_triangles;
  report.counts["threshold"] = cr.threshold;
  return report;
}

}  // namespace dtx
