// `dtx markers check`, `auto`, `convert` and `edit` (docs/markers.md): the CLI
// assembles the read, sample, prepare and correspond stages and the editor.

#include "markers_command.h"

#include <atomic>
#include <csignal>
#include <chrono>
#include <cstdio>
#include <thread>
#include <map>
#include <iostream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "dtx/atomic_file.h"
#include "dtx/correspond.h"
#include "dtx/editor.h"
#include "dtx/error.h"
#include "dtx/markers.h"
#include "dtx/path_safety.h"
#include "dtx/prepare.h"
#include "dtx/read.h"
#include "dtx/sample.h"
#include "dtx/side.h"

namespace dtx::cli {

namespace {

WeldedMesh load(const std::string& path, const std::vector<std::string>& nodes, Diagnostics& diag) {
  const Asset asset = read_asset(path, diag);
  MeshSelection sel;
  sel.nodes = nodes;
  const SceneMesh scene = scene_mesh(asset, sel);
  if (scene.mesh.F.rows() == 0) throw InputError(path + ": the selected meshes have no triangles");
  return weld(scene.mesh);
}

// A skinned scene as dtx markers auto needs it: every joint of the skins of
// the selected skinned instances, at its rest world position, and each
// welded vertex's weights (from its first original vertex).
Rig load_rig(const std::string& path, const std::vector<std::string>& nodes, Diagnostics& diag, WeldedMesh* welded) {
  const Asset asset = read_asset(path, diag);
  MeshSelection sel;
  sel.nodes = nodes;
  const SceneMesh scene = scene_mesh(asset, sel);
  if (scene.mesh.F.rows() == 0) throw InputError(path + ": the selected meshes have no triangles");
  *welded = weld(scene.mesh);
  const std::vector<Eigen::Affine3d> world = world_transforms(asset, rest_state(asset));
  Rig rig;
  std::map<int, int> column;  // node -> joint column
  for (const Instance& in : scene.instances) {
    const int skin = in.skinned ? asset.nodes[in.node].skin : -1;
    if (skin < 0) continue;
    for (int node : asset.skins[skin].joints)
      if (column.emplace(node, static_cast<int>(rig.joints.size())).second) {
        rig.joints.push_back(asset.nodes[node].name);
        rig.positions.push_back(world[node].translation());
      }
  }
  if (rig.joints.empty())
    throw UsageError(path + ": the selected meshes are not skinned; dtx markers auto pairs the joints of two "
                     "skinned meshes (docs/markers.md)");
  rig.weights = Eigen::MatrixXd::Zero(welded->mesh.V.rows(), static_cast<Eigen::Index>(rig.joints.size()));
  for (const Instance& in : scene.instances) {
    const int skin = in.skinned ? asset.nodes[in.node].skin : -1;
    if (skin < 0) continue;
    const Primitive& prim = asset.meshes[in.mesh].primitives[in.primitive];
    const std::vector<int>& joints = asset.skins[skin].joints;
    for (int v = 0; v < in.vertex_count && v < prim.joints.rows(); ++v) {
      const int original = in.first_vertex + v, w = welded->to_welded[original];
      if (welded->to_original[w] != original) continue;
      for (Eigen::Index c = 0; c < prim.joints.cols(); ++c) {
        const int j = prim.joints(v, c);
        if (j >= 0 && j < static_cast<int>(joints.size()) && prim.weights(v, c) > 0)
          rig.weights(w, column.at(joints[j])) += prim.weights(v, c);
      }
    }
  }
  return rig;
}

nlohmann::ordered_json vec(const Eigen::Vector3d& v) { return nlohmann::ordered_json::array({v.x(), v.y(), v.z()}); }

std::string flags_text(const MarkerCheckEntry& e) {
  std::string s;
  auto add = [&](const std::string& f) { s += (s.empty() ? "" : ", ") + f; };
  if (e.outlier) add("OUTLIER");
  if (e.duplicate_of >= 0) add("duplicate of " + std::to_string(e.duplicate_of));
  if (e.conflict_with >= 0) add("source vertex also paired by " + std::to_string(e.conflict_with));
  if (e.shares_target_with >= 0) add("target vertex also used by " + std::to_string(e.shares_target_with));
  if (e.near_duplicate_of >= 0) add("near-duplicate of " + std::to_string(e.near_duplicate_of));
  return s;
}

// Lower-cased extension of a path, with its dot ("" when none).
std::string extension(const std::string& path) {
  const std::size_t dot = path.find_last_of('.');
  std::string ext = dot == std::string::npos ? std::string() : path.substr(dot);
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

// SIGINT/SIGTERM while the editor serves: instead of the process-wide
// handler (which _exits at once), a handler that only records the signal, and
// a waiter that then stops the editor, so that the command ends through its
// normal path (exit 8). Masking the signals would not do: threads started
// before (OpenBLAS's) would still take them.
volatile std::sig_atomic_t g_edit_signal = 0;
extern "C" void on_edit_signal(int sig) { g_edit_signal = sig; }

class SignalStop {
 public:
  SignalStop() {
    g_edit_signal = 0;
    struct sigaction sa {};
    sa.sa_handler = on_edit_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, &old_int_);
    sigaction(SIGTERM, &sa, &old_term_);
  }
  ~SignalStop() {
    finish();
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
  }
  SignalStop(const SignalStop&) = delete;
  SignalStop& operator=(const SignalStop&) = delete;
  //! Starts watching; the first signal stops the editor.
  void watch(MarkerEditor& editor) {
    waiter_ = std::thread([this, &editor] {
      while (!finished_) {
        if (g_edit_signal) {
          editor.stop();
          return;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    });
  }
  void finish() {
    finished_ = true;
    if (waiter_.joinable()) waiter_.join();
  }
  int signal() const { return g_edit_signal; }

 private:
  struct sigaction old_int_ {}, old_term_ {};
  std::thread waiter_;
  std::atomic<bool> finished_{false};
};

std::string fmt(const char* f, double a, double b = 0, double c = 0) {
  char buf[128];
  std::snprintf(buf, sizeof buf, f, a, b, c);
  return buf;
}

}  // namespace

MarkersCommand::MarkersCommand(CLI::App& app) {
  markers_ = app.add_subcommand("markers", "make markers from rigs or in the browser, check marker files, convert between their formats (docs/markers.md)");
  markers_->require_subcommand(1);
  markers_->footer("Example:\n  dtx markers edit horse.obj camel.obj -o horse-camel.json\n"
                   "  dtx markers check horse.obj camel.obj --markers horse-camel.cons\n"
                   "  dtx markers convert markers.yaml -o markers.cons");
  check_ = markers_->add_subcommand("check", "list each marker's positions and residual after the similarity "
                                             "pre-alignment, flag outliers and duplicates, print the fit figures")
               ->footer("Example:\n  dtx markers check horse.obj camel.obj --markers horse-camel.cons --strict\n"
                        "Exit codes: 0 checked (flags are printed), 12 with --strict when a marker is flagged");
  check_->add_option("SOURCE", source_, "source reference mesh")->required();
  check_->add_option("TARGET", target_, "target reference mesh")->required();
  check_->add_option("--markers", markers_file_, "markers file (JSON, .cons or YAML)")->required();
  check_->add_option("--source-node", source_nodes_, "source node(s)");
  check_->add_option("--target-node", target_nodes_, "target node(s)");
  check_->add_flag("--json", json_, "machine-readable output (schemas/markers-check.schema.json)");
  check_->add_flag("--strict", strict_, "exit 12 when any marker is flagged");
  check_->add_flag("--no-fit", no_fit_, "skip the correspondence fit (residuals and flags only)");
  check_->add_option("--outlier-factor", outlier_factor_,
                     "outlier: residual above this multiple of the median residual (default 4.5)")
      ->check(CLI::PositiveNumber);
  check_->add_option("--near", near_,
                     "near-duplicates: both ends within this fraction of each mesh's bbox diagonal (default 0.005)")
      ->check(CLI::NonNegativeNumber);

  auto_ = markers_->add_subcommand("auto", "markers from two skinned meshes whose joints pair by name (or through "
                                          "--joint-map): one marker per joint pair on the vertices it dominates")
              ->footer("Example:\n  dtx markers auto Fox.glb Fox-remesh.glb -o markers.json\n"
                       "  dtx markers auto hero.glb villain.glb --joint-map joints.json -o markers.json");
  auto_->add_option("SOURCE", source_, "skinned source mesh (glTF/GLB)")->required();
  auto_->add_option("TARGET", target_, "skinned target mesh (glTF/GLB)")->required();
  auto_->add_option("-o,--output", output_, "markers JSON to write (schemas/markers.schema.json)")->required();
  auto_->add_option("--joint-map", joint_map_, "JSON source joint name -> target joint name (schemas/joint-map.schema.json)");
  auto_->add_option("--source-node", source_nodes_, "source node(s)");
  auto_->add_option("--target-node", target_nodes_, "target node(s)");
  auto_->add_flag("--force", force_, "allow an output that is an input");

  edit_ = markers_->add_subcommand("edit", "pick markers in the browser: serves an editor of the two rest meshes on "
                                          "127.0.0.1 (a one-time token in the printed URL) until the page says done")
              ->footer("Example:\n  dtx markers edit horse.obj camel.obj -o markers.json\n"
                       "  dtx markers edit horse.obj camel.obj --markers horse-camel.cons -o markers.json\n"
                       "Exit codes: 0 the page said done, 8 stopped by Ctrl-C or SIGTERM (what was saved stays)");
  edit_->add_option("SOURCE", source_, "source reference mesh")->required();
  edit_->add_option("TARGET", target_, "target reference mesh")->required();
  edit_->add_option("-o,--output", output_, "markers JSON that Save writes (position markers, schemas/markers.schema.json)")
      ->required();
  edit_->add_option("--markers", markers_file_, "markers to start from (JSON, .cons or YAML)");
  edit_->add_option("--source-node", source_nodes_, "source node(s)");
  edit_->add_option("--target-node", target_nodes_, "target node(s)");
  edit_->add_option("--port", port_, "port on 127.0.0.1 (default: a free one)")->check(CLI::Range(1, 65535));
  edit_->add_flag("--force", force_, "allow an output that is an input");

  convert_ = markers_->add_subcommand("convert", "convert a markers file (JSON, .cons, YAML) to .cons or JSON")
                 ->footer("Example:\n  dtx markers convert markers.yaml -o markers.cons\n"
                          "  dtx markers convert edited.json -o markers.cons --source horse.obj --target camel.obj");
  convert_->add_option("IN", input_, "markers file (JSON, .cons or YAML)")->required();
  convert_->add_option("-o,--output", output_, "OUT.cons or OUT.json")->required();
  convert_->add_option("--source", source_, "source mesh: position markers become its nearest vertex indices");
  convert_->add_option("--target", target_, "target mesh: position markers become its nearest vertex indices");
  convert_->add_option("--source-node", source_nodes_, "source node(s)");
  convert_->add_option("--target-node", target_nodes_, "target node(s)");
  convert_->add_flag("--force", force_, "allow the output to be the input");
}

int MarkersCommand::run(Diagnostics& diag) const {
  if (check_->parsed()) return run_check(diag);
  if (auto_->parsed()) return run_auto(diag);
  if (edit_->parsed()) return run_edit(diag);
  return run_convert(diag);
}

int MarkersCommand::run_convert(Diagnostics& diag) const {
  for (const std::string* p : {&input_, &output_, &source_, &target_}) check_path_characters(*p, "markers convert");
  if (source_.empty() != target_.empty())
    throw UsageError("markers convert: --source and --target go together (the meshes the markers pair)");
  const std::string ext = extension(output_);
  if (ext != ".cons" && ext != ".json")
    throw UsageError("-o " + output_ + ": the output must end in .cons or .json");
  if (!force_) check_outputs({{"input", input_}, {"--source", source_}, {"--target", target_}}, {{"-o", output_}});
  check_writable(output_);
  MarkerFile m = read_markers(input_);
  double snapped = -1;
  if (!source_.empty())  // every end becomes a vertex index of the meshes as dtx reads them
    m = markers_to_indices(m, load(source_, source_nodes_, diag), load(target_, target_nodes_, diag), &snapped);
  const std::string text = ext == ".cons" ? format_cons(m, input_) : format_markers_json(m);
  write_file_atomic(output_, text);
  std::cout << m.markers.size() << " markers written to " << output_;
  if (snapped >= 0) std::cout << " (positions snapped to the nearest vertex, by at most " << snapped << " of the bbox diagonal)";
  std::cout << "\n";
  return 0;
}

int MarkersCommand::run_auto(Diagnostics& diag) const {
  for (const std::string* p : {&source_, &target_, &output_, &joint_map_}) check_path_characters(*p, "markers auto");
  if (extension(output_) != ".json") throw UsageError("-o " + output_ + ": the rig markers are position markers, written as .json");
  if (!force_) check_outputs({{"SOURCE", source_}, {"TARGET", target_}, {"--joint-map", joint_map_}}, {{"-o", output_}});
  check_writable(output_);
  const auto joint_map = joint_map_.empty() ? std::vector<std::pair<std::string, std::string>>{} : read_joint_map(joint_map_);
  WeldedMesh src, tgt;
  const Rig src_rig = load_rig(source_, source_nodes_, diag, &src);
  const Rig tgt_rig = load_rig(target_, target_nodes_, diag, &tgt);
  RigMarkers r = rig_markers(src_rig, src, tgt_rig, tgt, joint_map);
  r.markers.path = output_;
  resolve_markers(r.markers, src, tgt);  // refuses collinear placements before anything is written
  write_file_atomic(output_, format_markers_json(r.markers));
  auto list = [](const std::vector<std::string>& v) {
    std::string s;
    for (const std::string& x : v) s += (s.empty() ? "" : ", ") + x;
    return s.empty() ? std::string("none") : s;
  };
  std::cout << r.pairs.size() << " joint pairs placed as markers (source " << src_rig.joints.size() << " joints, target "
            << tgt_rig.joints.size() << ")\n"
            << "unmatched source joints: " << list(r.unmatched_source) << "\n"
            << "unmatched target joints: " << list(r.unmatched_target) << "\n";
  for (const std::string& k : r.skipped) std::cout << "skipped: " << k << "\n";
  std::cout << "wrote " << output_ << "; check it with: dtx markers check " << source_ << " " << target_
            << " --markers " << output_ << "\n";
  return 0;
}

int MarkersCommand::run_edit(Diagnostics& diag) const {
  for (const std::string* p : {&source_, &target_, &output_, &markers_file_}) check_path_characters(*p, "markers edit");
  if (extension(output_) != ".json") throw UsageError("-o " + output_ + ": the editor writes position markers, as .json");
  if (!force_) check_outputs({{"SOURCE", source_}, {"TARGET", target_}, {"--markers", markers_file_}}, {{"-o", output_}});
  check_writable(output_);
  const Side src = load_side(source_, source_nodes_, false, diag);
  const Side tgt = load_side(target_, target_nodes_, false, diag);
  std::vector<EditorPair> initial;
  if (!markers_file_.empty()) initial = editor_pairs(read_markers(markers_file_), src.welded, tgt.welded);
  EditorSettings settings{source_, target_, output_, port_};
  MarkerEditor editor(src.welded, tgt.welded, std::move(initial), settings);
  SignalStop signals;
  editor.start();
  std::cout << "dtx markers edit: open " << editor.url() << "\n"
            << "  source " << source_ << ": " << describe_selection(src) << "\n"
            << "  target " << target_ << ": " << describe_selection(tgt) << "\n"
            << "  Save writes " << output_ << "; Done on the page (or Ctrl-C) stops the server" << std::endl;
  signals.watch(editor);
  editor.wait();
  signals.finish();
  const std::string saved = editor.saves() ? "markers saved to " + output_ : "nothing saved";
  if (!editor.done()) {
    std::cerr << "dtx markers edit: interrupted (signal " << signals.signal() << "); " << saved << "\n";
    return static_cast<int>(ErrorKind::Interrupted);
  }
  std::cout << "dtx markers edit: done; " << saved << "\n";
  return 0;
}

int MarkersCommand::run_check(Diagnostics& diag) const {
  for (const std::string* p : {&source_, &target_, &markers_file_}) check_path_characters(*p, "markers check");
  const WeldedMesh src = load(source_, source_nodes_, diag);
  const WeldedMesh tgt = load(target_, target_nodes_, diag);
  const MarkerFile file = read_markers(markers_file_);
  MarkerCheckOptions opt;
  if (outlier_factor_ > 0) opt.outlier_factor = outlier_factor_;
  if (near_ >= 0) opt.near_fraction = near_;
  const MarkerCheck c = check_markers(file, src, tgt, opt);

  bool fit_ok = false;
  std::string fit_error;
  CorrespondReport fr;
  if (!no_fit_) {
    try {
      fr = correspond(src.mesh, tgt.mesh, c.fit_markers, {}, &diag).report;
      fit_ok = true;
    } catch (const CorrespondenceError& e) {
      fit_error = e.what();
    } catch (const SolverError& e) {
      fit_error = e.what();
    }
  }
  const int flagged = c.flagged() + (!no_fit_ && !fit_ok ? 1 : 0);

  if (json_) {
    nlohmann::ordered_json j;
    j["format"] = "dtx-markers-check";
    j["version"] = 1;
    j["source"] = source_;
    j["target"] = target_;
    j["markers_file"] = markers_file_;
    j["markers"] = static_cast<int>(c.entries.size());
    j["distinct"] = c.distinct;
    j["similarity"] = {{"scale", c.scale},
                       {"rotation", {vec(c.rotation.row(0).transpose()), vec(c.rotation.row(1).transpose()),
                                     vec(c.rotation.row(2).transpose())}},
                       {"translation", vec(c.translation)}};
    j["source_diagonal"] = c.source_diagonal;
    j["target_diagonal"] = c.target_diagonal;
    j["residual"] = {{"median", c.median_residual}, {"max", c.max_residual}, {"rms", c.rms_residual},
                     {"outlier_factor", opt.outlier_factor}, {"outlier_limit", c.outlier_limit}};
    j["near_fraction"] = opt.near_fraction;
    j["counts"] = {{"flagged", c.flagged()},         {"outliers", c.outliers},
                   {"duplicates", c.duplicates},     {"conflicts", c.conflicts},
                   {"shared_targets", c.shared_targets}, {"near_duplicates", c.near_duplicates}};
    auto idx = [](int i) { return i >= 0 ? nlohmann::ordered_json(i) : nlohmann::ordered_json(nullptr); };
    nlohmann::ordered_json list = nlohmann::ordered_json::array();
    for (const MarkerCheckEntry& e : c.entries) {
      const MarkerSpec& spec = file.markers[e.index];
      nlohmann::ordered_json m;
      m["index"] = e.index;
      if (!e.name.empty()) m["name"] = e.name;
      m["source"] = {{"vertex", idx(spec.source.vertex)}, {"welded", e.source_vertex}, {"position", vec(e.source_position)}};
      m["target"] = {{"vertex", idx(spec.target.vertex)}, {"welded", e.target_vertex}, {"position", vec(e.target_position)}};
      m["residual"] = e.residual;
      m["flagged"] = e.flagged();
      m["outlier"] = e.outlier;
      m["duplicate_of"] = idx(e.duplicate_of);
      m["conflict_with"] = idx(e.conflict_with);
      m["shares_target_with"] = idx(e.shares_target_with);
      m["near_duplicate_of"] = idx(e.near_duplicate_of);
      list.push_back(std::move(m));
    }
    j["entries"] = std::move(list);
    if (no_fit_) {
      j["fit"] = nullptr;
    } else if (fit_ok) {
      j["fit"] = {{"ok", true},
                  {"mean_distance", fr.mean_distance},
                  {"max_distance", fr.max_distance},
                  {"flipped_triangles", fr.flipped_triangles},
                  {"pairs", fr.pairs},
                  {"source_unmatched", fr.source_unmatched},
                  {"target_fallback", fr.target_fallback}};
    } else {
      j["fit"] = {{"ok", false}, {"error", fit_error}};
    }
    j["status"] = flagged ? "flagged" : "ok";
    std::cout << j.dump(1) << "\n";
  } else {
    std::ostringstream o;
    o << "markers " << markers_file_ << ": " << c.entries.size() << " (" << c.distinct << " distinct), "
      << "similarity scale " << fmt("%.4g", c.scale) << "\n";
    o << "residuals after the similarity pre-alignment, in target bbox diagonals (" << fmt("%.4g", c.target_diagonal)
      << "): median " << fmt("%.4f", c.median_residual) << ", rms " << fmt("%.4f", c.rms_residual) << ", max "
      << fmt("%.4f", c.max_residual) << "; outlier above " << fmt("%.4f", c.outlier_limit) << " ("
      << fmt("%g", opt.outlier_factor) << " x median)\n";
    o << "  #  name                 source (vertex: x y z)                       target (vertex: x y z)"
         "                       residual  flags\n";
    for (const MarkerCheckEntry& e : c.entries) {
      const MarkerSpec& spec = file.markers[e.index];
      auto end = [&](int orig, int welded, const Eigen::Vector3d& p) {
        char b[96];
        std::snprintf(b, sizeof b, "%7s: %10.5g %10.5g %10.5g", orig >= 0 ? std::to_string(orig).c_str() : "pos",
                      p.x(), p.y(), p.z());
        (void)welded;
        return std::string(b);
      };
      char head[64];
      std::snprintf(head, sizeof head, "%3d  %-20.20s ", e.index, e.name.c_str());
      o << head << end(spec.source.vertex, e.source_vertex, e.source_position) << "   "
        << end(spec.target.vertex, e.target_vertex, e.target_position) << "   " << fmt("%8.4f", e.residual) << "  "
        << flags_text(e) << "\n";
    }
    o << "flagged: " << c.flagged() << " (" << c.outliers << " outliers, " << c.duplicates << " duplicates, "
      << c.conflicts << " conflicting, " << c.shared_targets << " sharing a target vertex, " << c.near_duplicates
      << " near-duplicates)\n";
    if (no_fit_)
      o << "fit: skipped (--no-fit)\n";
    else if (fit_ok)
      o << "fit: mean distance " << fmt("%.5f", fr.mean_distance) << ", max " << fmt("%.5f", fr.max_distance)
        << " (target bbox diagonals), " << fr.flipped_triangles << " flipped triangles, " << fr.pairs << " pairs, "
        << fr.source_unmatched << " source triangles unmatched, " << fr.target_fallback << " target fallbacks\n";
    else
      o << "fit: FAILED: " << fit_error << "\n";
    std::cout << o.str();
  }
  return strict_ && flagged ? kExitMarkersFlagged : 0;
}

}  // namespace dtx::cli
