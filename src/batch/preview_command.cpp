// `dtx preview`: sample an animated file (and optionally its source) and
// render the chosen frames into a contact sheet.

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "pipeline_util.h"
#include "dtx/error.h"
#include "dtx/hash.h"
#include "dtx/pipeline.h"
#include "dtx/preview.h"
#include "dtx/read.h"

namespace dtx {

namespace {

struct Animated {
  SceneMesh scene;
  Clip clip;  // empty frames: rest pose only
};

Animated load_animated(const std::string& path, const std::string& animation, bool animated_nodes,
                       Diagnostics& diag) {
  Animated out;
  const Asset asset = read_asset(path, diag);
  MeshSelection sel;
  if (animated_nodes) sel.nodes = animated_mesh_nodes(asset);
  out.scene = scene_mesh(asset, sel);
  if (!asset.animations.empty()) {
    std::vector<int> which = select_animations(asset, animation.empty() ? std::vector<std::string>{}
                                                                                : std::vector<std::string>{animation});
    which.resize(1);
    out.clip = sample_animations(asset, out.scene, which, SampleOptions{}, diag).front();
  }
  if (out.clip.frames.empty()) {
    out.clip.times = {0.0};
    out.clip.frames = {out.scene.mesh.V};
  }
  return out;
}

// A reference mesh and its posed meshes (the --source-frames of retarget),
// one frame each at 30 fps, the rate retarget gives them.
Animated load_pose_sequence(const std::string& reference, const std::vector<std::string>& poses, Diagnostics& diag) {
  Animated out;
  out.scene = scene_mesh(read_asset(reference, diag), MeshSelection{});
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const TriMesh m = read_mesh(poses[i], diag);
    if (m.V.rows() != out.scene.mesh.V.rows())
      throw InputError(poses[i] + ": has " + std::to_string(m.V.rows()) + " vertices, the reference " + reference +
                       " has " + std::to_string(out.scene.mesh.V.rows()));
    out.clip.times.push_back(static_cast<double>(i) / 30.0);
    out.clip.frames.push_back(m.V);
  }
  return out;
}

bool is_static(const Clip& clip) {
  for (const Points& f : clip.frames)
    if ((f - clip.frames.front()).cwiseAbs().maxCoeff() > 0) return false;
  return true;
}

}  // namespace

RunReport preview(const PreviewSettings& s, Diagnostics& diag) {
  if (s.width < 16 || s.height < 16 || s.width > 4096 || s.height > 4096)
    throw UsageError("--size: panels must be 16..4096 pixels wide and high");
  if (detail::extension(s.output) != "png") throw UsageError("-o " + s.output + ": preview writes a .png");
  RunReport report;
  detail::Stopwatch sw;
  const Animated target = load_animated(s.file, s.animation, false, diag);
  report.inputs.push_back({"file", s.file, hash_file(s.file)});
  Animated source;
  if (!s.source_frames.empty() && s.source.empty())
    throw UsageError("--source-frames goes with --source, the reference mesh they pose");
  if (!s.source.empty()) {
    if (!s.source_frames.empty()) {
      if (!detail::is_static_mesh(s.source))
        throw UsageError("--source-frames goes with a static reference mesh (OBJ/PLY/OFF/STL) as --source, not " +
                         s.source);
      source = load_pose_sequence(s.source, s.source_frames, diag);
    } else {
      source = load_animated(s.source, s.animation, true, diag);
    }
    report.inputs.push_back({"source", s.source, hash_file(s.source)});
    for (const auto& f : s.source_frames) report.inputs.push_back({"source-frame", f, hash_file(f)});
    if (is_static(source.clip))
      diag.warn("--source " + s.source + ": does not move" +
                (s.source_frames.empty() ? std::string(" (no animation; give its poses with --source-frames)")
                                         : std::string(" (every --source-frames pose is the same)")) +
                ", every panel shows it at rest");
  }
  report.time("read+sample", sw.lap());

  const int n = static_cast<int>(target.clip.frames.size());
  std::vector<int> frames = s.frames;
  if (frames.empty()) {
    const int k = std::min(n, 12);
    for (int i = 0; i < k; ++i) frames.push_back(k == 1 ? 0 : static_cast<int>(std::lround(i * (n - 1.0) / (k - 1))));
  }
  for (int f : frames)
    if (f < 0 || f >= n)
      throw UsageError("--frames: frame " + std::to_string(f) + " is not in 0.." + std::to_string(n - 1) + " of " + s.file);

  std::vector<TriMesh> meshes;
  meshes.reserve(frames.size() * 2);
  std::vector<SheetCell> cells;
  for (int f : frames) {
    SheetCell cell;
    const double t = target.clip.times[f];
    if (!s.source.empty()) {
      const auto& st = source.clip.times;
      const auto it = std::min_element(st.begin(), st.end(), [&](double a, double b) {
        return std::abs(a - t) < std::abs(b - t);
      });
      meshes.push_back({source.clip.frames[it - st.begin()], source.scene.mesh.F});
    }
    meshes.push_back({target.clip.frames[f], target.scene.mesh.F});
    char label[64];
    std::snprintf(label, sizeof label, "%d  %.2fs", f, t);
    cell.label = label;
    cells.push_back(cell);
  }
  std::size_t m = 0;
  for (SheetCell& c : cells) {
    if (!s.source.empty()) c.meshes.push_back(&meshes[m++]);
    c.meshes.push_back(&meshes[m++]);
  }
  SheetOptions so;
  so.cell_width = s.width;
  so.cell_height = s.height;
  write_png(s.output, render_sheet(cells, so));
  report.time("render", sw.lap());
  report.outputs.push_back(s.output);
  report.counts["frames"] = frames.size();
  return report;
}

}  // namespace dtx
