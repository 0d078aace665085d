// The retarget pipeline: read -> prepare -> sample -> correspond -> transfer
// -> write, assembled from the stages' public APIs only; retarget() calls
// the steps of retarget_steps.h in order.

#include "dtx/pipeline.h"

#include <filesystem>

#include "pipeline_util.h"
#include "retarget_steps.h"
#include "dtx/correspond.h"
#include "dtx/correspondence_cache.h"
#include "dtx/error.h"
#include "dtx/hash.h"
#include "dtx/markers.h"
#include "dtx/options.h"
#include "dtx/path_safety.h"
#include "dtx/transfer.h"

namespace dtx {

namespace fs = std::filesystem;

using detail::Stopwatch;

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
  for (const OptionSpec& o : retarget_options())
    if (const auto* m = std::get_if<std::string RetargetSettings::*>(&o.field); o.required && m && (s.**m).empty())
      throw UsageError("retarget needs " + option_name(o) + " (" + o.help + ")");
  check_option_values(s);
  // The relations between options:
  if (!s.fitted.empty() && !s.correspondence.empty())
    throw UsageError("--fitted goes with --markers: a --correspondence file holds the triangle pairs, not the fitted "
                     "mesh (write it with dtx correspond --fitted)");
  if (!s.fitted.empty() && s.markers.empty())
    throw UsageError("--fitted writes the source fitted onto the target from --markers; give --markers too");
  if (s.max_memory < 0) throw UsageError("--max-memory must be >= 0");
  if (!s.markers.empty() && !s.correspondence.empty())
    throw UsageError("--markers and --correspondence exclude each other: a correspondence file already holds "
                     "what the markers would compute");
  if (!s.cache_dir.empty() && s.markers.empty())
    throw UsageError("--cache-dir caches correspondences computed from --markers; give --markers too");
  if (!s.source_frames.empty() && !detail::is_static_mesh(s.source))
    throw UsageError("--source-frames goes with a static reference mesh (OBJ/PLY/OFF/STL) as SOURCE, not " +
                     s.source);
  if (s.mode == OutputMode::Targets && !s.source_frames.empty())
    throw UsageError("--mode targets needs a morph-target source; a pose sequence is transferred in frames mode");
  if (s.max_error > 0 && s.mode == OutputMode::Targets)
    throw UsageError("--max-error builds a basis of frames; it does not apply to --mode targets");
  if (s.max_fit_distance >= 0 && s.markers.empty())
    throw UsageError("--max-fit-distance limits the fit computed from --markers; give --markers too");
}

RunReport retarget(const RetargetSettings& s, Diagnostics& diag, SharedWork* shared) {
  validate(s);
  check_paths(s);
  RunReport report;
  Stopwatch sw;
  std::shared_ptr<SharedWork> local;
  if (!shared) local = make_shared_work(), shared = local.get();

  detail::Sides sides = detail::load_sides(s, diag, report);
  report.time("read", sw.lap());

  const detail::ClipSelection clips = detail::select_clips(s, sides.source);
  detail::check_frame_budget(s, sides.source, sides.target, s.max_memory > 0 ? s.max_memory : kDefaultMaxMemory);
  detail::Frames frames = detail::sample_frames(s, sides.source, clips, diag, report);
  report.time("sample setup", sw.lap());

  const detail::CorrespondenceStep corr = detail::find_correspondence(s, sides, *shared, diag, report);
  report.time("correspond", sw.lap());

  const auto engine = detail::factor_transfer(s, sides, corr, *shared, diag, report);
  report.time("factor", sw.lap());
  // sample -> transfer -> spill, a block at a time
  detail::Transferred t = detail::transfer_frames(s, *engine, sides, frames, diag, report);
  sw.lap();

  detail::check_folds(s, sides.target, t.folds, diag);  // before anything is written
  detail::write_frames_obj(s, sides.target, frames, t.spill.get(), report);
  detail::write_output(s, sides.target, std::move(frames), t.spill.get(), diag, report);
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
  Side src = load_side(s.source, s.source_nodes, false, diag);
  Side tgt = load_side(s.target, s.target_nodes, false, diag);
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
