// The steps of retarget(), in the order of retarget_steps.h.

#include "retarget_steps.h"

#include "markerless.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>

#include "dtx/atomic_file.h"
#include "dtx/correspondence_cache.h"
#include "dtx/error.h"
#include "dtx/hash.h"
#include "dtx/markers.h"
#include "dtx/parallel.h"
#include "dtx/read.h"

namespace dtx::detail {

namespace fs = std::filesystem;

namespace {

std::string format_fraction(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", x);
  return buf;
}

// The target's nodes of the source's numbers, when they hold the source's
// topology: a self-transfer of a multi-mesh file needs no --target-node.
void narrow_target_to_source_nodes(const Side& src, Side& tgt) {
  const std::vector<std::string> nodes = scene_nodes(src);
  for (const std::string& n : nodes) {
    const int i = std::stoi(n);
    if (i >= static_cast<int>(tgt.asset.nodes.size()) || tgt.asset.nodes[i].mesh < 0) return;
  }
  MeshSelection sel;
  sel.nodes = nodes;
  SceneMesh narrowed = scene_mesh(tgt.asset, sel);
  if (same_topology(src.scene, narrowed)) {
    tgt.scene = std::move(narrowed);
    tgt.welded = weld(tgt.scene.mesh);
  }
}

void report_sides(const RetargetSettings& s, const Sides& sides, RunReport& report) {
  report.inputs.push_back({"source", s.source, hash_file(s.source)});
  report.inputs.push_back({"target", s.target, hash_file(s.target)});
  report.counts["source_vertices"] = sides.source.welded.mesh.V.rows();
  report.counts["source_triangles"] = sides.source.welded.mesh.F.rows();
  report.counts["target_vertices"] = sides.target.welded.mesh.V.rows();
  report.counts["target_triangles"] = sides.target.welded.mesh.F.rows();
  const MeshReport ta = analyze(sides.target.welded.mesh);
  report.counts["target_components"] = ta.components;
  report.counts["target_degenerate_triangles"] = ta.degenerate_triangles;
  report.counts["target_non_manifold_edges"] = ta.non_manifold_edges;
}

bool has_morph_animation(const Asset& a, const SceneMesh& scene) {
  for (const Instance& in : scene.instances)
    if (!a.meshes[in.mesh].primitives[in.primitive].targets.empty()) {
      for (const Animation& an : a.animations)
        for (const Channel& c : an.channels)
          if (c.path == AnimPath::Weights && c.node == in.node) return true;
    }
  return false;
}

// Upper bound of the frames the selected clips give: key times (the union is
// at most the sum of the channels' key counts) or duration x fps.
double frame_count_bound(const RetargetSettings& s, const Side& src) {
  if (!s.source_frames.empty()) return double(s.source_frames.size());
  const Asset& a = src.asset;
  double frames = 0;
  for (int ai : select_animations(a, s.animations)) {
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

// --source-frames: posed meshes of a static reference, one frame each, read
// a block at a time by the transfer (pose_files).
Frames pose_sequence_frames(const RetargetSettings& s) {
  Frames fr;
  OutputClip clip;
  clip.name = fs::path(s.source).stem().string();
  const double dt = 1.0 / (s.fps > 0 ? s.fps : 30.0);
  for (std::size_t i = 0; i < s.source_frames.size(); ++i) clip.times.push_back(static_cast<double>(i) * dt);
  fr.clips.push_back(std::move(clip));
  fr.pose_files = s.source_frames;
  return fr;
}

// Frame i of a pose sequence, checked against the reference.
Points read_pose(const RetargetSettings& s, const Side& src, std::size_t i, Diagnostics& diag) {
  TriMesh m = read_mesh(s.source_frames.at(i), diag);
  if (m.V.rows() != src.scene.mesh.V.rows())
    throw InputError(s.source_frames[i] + ": has " + std::to_string(m.V.rows()) + " vertices, the reference " +
                     s.source + " has " + std::to_string(src.scene.mesh.V.rows()) +
                     " (posed meshes must keep the reference's vertices and their order)");
  if (m.F.rows() != src.scene.mesh.F.rows() || m.F != src.scene.mesh.F)
    diag.warn(s.source_frames[i] + ": triangles differ from the reference's; only the vertex positions are used");
  return std::move(m.V);
}

// The one source mesh whose morph targets are transferred.
int morph_mesh(const RetargetSettings& s, const Side& src) {
  const Asset& a = src.asset;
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
  return mesh;
}

// Targets mode: each morph target at full weight, and the weights clips.
Frames morph_target_frames(const RetargetSettings& s, const Side& src, const ClipSelection& clips,
                           RunReport& report) {
  const Asset& a = src.asset;
  Frames fr;
  fr.targets_mode = true;
  const int mesh = morph_mesh(s, src);
  const std::size_t n = a.meshes[mesh].primitives.front().targets.size();
  for (std::size_t k = 0; k < n; ++k) {
    std::vector<double> w(n, 0.0);
    w[k] = 1.0;
    fr.target_poses.push_back(pose_with_weights(a, src.scene, {{mesh, w}}));
    const auto& names = a.meshes[mesh].target_names;
    fr.target_names.push_back(k < names.size() && !names[k].empty() ? names[k] : "target_" + std::to_string(k));
  }
  for (int ai : clips.animations) {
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

// Frames mode: the selected clips, to be sampled at their keys (or --fps).
Frames sampled_frames(const RetargetSettings& s, const Side& src, const ClipSelection& clips, Diagnostics& diag) {
  if (clips.animations.empty())
    throw InputError(s.source + ": has no animation to transfer (and no --source-frames given)");
  Frames fr;
  SampleOptions so;
  so.fps = s.fps;
  for (int a : clips.animations) {
    ClipSampler sampler(src.asset, src.scene, a, so, diag);
    OutputClip oc;
    oc.name = sampler.name();
    oc.times = sampler.times();
    fr.clips.push_back(std::move(oc));
    fr.samplers.push_back(std::move(sampler));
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

// The folder of the output, where the frames are spilled (its disk holds the
// output, and a tmpfs /tmp would hold them in memory).
// (The nearest folder of it that exists: the output's folder is made only
// when the output is written.)
std::string spill_folder(const RetargetSettings& s) {
  fs::path folder = fs::path(s.output).parent_path();
  std::error_code ec;
  while (!folder.empty() && !fs::is_directory(folder, ec)) folder = folder.parent_path();
  return folder.empty() ? std::string(".") : folder.string();
}

long block_frames(const RetargetSettings& s) { return s.block_frames > 0 ? s.block_frames : kDefaultBlockFrames; }

std::string settings_key(double threshold) { return "threshold=" + std::to_string(threshold); }

// Pins: a markers-format file (the paper's vertex constraints).
std::vector<VertexPin> load_pins(const std::string& path, const Side& source, const Side& target) {
  std::vector<VertexPin> pins;
  for (const Marker& m : resolve_pins(read_markers(path), source.welded, target.welded))
    pins.push_back({m.source, m.target});
  return pins;
}

}  // namespace

Sides load_sides(const RetargetSettings& s, Diagnostics& diag, RunReport& report) {
  ReadOptions ro;
  ro.max_memory = s.max_memory > 0 ? s.max_memory : kDefaultMaxMemory;
  Sides sides{load_side(s.source, s.source_nodes, /*animated_default=*/s.source_frames.empty(), diag, ro),
              load_side(s.target, s.target_nodes, /*animated_default=*/false, diag, ro)};
  // Same file or same topology: the target takes the source's node set (the
  // animated meshes), so a self-transfer needs no options; the target's other
  // meshes are written as they are.
  if (s.target_nodes.empty() && s.markers.empty() && s.correspondence.empty() && s.source_frames.empty() &&
      !is_static_mesh(s.target) && !same_topology(sides.source.scene, sides.target.scene))
    narrow_target_to_source_nodes(sides.source, sides.target);
  report_sides(s, sides, report);
  return sides;
}

ClipSelection select_clips(const RetargetSettings& s, const Side& src) {
  ClipSelection sel;
  if (!s.source_frames.empty()) return sel;
  sel.animations = select_animations(src.asset, s.animations);
  bool skinned = false;
  for (const Instance& in : src.scene.instances) skinned = skinned || in.skinned;
  sel.targets_mode = s.mode == OutputMode::Targets ||
                     (s.mode == OutputMode::Auto && has_morph_animation(src.asset, src.scene) && !skinned && s.max_error <= 0);
  return sel;
}

// Frames are streamed (transfer_frames): the pipeline holds one block of
// them (source, welded and transferred positions, doubles) and spills the
// transferred frames to a temporary file. With one target per frame the
// writer streams the targets too (their bytes go to a scratch file beside the
// output) and holds the document's description of them as JSON text, about
// 1 KiB a frame per retargeted primitive (counted as 2 KiB); with a basis
// (the default beyond kBasisFrames frames) a few frames x basis-size matrices
// (counted as 256 columns) and 64 frames' deltas. Targets mode holds every target's double deltas, their floats and
// the buffer. On disk: the spilled frames' doubles, and with one target per
// frame the scratch buffer and the file it is copied into.
void check_frame_budget(const RetargetSettings& s, const Side& src, const Side& tgt, double budget) {
  const double frames = frame_count_bound(s, src);
  const double vs = double(src.scene.mesh.V.rows()), vt = double(tgt.scene.mesh.V.rows());
  const bool targets = s.mode == OutputMode::Targets;
  const bool basis = !targets && (s.max_error > 0 || (s.max_error < 0 && frames > double(kBasisFrames)));
  const double primitives = double(std::max<std::size_t>(1, tgt.scene.instances.size()));
  const double block = std::min(frames, double(block_frames(s))) * (vs + 2 * vt) * 3 * sizeof(double) +
                       (basis ? std::min(frames, 64.0) * vt * 72.0 : 0.0);
  const double per = basis ? 4 * 256 * sizeof(double) : targets ? vt * 96.0 : 2048.0 * primitives;  // bytes a frame
  const double need = block + frames * per;
  if (need > budget) {
    const double room = budget - block;
    const double fit = room <= 0 ? 0 : std::floor(room / per);
    throw ResourceError(s.source + ": " + std::to_string(long(frames)) + " frames (onto " + s.target + ", " +
                        std::to_string(long(vt)) + " vertices) would need about " + format_bytes(need) +
                        ", above the memory budget of " + format_bytes(budget) +
                        "; select fewer clips (--animation), sample at a lower --fps, or raise --max-memory" +
                        (fit > 0 && fit < frames ? " (about " + std::to_string(long(fit)) + " frames fit)" : ""));
  }
  if (targets) return;
  // float deltas of positions, normals and tangents where the target has them (dense: a bound)
  double attributes = 1;
  bool normals = false, tangents = false;
  for (const Instance& inst : tgt.scene.instances) {
    const Primitive& p = tgt.asset.meshes[std::size_t(inst.mesh)].primitives[std::size_t(inst.primitive)];
    normals = normals || p.normal.rows() > 0 || !tgt.asset.document;  // static formats get normals
    tangents = tangents || p.tangent.rows() > 0;
  }
  attributes += double(normals) + double(tangents);
  const double spill = frames * vt * 3 * sizeof(double) + (basis ? 0.0 : 2 * frames * vt * 12 * attributes);
  std::error_code ec;
  const fs::space_info space = fs::space(spill_folder(s), ec);
  if (!ec && double(space.available) < spill)
    throw ResourceError(spill_folder(s) + ": " + std::to_string(long(frames)) + " frames need " +
                        format_bytes(spill) + " of temporary space beside the output (the transferred frames are "
                        "spilled there until written" +
                        std::string(basis ? "" : "; one target per frame is made there, then copied into the output") +
                        "), and " + format_bytes(double(space.available)) +
                        " are free; select fewer clips (--animation), sample at a lower --fps" +
                        (basis ? "" : ", or let a basis replace the per-frame targets (--max-error > 0)"));
}

Frames sample_frames(const RetargetSettings& s, const Side& src, const ClipSelection& clips, Diagnostics& diag,
                     RunReport& report) {
  Frames fr = !s.source_frames.empty() ? pose_sequence_frames(s)
              : clips.targets_mode     ? morph_target_frames(s, src, clips, report)
                                       : sampled_frames(s, src, clips, diag);
  check_key_times(s, fr);
  for (const auto& f : s.source_frames) report.inputs.push_back({"source-frame", f, hash_file(f)});
  return fr;
}

CorrespondenceStep find_correspondence(const RetargetSettings& s, const Sides& sides, SharedWork& shared,
                                       Diagnostics& diag, RunReport& report) {
  CorrespondenceStep c = !s.correspondence.empty() ? file_correspondence(s, sides, shared, report)
                         : !s.markers.empty() || markerless(s, sides.source, sides.target)
                             ? marker_correspondence(s, sides, shared, diag, report)
                             : same_topology_correspondence(s, sides, shared);
  report.counts["pairs"] = c.pairs->size();
  return c;
}

CorrespondenceStep file_correspondence(const RetargetSettings& s, const Sides& sides, SharedWork& shared,
                                       RunReport& report) {
  CorrespondenceStep c;
  c.source_hash = hash_mesh(sides.source.welded.mesh);
  c.target_hash = hash_mesh(sides.target.welded.mesh);
  report.inputs.push_back({"correspondence", s.correspondence, hash_file(s.correspondence)});
  c.key = "file:" + hash_file(s.correspondence) + c.source_hash + c.target_hash;
  c.pairs = shared.get<Correspondence>(c.key, [&]() -> std::shared_ptr<const Correspondence> {
    try {
      CorrespondResult r = load_correspondence(s.correspondence, sides.source.welded.mesh, sides.target.welded.mesh);
      return std::make_shared<const Correspondence>(std::move(r.pairs));
    } catch (const CorrespondenceError& e) {
      throw CorrespondenceError(std::string(e.what()) + "; recompute it for " + s.source + " and " + s.target +
                                " with dtx correspond");
    }
  });
  return c;
}

CorrespondenceStep marker_correspondence(const RetargetSettings& s, const Sides& sides, SharedWork& shared,
                                         Diagnostics& diag, RunReport& report) {
  const Side &src = sides.source, &tgt = sides.target;
  CorrespondenceStep c;
  c.source_hash = hash_mesh(src.welded.mesh);
  c.target_hash = hash_mesh(tgt.welded.mesh);
  // No markers (--markers auto, or none and different topologies): the
  // closest-point fit alone, where the rest meshes overlap (docs/markers.md).
  const bool no_markers = markerless(s, src, tgt);
  std::vector<Marker> markers;
  if (no_markers) {
    require_overlap(s, src, tgt, report);
  } else {
    report.inputs.push_back({"markers", s.markers, hash_file(s.markers)});
    markers = resolve_markers(read_markers(s.markers), src.welded, tgt.welded);
  }
  CorrespondOptions co;
  if (s.threshold > 0) co.threshold = s.threshold;
  c.key = "markers:" + c.source_hash + c.target_hash + hash_markers(markers) + settings_key(co.threshold);
  c.measured_rotation = no_markers ? Eigen::Matrix3d::Identity()
                                   : marker_similarity(src.welded.mesh, tgt.welded.mesh, markers).rotation;
  bool computed_here = false;  // false: another job of this process made it (shared), or the cache had it
  const auto fit = shared.get<CorrespondResult>(c.key, [&]() -> std::shared_ptr<const CorrespondResult> {
    computed_here = true;
    return std::make_shared<const CorrespondResult>(
        s.cache_dir.empty() ? correspond(src.welded.mesh, tgt.welded.mesh, markers, co, &diag)
                            : load_or_compute(s.cache_dir, src.welded.mesh, tgt.welded.mesh, markers, co, &diag));
  });
  const CorrespondReport& fr = fit->report;
  report.counts["fit_mean_distance"] = fr.mean_distance;
  report.counts["fit_max_distance"] = fr.max_distance;
  report.counts["flipped_triangles"] = fr.flipped_triangles;
  report.counts["correspondence_from_cache"] = fr.from_cache || !computed_here ? 1 : 0;
  if (no_markers) require_markerless_fit(s, fr);
  check_fit(s, fr, diag);  // before any work or output
  if (!s.fitted.empty()) {
    std::error_code ec;
    if (fs::path(s.fitted).has_parent_path()) fs::create_directories(fs::path(s.fitted).parent_path(), ec);
    write_obj(s.fitted, fit->fitted, src.welded.mesh.F);
    report.outputs.push_back(s.fitted);
  }
  c.pairs = std::shared_ptr<const Correspondence>(fit, &fit->pairs);
  return c;
}

CorrespondenceStep same_topology_correspondence(const RetargetSettings& s, const Sides& sides, SharedWork& shared) {
  const Side &src = sides.source, &tgt = sides.target;
  CorrespondenceStep c;
  c.source_hash = hash_mesh(src.welded.mesh);
  c.target_hash = hash_mesh(tgt.welded.mesh);
  try {
    c.key = "identity:" + c.source_hash + c.target_hash;
    c.pairs = shared.get<Correspondence>(c.key, [&]() -> std::shared_ptr<const Correspondence> {
      return std::make_shared<const Correspondence>(identity_correspondence(src.welded.mesh, tgt.welded.mesh));
    });
  } catch (const CorrespondenceError& e) {
    throw CorrespondenceError(s.source + ": " + describe_selection(src) + "; " + s.target + ": " +
                              describe_selection(tgt) +
                              ": source and target differ in topology: give --markers or --correspondence (" +
                              e.what() + ")");
  }
  return c;
}

std::shared_ptr<const DeformationTransfer> factor_transfer(const RetargetSettings& s, const Sides& sides,
                                                           const CorrespondenceStep& corr, SharedWork& shared,
                                                           Diagnostics& diag, RunReport& report) {
  const Side &src = sides.source, &tgt = sides.target;
  TransferOptions to;
  to.orientation = s.orientation;
  to.measured_rotation = corr.measured_rotation;
  if (!s.pins.empty()) {
    to.pins = load_pins(s.pins, src, tgt);
    report.inputs.push_back({"pins", s.pins, hash_file(s.pins)});
  }
  std::string pin_key;
  for (const VertexPin& p : to.pins) pin_key += std::to_string(p.source) + ">" + std::to_string(p.target) + ";";
  const auto engine = shared.get<DeformationTransfer>(
      "transfer:" + corr.key + ":" + hash_bytes(pin_key) + corr.source_hash + corr.target_hash + ":" +
          orientation_name(s.orientation),
      [&]() -> std::shared_ptr<const DeformationTransfer> {
        return std::make_shared<const DeformationTransfer>(src.welded.mesh, tgt.welded.mesh, *corr.pairs, to, &diag);
      });
  const TransferStats& st = engine->stats();
  report.counts["degenerate_source_triangles"] = st.degenerate_source_triangles;
  report.counts["degenerate_target_triangles"] = st.degenerate_target_triangles;
  report.counts["unmatched_target_triangles"] = st.unmatched_target_triangles;
  report.counts["factor_seconds"] = st.factor_seconds;
  report.choices["orientation"] = orientation_name(st.orientation.used);
  report.counts["orientation_measured_degrees"] = st.orientation.measured_degrees;
  report.counts["orientation_degrees"] = st.orientation.used_degrees;
  return engine;
}

namespace {

// Source poses -> target poses in place, a block at a time, counting the
// inverted triangles per frame, source and target, so a report shows whether
// the transfer flips more than the source motion itself does.
struct BlockTransfer {
  BlockTransfer(const DeformationTransfer& e, const Sides& sides)
      : engine(e), src(sides.source), tgt(sides.target), source_folds(src.welded.mesh), target_folds(tgt.welded.mesh) {}
  // The per-frame work around the solve on every core (the fold counts were
  // a tenth of a CesiumMan frame's time on one thread).
  void operator()(std::vector<Points>& poses, Diagnostics& diag) {
    const int n = int(poses.size()), threads = detail::default_threads(0);
    welded.resize(poses.size());
    detail::parallel_for_each(n, threads, [&](int i) { welded[i] = weld_positions(src.welded, poses[i]); });
    engine.solve(welded, out, &diag);
    source_count.assign(poses.size(), 0);
    target_count.assign(poses.size(), 0);
    detail::parallel_for_each(n, threads, [&](int i) {
      source_count[i] = source_folds.count(welded[i]);
      target_count[i] = target_folds.count(out[i]);
      poses[i] = unweld(tgt.welded, out[i]);
    });
    for (int i = 0; i < n; ++i) {
      folds.source = std::max(folds.source, source_count[i]);
      folds.target = std::max(folds.target, target_count[i]);
    }
  }
  const DeformationTransfer& engine;
  const Side &src, &tgt;
  const FoldCounter source_folds, target_folds;
  std::vector<Points> welded, out;  // kept between blocks: no allocation per block
  std::vector<int> source_count, target_count;
  Folds folds;
};

// --block-frames rounded up to a multiple of the engine's back-substitution
// block: every frame is then solved beside the same frames as in one call,
// and the output is the same bytes whatever the block.
long stream_block(const RetargetSettings& s, const DeformationTransfer& engine) {
  const long solve = engine.block_frames();
  return (block_frames(s) + solve - 1) / solve * solve;
}

// Frames [first, first + out.size()) of clip c, posed (source layout).
void source_block(const RetargetSettings& s, const Side& src, const Frames& fr, std::size_t c, std::size_t first,
                  std::vector<Points>& out, Diagnostics& diag) {
  if (!fr.pose_files.empty()) {
    // parsed on every core (an OBJ of the camel's size takes ~3 ms); each
    // frame's warnings and error kept apart and reported in frame order, so
    // the messages do not depend on the threads
    std::vector<Diagnostics> local(out.size());
    std::vector<std::exception_ptr> failed(out.size());
    detail::parallel_for_each(int(out.size()), detail::default_threads(0), [&](int i) {
      try {
        out[std::size_t(i)] = read_pose(s, src, first + std::size_t(i), local[std::size_t(i)]);
      } catch (...) {
        failed[std::size_t(i)] = std::current_exception();
      }
    });
    for (std::size_t i = 0; i < out.size(); ++i) {
      for (const std::string& w : local[i].warnings()) diag.warn(w);
      if (failed[i]) std::rethrow_exception(failed[i]);
    }
    return;
  }
  fr.samplers.at(c).sample(first, out);
}

}  // namespace

long Frames::count() const {
  if (targets_mode) return long(target_poses.size());
  long n = 0;
  for (const OutputClip& c : clips) n += long(c.times.size());
  return n;
}

void write_frames_obj(const RetargetSettings& s, const Side& tgt, const Frames& fr, const FrameSpill* spill,
                      RunReport& report) {
  if (s.frames_obj.empty()) return;
  std::error_code ec;
  fs::create_directories(s.frames_obj, ec);
  if (ec) throw WriteError(s.frames_obj + ": cannot create folder: " + ec.message());
  const std::size_t total = std::size_t(fr.count());
  const std::size_t width = std::max<std::size_t>(4, std::to_string(total).size());
  std::vector<std::string> names;
  auto write = [&](const Points& frame) {
    const std::string n = std::to_string(names.size());
    const std::string name = "frame_" + std::string(width - std::min(width, n.size()), '0') + n + ".obj";
    write_obj((fs::path(s.frames_obj) / name).string(), frame, tgt.scene.mesh.F);
    names.push_back(name);
  };
  if (fr.targets_mode) {
    for (const Points& p : fr.target_poses) write(p);
  } else {
    std::vector<Points> block;
    for (std::size_t at = 0; at < total; at += block.size()) {
      Diagnostics::check_interrupt();
      block.resize(std::min<std::size_t>(64, total - at));
      spill->read(at, block);
      for (const Points& p : block) write(p);
    }
  }
  remove_stale_frames(s.frames_obj, names);  // an earlier, longer run's frames
  report.outputs.push_back(s.frames_obj);
}

Transferred transfer_frames(const RetargetSettings& s, const DeformationTransfer& engine, const Sides& sides,
                            Frames& fr, Diagnostics& diag, RunReport& report) {
  Transferred t;
  const long total = fr.count();
  BlockTransfer transfer(engine, sides);
  double sample_s = 0, transfer_s = 0;
  Stopwatch sw;
  if (fr.targets_mode) {
    transfer(fr.target_poses, diag);
    transfer_s = sw.lap();
  } else {
    t.spill = std::make_unique<FrameSpill>(spill_folder(s), sides.target.scene.mesh.V.rows());
    const std::size_t block = std::size_t(stream_block(s, engine));
    std::vector<Points> poses;
    long done = 0;
    for (std::size_t c = 0; c < fr.clips.size(); ++c) {
      const std::size_t n = fr.clips[c].times.size();
      for (std::size_t at = 0; at < n; at += poses.size()) {
        poses.resize(std::min(block, n - at));
        source_block(s, sides.source, fr, c, at, poses, diag);
        sample_s += sw.lap();
        transfer(poses, diag);
        for (const Points& p : poses) t.spill->append(p);
        transfer_s += sw.lap();
        done += long(poses.size());
        diag.progress("transfer", done, total);
      }
    }
  }
  t.folds = transfer.folds;
  report.time("sample", sample_s);
  report.time("transfer", transfer_s);
  report.counts["frames"] = total;
  report.counts["block_frames"] = fr.targets_mode ? total : std::min(total, stream_block(s, engine));
  report.counts["source_flipped_triangles_max"] = t.folds.source;
  report.counts["target_flipped_triangles_max"] = t.folds.target;
  report.counts["clips"] = fr.targets_mode ? fr.weight_animations.size() : fr.clips.size();
  return t;
}

void check_fit(const RetargetSettings& s, const CorrespondReport& fit, Diagnostics& diag) {
  const std::string fit_name = s.markers.empty() || s.markers == kAutoMarkers
                                   ? s.source + " -> " + s.target + " (no markers)" : s.markers;
  if (s.max_fit_distance >= 0 && fit.mean_distance > s.max_fit_distance)
    throw QualityError(fit_name + ": the fit of the source onto the target is poor: mean distance " +
                       format_fraction(fit.mean_distance) + " of the target's bbox diagonal, above " +
                       "--max-fit-distance " + format_fraction(s.max_fit_distance) +
                       " (good markers give about 0.0016); check that the markers pair the same body points, "
                       "in the same axes");
  if (fit.mean_distance > kWarnFitDistance)
    diag.warn(fit_name + ": the fit of the source onto the target is poor (mean distance " +
              format_fraction(fit.mean_distance) + " of the target's bbox diagonal; good markers give "
              "about 0.0016): check that the markers pair the same body points, in the same axes");
}

void check_folds(const RetargetSettings& s, const Side& tgt, const Folds& folds, Diagnostics& diag) {
  const int allowance =
      folds.source + std::max(kWarnFoldsMin, static_cast<int>(kWarnFoldsFraction * double(tgt.welded.mesh.F.rows())));
  const std::string text = std::to_string(folds.target) +
                           " target triangles fold (crease past 90 degrees) in the worst frame, the source's own "
                           "motion folds " + std::to_string(folds.source);
  if (s.max_folds >= 0 && folds.target > s.max_folds)
    throw QualityError(s.target + ": " + text + ", above --max-folds " + std::to_string(s.max_folds) +
                       "; check the markers (pairs of the same body points, in the same axes)");
  if (folds.target > allowance)
    diag.warn(s.target + ": " + text + "; the markers may be wrong (pairs of the same body points, in the same axes)");
}

void write_output(const RetargetSettings& s, const Side& tgt, Frames&& fr, const FrameSpill* spill, Diagnostics& diag,
                  RunReport& report) {
  {
    // Pipelines write into fresh folder trees: make the output's folder.
    std::error_code ec;
    const fs::path parent = fs::path(s.output).parent_path();
    if (!parent.empty()) fs::create_directories(parent, ec);
    if (ec) throw WriteError(s.output + ": cannot create its folder: " + ec.message());
  }
  WriteOptions wo;
  wo.mode = fr.targets_mode ? WriteOptions::Mode::Targets : WriteOptions::Mode::Frames;
  wo.interpolation = s.interpolation;
  wo.quantize = s.quantize;
  // the default: a basis for long clips (docs/transfer.md, "Long clips: the default basis")
  const long frames = fr.targets_mode ? 0 : fr.count();
  wo.max_error = s.max_error >= 0 ? s.max_error : (frames > kBasisFrames ? kDefaultBasisError : 0.0);
  wo.weights = s.weights == BasisWeights::Signed ? WriteOptions::Weights::Signed : WriteOptions::Weights::Nonnegative;
  wo.keep_target_rig = s.keep_target_rig;
  OutputContent content;
  if (fr.targets_mode) {
    for (std::size_t k = 0; k < fr.target_poses.size(); ++k)
      content.targets.push_back(OutputTarget{fr.target_names[k], std::move(fr.target_poses[k])});
    content.animations = std::move(fr.weight_animations);
    content.default_weights = std::move(fr.default_weights);
  } else {
    content.clips = std::move(fr.clips);
    content.frames = spill;
  }
  const WriteStats ws = write_gltf(s.output, tgt.asset, tgt.scene, content, wo, diag);
  report.outputs.push_back(s.output);
  report.counts["output_bytes"] = ws.bytes;
  report.counts["morph_targets_written"] = ws.morph_targets;
  report.counts["sparse_accessors"] = ws.sparse_accessors;
  const bool basis = !fr.targets_mode && wo.max_error > 0 && ws.basis_size > 0;
  report.choices["basis"] = !basis ? "none" : s.max_error > 0 ? "given" : "default";
  if (!fr.targets_mode && wo.max_error > 0) {
    report.counts["basis_size"] = ws.basis_size;
    report.counts["basis_error"] = ws.basis_error;
    report.counts["bytes_saved"] = ws.bytes_saved;
  }
}

}  // namespace dtx::detail
