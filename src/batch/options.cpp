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

std::vector<OptionSpec> make_table() {
  auto row = [](std::string key, std::string flag, T type, OptionField field, std::string help) {
    OptionSpec o;
    o.key = std::move(key);
    o.flag = std::move(flag);
    o.type = type;
    o.field = field;
    o.help = std::move(help);
    return o;
  };
  auto with = [](OptionSpec o, auto&& change) {
    change(o);
    return o;
  };
  return {
      with(row("source", "SOURCE", T::Path, &S::source,
               "source animation: glTF/GLB, FBX or COLLADA (morph or skinned) or reference OBJ/PLY/OFF"),
           [](OptionSpec& o) { o.required = true, o.hash = H::Content; }),
      with(row("target", "TARGET", T::Path, &S::target, "target mesh: glTF/GLB, FBX, COLLADA or OBJ/PLY/OFF/STL"),
           [](OptionSpec& o) { o.required = true, o.hash = H::Content; }),
      with(row("output", "-o,--output", T::Path, &S::output, "output .glb or .gltf"),
           [](OptionSpec& o) { o.required = true, o.hash = H::FileName, o.convert = true, o.extensions = {"glb", "gltf"}; }),
      with(row("source-frames", "--source-frames", T::Paths, &S::source_frames,
               "posed meshes of a static source, in frame order"),
           [](OptionSpec& o) { o.hash = H::Content; }),
      with(row("markers", "--markers", T::Path, &S::markers,
               "markers file (JSON, .cons or YAML) for a source and target of different topology, or \"auto\": "
               "none, the closest-point fit alone where the rest meshes overlap (also what a job without "
               "markers does then; docs/markers.md)"),
           [](OptionSpec& o) { o.hash = H::Content; }),
      with(row("correspondence", "--correspondence", T::Path, &S::correspondence,
               "correspondence file made by `dtx correspond`"),
           [](OptionSpec& o) { o.hash = H::Content; }),
      row("cache-dir", "--cache-dir", T::Path, &S::cache_dir, "folder caching correspondences computed from markers"),
      with(row("pin", "--pin", T::Path, &S::pins,
               "pins file (markers format): target vertices that follow source vertices"),
           [](OptionSpec& o) { o.hash = H::Content; }),
      with(row("frames-obj", "--frames-obj", T::Path, &S::frames_obj,
               "also write every transferred frame as an OBJ into this folder"),
           [](OptionSpec& o) { o.convert = true; }),
      with(row("fitted", "--fitted", T::Path, &S::fitted,
               "write the source fitted onto the target (OBJ), for inspection"),
           [](OptionSpec& o) { o.extensions = {"obj"}; }),
      with(row("animation", "--animation", T::Strings, &S::animations,
               "clip to transfer, by name or index (repeatable; default all)"),
           [](OptionSpec& o) { o.hash = H::Value, o.convert = true; }),
      with(row("source-node", "--source-node", T::Strings, &S::source_nodes,
               "source node(s) to read meshes from (default: animated meshes)"),
           [](OptionSpec& o) { o.hash = H::Value; }),
      with(row("target-node", "--target-node", T::Strings, &S::target_nodes,
               "target node(s) to retarget onto (default: every mesh)"),
           [](OptionSpec& o) { o.hash = H::Value; }),
      with(row("fps", "--fps", T::Number, &S::fps, "sample clips at this rate instead of at their keyframe times"),
           [](OptionSpec& o) { o.hash = H::Value, o.convert = true; }),
      with(row("mode", "--mode", T::Choice, &S::mode,
               "frames: one morph target per frame; targets: one per source morph target; auto: targets for a "
               "morph-animated source"),
           [](OptionSpec& o) { o.choices = {"auto", "frames", "targets"}, o.hash = H::Value, o.convert = true; }),
      with(row("interpolation", "--interpolation", T::Choice, &S::interpolation,
               "weights interpolation between frames (frames mode)"),
           [](OptionSpec& o) { o.choices = {"linear", "step"}, o.hash = H::Value, o.convert = true; }),
      with(row("quantize", "--quantize", T::Flag, &S::quantize, "write KHR_mesh_quantization morph deltas"),
           [](OptionSpec& o) { o.hash = H::Value, o.convert = true; }),
      with(row("max-error", "--max-error", T::Number, &S::max_error,
               "replace per-frame targets by a smaller basis reproducing every frame within this fraction of the "
               "bounding-box diagonal"),
           [](OptionSpec& o) { o.hash = H::Value, o.convert = true; }),
      with(row("keep-target-rig", "--keep-target-rig", T::Flag, &S::keep_target_rig,
               "keep the target's skin and joints (at bind pose)"),
           [](OptionSpec& o) { o.hash = H::Value; }),
      with(row("threshold", "--threshold", T::Number, &S::threshold,
               "compatible-triangle distance threshold, in mean target edge lengths (default 1)"),
           [](OptionSpec& o) { o.hash = H::Value; }),
      with(row("orientation", "--orientation", T::Choice, &S::orientation,
               "gradient rotation: auto (identity, axis-aligned or fitted, from the markers), identity, fitted"),
           [](OptionSpec& o) { o.choices = {"auto", "identity", "fitted"}, o.hash = H::Value; }),
      row("max-fit-distance", "--max-fit-distance", T::Number, &S::max_fit_distance,
          "fail (exit 10, no output) when the fit's mean distance exceeds this fraction of the target's bbox "
          "diagonal"),
      row("max-folds", "--max-folds", T::Integer, &S::max_folds,
          "fail (exit 10, no output) when a transferred frame folds more target triangles than this"),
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
