// The option table of a retarget job (include/dtx/options.h).

#include "dtx/options.h"

#include <algorithm>
#include <cctype>
#include <type_traits>

#include <nlohmann/json.hpp>

#include "pipeline_util.h"
#include "dtx/error.h"
#include "dtx/path_safety.h"

namespace dtx {

namespace {

using S = RetargetSettings;
using T = OptionType;
using H = HashRole;

// The rows, in the order `dtx retarget --help` lists them. Fields left out
// keep OptionSpec's defaults (no choices, minimum 0, optional, not hashed,
// not an option of `dtx convert`).
std::vector<OptionSpec> make_table() {
  return {
      {.key = "source", .flag = "SOURCE", .type = T::Path, .field = &S::source,
       .help = "source animation: glTF/GLB, FBX or COLLADA (morph or skinned) or reference OBJ/PLY/OFF",
       .required = true, .hash = H::Content},
      {.key = "target", .flag = "TARGET", .type = T::Path, .field = &S::target,
       .help = "target mesh: glTF/GLB, FBX, COLLADA or OBJ/PLY/OFF/STL", .required = true, .hash = H::Content},
      {.key = "output", .flag = "-o,--output", .type = T::Path, .field = &S::output, .help = "output .glb or .gltf",
       .extensions = {"glb", "gltf"}, .required = true, .hash = H::FileName, .convert = true},
      {.key = "source-frames", .flag = "--source-frames", .type = T::Paths, .field = &S::source_frames,
       .help = "posed meshes of a static source, in frame order", .hash = H::Content},
      {.key = "markers", .flag = "--markers", .type = T::Path, .field = &S::markers,
       .help = "markers file (JSON, .cons or YAML) for a source and target of different topology, or \"auto\": "
               "none, the closest-point fit alone where the rest meshes overlap (also what a job without "
               "markers does then; docs/markers.md)",
       .hash = H::Content},
      {.key = "correspondence", .flag = "--correspondence", .type = T::Path, .field = &S::correspondence,
       .help = "correspondence file made by `dtx correspond`", .hash = H::Content},
      {.key = "cache-dir", .flag = "--cache-dir", .type = T::Path, .field = &S::cache_dir,
       .help = "folder caching correspondences computed from markers"},
      {.key = "pin", .flag = "--pin", .type = T::Path, .field = &S::pins,
       .help = "pins file (markers format): target vertices that follow source vertices", .hash = H::Content},
      {.key = "frames-obj", .flag = "--frames-obj", .type = T::Path, .field = &S::frames_obj,
       .help = "also write every transferred frame as an OBJ into this folder", .convert = true},
      {.key = "fitted", .flag = "--fitted", .type = T::Path, .field = &S::fitted,
       .help = "write the source fitted onto the target (OBJ), for inspection", .extensions = {"obj"}},
      {.key = "animation", .flag = "--animation", .type = T::Strings, .field = &S::animations,
       .help = "clip to transfer, by name or index (repeatable; default all)", .hash = H::Value, .convert = true},
      {.key = "source-node", .flag = "--source-node", .type = T::Strings, .field = &S::source_nodes,
       .help = "source node(s) to read meshes from (default: animated meshes)", .hash = H::Value},
      {.key = "target-node", .flag = "--target-node", .type = T::Strings, .field = &S::target_nodes,
       .help = "target node(s) to retarget onto (default: every mesh)", .hash = H::Value},
      {.key = "fps", .flag = "--fps", .type = T::Number, .field = &S::fps,
       .help = "sample clips at this rate instead of at their keyframe times", .hash = H::Value, .convert = true},
      {.key = "mode", .flag = "--mode", .type = T::Choice, .field = &S::mode,
       .help = "frames: one morph target per frame; targets: one per source morph target; auto: targets for a "
               "morph-animated source",
       .choices = {"auto", "frames", "targets"}, .hash = H::Value, .convert = true},
      {.key = "interpolation", .flag = "--interpolation", .type = T::Choice, .field = &S::interpolation,
       .help = "weights interpolation between frames (frames mode)", .choices = {"linear", "step"},
       .hash = H::Value, .convert = true},
      {.key = "quantize", .flag = "--quantize", .type = T::Flag, .field = &S::quantize,
       .help = "write KHR_mesh_quantization morph deltas", .hash = H::Value, .convert = true},
      {.key = "max-error", .flag = "--max-error", .type = T::Number, .field = &S::max_error,
       .help = "replace per-frame targets by a smaller basis reproducing every frame within this fraction of the "
               "bounding-box diagonal; 0: one target per frame; default: 1e-4 for more than 64 frames, else 0",
       .hash = H::Value, .convert = true},
      {.key = "weights", .flag = "--weights", .type = T::Choice, .field = &S::weights,
       .help = "with a basis: nonnegative (every weight in [0, 1], for importers that clamp shape keys) or "
               "signed (one target fewer)",
       .choices = {"nonnegative", "signed"}, .hash = H::Value, .convert = true},
      {.key = "keep-target-rig", .flag = "--keep-target-rig", .type = T::Flag, .field = &S::keep_target_rig,
       .help = "keep the target's skin and joints (at bind pose)", .hash = H::Value},
      {.key = "threshold", .flag = "--threshold", .type = T::Number, .field = &S::threshold,
       .help = "compatible-triangle distance threshold, in mean target edge lengths (default 1)", .hash = H::Value},
      {.key = "orientation", .flag = "--orientation", .type = T::Choice, .field = &S::orientation,
       .help = "gradient rotation: auto (identity, axis-aligned or fitted, from the markers), identity, fitted",
       .choices = {"auto", "identity", "fitted"}, .hash = H::Value},
      {.key = "max-fit-distance", .flag = "--max-fit-distance", .type = T::Number, .field = &S::max_fit_distance,
       .help = "fail (exit 10, no output) when the fit's mean distance exceeds this fraction of the target's bbox "
               "diagonal"},
      {.key = "block-frames", .flag = "--block-frames", .type = T::Integer, .field = &S::block_frames,
       .help = "frames sampled, transferred and spilled to a temporary file per block (memory of one block; the "
               "output does not depend on it), rounded up to a multiple of the solver's 32; default 64"},
      {.key = "max-folds", .flag = "--max-folds", .type = T::Integer, .field = &S::max_folds,
       .help = "fail (exit 10, no output) when a transferred frame folds more target triangles than this"},
  };
}

// The value of a member as a number (enums by their index), for the checks.
template <class V>
double as_number(const V& v) {
  if constexpr (std::is_enum_v<V>)
    return static_cast<double>(static_cast<int>(v));
  else if constexpr (std::is_arithmetic_v<V>)
    return static_cast<double>(v);
  else
    return 0;
}

}  // namespace

const std::vector<OptionSpec>& retarget_options() {
  static const std::vector<OptionSpec> table = make_table();
  return table;
}

const OptionSpec* find_option(const std::string& key) {
  for (const OptionSpec& o : retarget_options())
    if (o.key == key) return &o;
  return nullptr;
}

std::string option_name(const OptionSpec& spec) { return spec.flag.substr(0, spec.flag.find(',')); }

std::string choice_name(const RetargetSettings& s, const OptionSpec& spec) {
  return std::visit(
      [&](auto member) -> std::string {
        using V = std::decay_t<decltype(s.*member)>;
        if constexpr (std::is_enum_v<V>) {
          const auto i = static_cast<std::size_t>(static_cast<int>(s.*member));
          return i < spec.choices.size() ? spec.choices[i] : std::string();
        } else {
          return std::string();
        }
      },
      spec.field);
}

void set_choice(RetargetSettings& s, const OptionSpec& spec, const std::string& name) {
  const auto it = std::find(spec.choices.begin(), spec.choices.end(), name);
  if (it == spec.choices.end()) {
    std::string list;
    for (std::size_t i = 0; i < spec.choices.size(); ++i)
      list += (i ? i + 1 == spec.choices.size() ? " or " : ", " : "") + spec.choices[i];
    throw UsageError(option_name(spec) + " must be " + list + ", not '" + name + "'");
  }
  std::visit(
      [&](auto member) {
        using V = std::decay_t<decltype(s.*member)>;
        if constexpr (std::is_enum_v<V>) s.*member = static_cast<V>(it - spec.choices.begin());
      },
      spec.field);
}

void check_option_values(const RetargetSettings& s) {
  static const RetargetSettings defaults;
  for (const OptionSpec& o : retarget_options()) {
    const std::string name = option_name(o);
    std::visit(
        [&](auto member) {
          using V = std::decay_t<decltype(s.*member)>;
          const V& v = s.*member;
          if constexpr (std::is_same_v<V, std::string>) {
            check_path_characters(v, name);
            if (!v.empty() && !o.extensions.empty() &&
                std::find(o.extensions.begin(), o.extensions.end(), detail::extension(v)) == o.extensions.end()) {
              std::string list;
              for (std::size_t i = 0; i < o.extensions.size(); ++i)
                list += (i ? " or ." : ".") + o.extensions[i];
              throw UsageError(name + " " + v + ": must end in " + list);
            }
          } else if constexpr (std::is_same_v<V, std::vector<std::string>>) {
            if (o.type == OptionType::Paths)
              for (const std::string& p : v) check_path_characters(p, name);
          } else if constexpr (std::is_enum_v<V>) {
            if (choice_name(s, o).empty())
              throw UsageError(name + ": value " + std::to_string(static_cast<int>(v)) + " is none of its choices");
          } else if constexpr (std::is_arithmetic_v<V> && !std::is_same_v<V, bool>) {
            if (as_number(v) < o.minimum && v != defaults.*member)
              throw UsageError(name + " must be >= " + std::to_string(static_cast<long long>(o.minimum)));
          }
        },
        o.field);
  }
}

std::string manifest_options_schema() {
  using nlohmann::json;
  json props = json::object();
  for (const OptionSpec& o : retarget_options()) {
    json p;
    switch (o.type) {
      case OptionType::Path:
        p = {{"type", "string"}};
        if (!o.extensions.empty()) {
          std::string alt;
          for (const std::string& e : o.extensions) alt += (alt.empty() ? "" : "|") + e;
          p["pattern"] = "\\.(" + alt + ")$";
        }
        break;
      case OptionType::Paths:
      case OptionType::Strings: p = {{"$ref", "#/$defs/strings"}}; break;
      case OptionType::Number: p = {{"type", "number"}, {"minimum", static_cast<long long>(o.minimum)}}; break;
      case OptionType::Integer: p = {{"type", "integer"}, {"minimum", static_cast<long long>(o.minimum)}}; break;
      case OptionType::Flag: p = {{"type", "boolean"}}; break;
      case OptionType::Choice: p = {{"enum", o.choices}}; break;
    }
    p["description"] = o.help;
    props[o.key] = p;
  }
  // A job's own keys, allowed beside its options.
  props["name"] = {{"type", "string"}};
  props["options"] = {{"type", "object"}};
  return json{{"type", "object"}, {"properties", props}, {"additionalProperties", false}}.dump();
}

}  // namespace dtx
