#include <glob.h>

#include <filesystem>
#include <set>

#include <nlohmann/json.hpp>

#include "dtx/atomic_file.h"
#include "dtx/batch.h"
#include "dtx/error.h"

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
  if (v.is_string()) return {v.get<std::string>()};
  if (v.is_number_integer()) return {std::to_string(v.get<long long>())};
  if (!v.is_array()) throw InputError(where + ": expected a string or an array of strings");
  std::vector<std::string> out;
  for (const json& e : v) {
    if (e.is_string())
      out.push_back(e.get<std::string>());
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

// Applies one option, named as the `dtx retarget` flag without dashes.
void apply(RetargetSettings& s, const std::string& key, const json& v, const fs::path& base,
           const std::string& where) {
  const std::string at = where + ": option '" + key + "'";
  auto str = [&]() {
    if (!v.is_string()) throw InputError(at + ": expected a string");
    return v.get<std::string>();
  };
  auto num = [&]() {
    if (!v.is_number() || v.get<double>() < 0) throw InputError(at + ": expected a non-negative number");
    return v.get<double>();
  };
  auto flag = [&]() {
    if (!v.is_boolean()) throw InputError(at + ": expected true or false");
    return v.get<bool>();
  };
  if (key == "source") s.source = resolve(base, str());
  else if (key == "target") s.target = resolve(base, str());
  else if (key == "output") s.output = resolve(base, str());
  else if (key == "markers") s.markers = resolve(base, str());
  else if (key == "correspondence") s.correspondence = resolve(base, str());
  else if (key == "cache-dir") s.cache_dir = resolve(base, str());
  else if (key == "pin") s.pins = resolve(base, str());
  else if (key == "frames-obj") s.frames_obj = resolve(base, str());
  else if (key == "fitted") s.fitted = resolve(base, str());
  else if (key == "source-frames") {
    s.source_frames.clear();
    for (const auto& f : string_list(v, at))
      for (auto& m : expand(resolve(base, f), at)) s.source_frames.push_back(std::move(m));
  } else if (key == "animation") s.animations = string_list(v, at);
  else if (key == "source-node") s.source_nodes = string_list(v, at);
  else if (key == "target-node") s.target_nodes = string_list(v, at);
  else if (key == "fps") s.fps = num();
  else if (key == "mode") s.mode = str();
  else if (key == "interpolation") s.interpolation = str();
  else if (key == "quantize") s.quantize = flag();
  else if (key == "max-error") s.max_error = num();
  else if (key == "keep-target-rig") s.keep_target_rig = flag();
  else if (key == "threshold") s.threshold = num();
  else
    throw InputError(at + ": unknown option (options are named as the `dtx retarget` flags, e.g. \"max-error\")");
}

}  // namespace

std::vector<BatchJob> read_manifest(const std::string& path) {
  const std::string text = read_file(path);
  json doc;
  try {
    doc = json::parse(text);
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
    jobs.push_back(std::move(job));
    ++index;
  }
  return jobs;
}

}  // namespace dtx
