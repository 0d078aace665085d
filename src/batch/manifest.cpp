#include <glob.h>

#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>
#include <type_traits>
#include <variant>

#include <nlohmann/json.hpp>

#include "json_unique.h"
#include "dtx/atomic_file.h"
#include "dtx/batch.h"
#include "dtx/error.h"
#include "dtx/options.h"
#include "dtx/path_safety.h"

namespace dtx {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string resolve(const fs::path& base, const std::string& p) {
  if (p.empty()) return p;
  const fs::path path(p);
  return path.is_absolute() ? p : (base / path).lexically_normal().string();
}

std::vector<std::string> string_list(const json& v, const std::string& where) {
  if (v.is_string()) return check_path_characters(v.get<std::string>(), where), std::vector<std::string>{v.get<std::string>()};
  if (v.is_number_integer()) return {std::to_string(v.get<long long>())};
  if (!v.is_array()) throw InputError(where + ": expected a string or an array of strings");
  std::vector<std::string> out;
  for (const json& e : v) {
    if (e.is_string())
      check_path_characters(e.get<std::string>(), where), out.push_back(e.get<std::string>());
    else if (e.is_number_integer())
      out.push_back(std::to_string(e.get<long long>()));
    else
      throw InputError(where + ": expected strings");
  }
  return out;
}

// A path with * ? or [ is a pattern (glob(7)): its matches, sorted by name, in
// place of it; a pattern that matches nothing is an error, not an empty list.
std::vector<std::string> expand(const std::string& path, const std::string& where) {
  if (path.find_first_of("*?[") == std::string::npos) return {path};
  glob_t g{};
  const int rc = ::glob(path.c_str(), GLOB_ERR, nullptr, &g);
  std::vector<std::string> out;
  for (std::size_t i = 0; rc == 0 && i < g.gl_pathc; ++i) out.emplace_back(g.gl_pathv[i]);
  ::globfree(&g);
  if (rc == GLOB_NOMATCH || (rc == 0 && out.empty())) throw InputError(where + ": pattern " + path + " matches no file");
  if (rc != 0) throw InputError(where + ": cannot expand pattern " + path + " (unreadable folder)");
  return out;
}

std::string lower_ext(const std::string& p) {
  std::string e = fs::path(p).extension().string();
  for (char& c : e) c = char(std::tolower((unsigned char)c));
  return e;
}

// Applies one option (a row of dtx/options.h), named as the `dtx retarget`
// flag without dashes.
void apply(RetargetSettings& s, const std::string& key, const json& v, const fs::path& base,
           const std::string& where) {
  const std::string at = where + ": option '" + key + "'";
  const OptionSpec* o = find_option(key);
  if (!o) throw InputError(at + ": unknown option (options are named as the `dtx retarget` flags, e.g. \"max-error\")");
  auto str = [&]() {
    if (!v.is_string()) throw InputError(at + ": expected a string");
    check_path_characters(v.get<std::string>(), at);
    return v.get<std::string>();
  };
  std::visit(
      [&](auto member) {
        using V = std::decay_t<decltype(s.*member)>;
        V& field = s.*member;
        if constexpr (std::is_same_v<V, std::string>) {
          const bool auto_markers = member == &RetargetSettings::markers && str() == kAutoMarkers;
          field = auto_markers ? std::string(kAutoMarkers) : resolve(base, str());
          const std::string ext = lower_ext(field);
          if (!field.empty() && !o->extensions.empty() &&
              std::find(o->extensions.begin(), o->extensions.end(), ext.empty() ? ext : ext.substr(1)) ==
                  o->extensions.end())
            throw InputError(at + ": " + field + " must end in ." + o->extensions.front() +
                             (o->extensions.size() > 1 ? " or ." + o->extensions.back() : std::string()));
        } else if constexpr (std::is_same_v<V, std::vector<std::string>>) {
          field.clear();
          if (o->type == OptionType::Paths) {
            for (const auto& f : string_list(v, at))
              for (auto& m : expand(resolve(base, f), at)) field.push_back(std::move(m));
          } else {
            field = string_list(v, at);
          }
        } else if constexpr (std::is_same_v<V, bool>) {
          if (!v.is_boolean()) throw InputError(at + ": expected true or false");
          field = v.get<bool>();
        } else if constexpr (std::is_same_v<V, int>) {
          if (!v.is_number_integer() || v.get<long long>() < o->minimum || v.get<long long>() > 2147483647)
            throw InputError(at + ": expected a non-negative integer");
          field = static_cast<int>(v.get<long long>());
        } else if constexpr (std::is_same_v<V, double>) {
          if (!v.is_number() || v.get<double>() < o->minimum) throw InputError(at + ": expected a non-negative number");
          field = v.get<double>();
        } else {
          static_assert(std::is_enum_v<V>);
          const std::string name = str();
          if (std::find(o->choices.begin(), o->choices.end(), name) == o->choices.end()) {
            std::string list;
            for (const std::string& c : o->choices) list += (list.empty() ? "" : ", ") + c;
            throw InputError(at + ": '" + name + "' is not one of " + list);
          }
          set_choice(s, *o, name);
        }
      },
      o->field);
}


std::vector<std::string> job_inputs(const RetargetSettings& s) {
  std::vector<std::string> in{s.source, s.target, s.markers == kAutoMarkers ? std::string() : s.markers,
                              s.correspondence, s.pins};
  in.insert(in.end(), s.source_frames.begin(), s.source_frames.end());
  for (const std::string& g : {s.source, s.target})
    for (const std::string& f : referenced_files(g)) in.push_back(f);
  in.erase(std::remove(in.begin(), in.end(), std::string()), in.end());
  return in;
}

// Every written path under the output root (apply() checked their extensions).
void check_written_paths(const BatchJob& job, const std::string& where, const std::string& root,
                         const ManifestOptions& o) {
  const RetargetSettings& s = job.settings;
  if (o.allow_outside) return;
  std::vector<PathRole> written = job_outputs(s);
  if (!s.cache_dir.empty()) written.push_back({"cache-dir", s.cache_dir, true});
  for (const PathRole& w : written)
    if (!is_under(w.path, root))
      throw InputError(where + ": " + w.role + " " + w.path + " resolves to " + resolved_path(w.path) +
                       ", outside the output root " + resolved_path(root) +
                       " (give --output-root DIR, or --allow-outside to write there)");
}

// One pass over every job: each written file known by resolved path and by
// (device, inode), each frames folder by resolved path.
void check_collisions(const std::vector<BatchJob>& jobs, const std::string& manifest) {
  std::map<std::string, std::string> by_path;                        // resolved -> "job N input/output X"
  std::map<std::pair<dev_t, ino_t>, std::string> by_inode;
  std::map<std::string, std::string> folders;                        // frames folders
  auto key_of = [](const std::string& p, std::pair<dev_t, ino_t>& id) {
    struct stat st {};
    if (::stat(p.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return false;
    id = {st.st_dev, st.st_ino};
    return true;
  };
  auto remember = [&](const std::string& p, const std::string& who) {
    by_path.emplace(resolved_path(p), who);
    std::pair<dev_t, ino_t> id;
    if (key_of(p, id)) by_inode.emplace(id, who);
  };
  auto find = [&](const std::string& p) -> const std::string* {
    auto it = by_path.find(resolved_path(p));
    if (it != by_path.end()) return &it->second;
    std::pair<dev_t, ino_t> id;
    if (key_of(p, id)) {
      auto jt = by_inode.find(id);
      if (jt != by_inode.end()) return &jt->second;
    }
    return nullptr;
  };
  auto name = [](const BatchJob& j) { return "job " + std::to_string(j.index) + " ('" + j.name + "')"; };
  for (const BatchJob& j : jobs)
    for (const std::string& in : job_inputs(j.settings)) remember(in, name(j) + " input " + in);
  for (const BatchJob& j : jobs) {
    for (const PathRole& o : job_outputs(j.settings)) {
      const std::string who = name(j) + " " + o.role + " " + o.path;
      auto refuse = [&](const std::string& other) {
        throw UsageError(manifest + ": " + who + " is also " + other +
                         " (the same file once symlinks are resolved); refused before running any job "
                         "(give --force to allow it)");
      };
      if (o.folder) {
        const std::string r = resolved_path(o.path);
        auto [it, fresh] = folders.emplace(r, who);
        if (!fresh) refuse(it->second);
        continue;
      }
      if (const std::string* other = find(o.path)) refuse(*other);
      remember(o.path, who);
    }
  }
  // a file written or read inside a frames folder under a frame name
  for (const auto& [p, who] : by_path) {
    const fs::path fp(p);
    if (fp.filename().string().rfind("frame_", 0) != 0 || fp.extension() != ".obj") continue;
    auto f = folders.find(fp.parent_path().string());
    if (f != folders.end())
      throw UsageError(manifest + ": " + f->second + " would write over " + who + "; refused before running any job "
                       "(give --force to allow it)");
  }
}

}  // namespace

std::vector<PathRole> job_outputs(const RetargetSettings& s) {
  std::vector<PathRole> out{{"output", s.output}};
  if (lower_ext(s.output) == ".gltf")
    out.push_back({"output buffer", (fs::path(s.output).parent_path() / (fs::path(s.output).stem().string() + ".bin")).string()});
  if (!s.fitted.empty()) out.push_back({"fitted", s.fitted});
  if (!s.frames_obj.empty()) out.push_back({"frames-obj", s.frames_obj, true});
  out.push_back({"completion record", s.output + ".dtx-job"});
  return out;
}

std::vector<BatchJob> read_manifest(const std::string& path, const ManifestOptions& options) {
  const std::string text = read_file(path);
  json doc;
  try {
    doc = detail::parse_json_unique(text, path);
  } catch (const json::exception& e) {
    throw InputError(path + ": not valid JSON: " + e.what());
  }
  if (!doc.is_object()) throw InputError(path + ": a manifest is a JSON object with \"jobs\"");
  for (auto it = doc.begin(); it != doc.end(); ++it)
    if (it.key() != "defaults" && it.key() != "jobs" && it.key() != "$schema")
      throw InputError(path + ": unknown top-level key '" + it.key() + "'");
  if (!doc.contains("jobs") || !doc["jobs"].is_array())
    throw InputError(path + ": missing \"jobs\" array");
  const fs::path base = fs::path(path).parent_path();
  RetargetSettings defaults;
  if (doc.contains("defaults")) {
    if (!doc["defaults"].is_object()) throw InputError(path + ": \"defaults\" must be an object");
    for (auto it = doc["defaults"].begin(); it != doc["defaults"].end(); ++it)
      apply(defaults, it.key(), it.value(), base, path + ": defaults");
  }
  std::vector<BatchJob> jobs;
  std::set<std::string> outputs;
  int index = 0;
  for (const json& j : doc["jobs"]) {
    const std::string where = path + ": job " + std::to_string(index);
    if (!j.is_object()) throw InputError(where + ": must be an object");
    BatchJob job;
    job.index = index;
    job.settings = defaults;
    job.name = "job-" + std::to_string(index);
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (it.key() == "name") {
        if (!it.value().is_string()) throw InputError(where + ": \"name\" must be a string");
        job.name = it.value().get<std::string>();
      } else if (it.key() == "options") {
        if (!it.value().is_object()) throw InputError(where + ": \"options\" must be an object");
        for (auto o = it.value().begin(); o != it.value().end(); ++o) apply(job.settings, o.key(), o.value(), base, where);
      } else {
        apply(job.settings, it.key(), it.value(), base, where);
      }
    }
    if (job.settings.source.empty() || job.settings.target.empty() || job.settings.output.empty())
      throw InputError(where + ": needs \"source\", \"target\" and \"output\"");
    if (!outputs.insert(fs::path(job.settings.output).lexically_normal().string()).second)
      throw InputError(where + ": output " + job.settings.output + " is written by an earlier job too");
    check_written_paths(job, where, options.output_root.empty() ? (base.empty() ? std::string(".") : base.string())
                                                                 : options.output_root, options);
    job.settings.force = options.force;
    jobs.push_back(std::move(job));
    ++index;
  }
  if (!options.force) check_collisions(jobs, path);
  return jobs;
}

}  // namespace dtx
