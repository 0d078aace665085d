#include "dtx/write.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <functional>
#include <optional>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string_view>

#include <nlohmann/json.hpp>

#include "dtx/atomic_file.h"
#include "dtx/error.h"
#include "dtx/version.h"
#include "gltf_document.h"
#include "gltf_build.h"
#include "check_finite.h"

namespace dtx {

namespace {

namespace fs = std::filesystem;
using Eigen::Index;


struct Built {
  tinygltf::Model model;
  WriteStats stats;
  const detail::ScratchFile* sink = nullptr;  // buffer 0's bytes, when not in model.buffers[0].data
  DeferredJson deferred;                      // what the JSON gets beyond the model
  std::size_t bin_size() const { return sink ? sink->size() : model.buffers[0].data.size(); }
};

// The last check before the file is written (check_finite.h), on the model,
// its buffer wherever it is, and the deferred accessors.
void check_finite(const Built& b, const std::string& path) {
  check_output_finite(b.model, path, b.sink, b.deferred.nonfinite ? &*b.deferred.nonfinite : nullptr);
}

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower((unsigned char)c));
  return s;
}

// The writer's pipeline, top to bottom (each step in write/gltf_build.h).
// sink: where the buffer's bytes go as they are made (null: the model's buffer).
Built build(const Asset& input, const SceneMesh& sm, const OutputContent& content, const WriteOptions& opt,
            Diagnostics& diag, bool warn, detail::ScratchFile* sink = nullptr) {
  GltfBuild b(input, sm, content, opt, diag, warn, sink);
  check_content(b);
  place_instances(b);
  compute_deltas(b);
  fit_delta_basis(b);
  weights_tracks(b);
  start_document(b);
  assign_nodes(b);
  quantization_scales(b);
  place_quantized_meshes(b);
  write_skins(b);
  write_meshes(b);
  embed_images(b);
  write_animations(b);
  write_targets(b);
  finish_document(b);
  if (b.frames_mode && opt.max_error > 0) b.stats.bytes_saved = basis_bytes_saved(b);
  return Built{std::move(b.out), b.stats, sink, std::move(b.deferred)};
}


std::string percent_encode(const std::string& s) {
  std::string out;
  const char* hex = "0123456789ABCDEF";
  for (unsigned char c : s) {
    if (std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == '~') out += char(c);
    else out += '%', out += hex[c >> 4], out += hex[c & 15];
  }
  return out;
}

// The placeholder of deferred list `name` in the JSON tree: a string no
// document holds (a control character, checked), replaced in the dumped text.
std::string placeholder(const std::string& name) { return std::string("\x01") + "dtx:" + name; }
constexpr std::string_view kPlaceholderText = "\"\\u0001dtx:";  // how nlohmann dumps its start

// text with each placeholder (as dumped) replaced by its list's elements (one
// JSON element a line in lists[name]): joined by commas, or in pretty mode
// each re-dumped with indentation and set on its own line at the
// placeholder's indentation.
std::string fill_placeholders(const std::string& text, const std::map<std::string, const std::string*>& lists,
                              bool pretty) {
  std::string out;
  out.reserve(text.size());
  std::size_t at = 0;
  for (std::size_t hit; (hit = text.find(kPlaceholderText, at)) != std::string::npos;) {
    const std::size_t name_at = hit + kPlaceholderText.size(), end = text.find('"', name_at);
    const auto list = end == std::string::npos ? lists.end() : lists.find(text.substr(name_at, end - name_at));
    if (list == lists.end()) throw std::logic_error("write_gltf: an unknown placeholder in the document");
    out.append(text, at, hit - at);
    // pretty mode: the placeholder's line up to it, its indentation
    std::string indent(1, '\n');
    if (pretty) {
      const std::size_t line = text.rfind('\n', hit), from = line == std::string::npos ? 0 : line + 1;
      indent.append(text, from, hit - from);
    }
    bool first = true;
    const std::string& elements = *list->second;
    for (std::size_t e = 0, next; e < elements.size(); e = next + 1) {
      next = elements.find('\n', e);
      if (next == std::string::npos) next = elements.size();
      if (next == e) continue;
      if (!first) {
        out += ',';
        if (pretty) out += indent;
      }
      first = false;
      if (!pretty) {
        out.append(elements, e, next - e);
        continue;
      }
      const std::string element = nlohmann::json::parse(elements.begin() + long(e), elements.begin() + long(next)).dump(2);
      for (char c : element) c == '\n' ? out += indent : out += c;
    }
    at = end + 1;
  }
  out.append(text, at, std::string::npos);
  return out;
}

// The document's JSON without its buffer's bytes: the buffer is written by
// the caller, from the model or the scratch file it was made in, so a long
// clip's morph targets are never copied in memory (tinygltf's GLB writer and
// a string of the file each held another copy: 3.3 GiB for 10 001 CesiumMan
// frames with one target per frame). The deferred lists (the targets' views,
// accessors, targets and names) are written in as text, never a JSON tree.
// bin_uri: the .bin beside a .gltf, or a data URI; empty for a GLB (buffer 0
// is its BIN chunk).
std::string document_json(tinygltf::Model& model, const DeferredJson& deferred, std::size_t bin_size,
                          const std::string& bin_uri, bool pretty) {
  tinygltf::TinyGLTF io;
  std::ostringstream ss;
  std::vector<unsigned char> data;
  data.swap(model.buffers[0].data);
  io.WriteGltfSceneToStream(&model, ss, false, false);
  data.swap(model.buffers[0].data);
  const std::string base = ss.str();
  if (base.find(kPlaceholderText) != std::string::npos)
    throw UnsupportedError("write_gltf: the document holds a string starting with U+0001 'dtx:', which the writer "
                           "reserves");
  nlohmann::json j = nlohmann::json::parse(base);
  std::map<std::string, const std::string*> lists;
  auto append = [&](nlohmann::json& array, const std::string& name, const std::string& elements) {
    if (elements.empty()) return;
    array.push_back(placeholder(name));
    lists[name] = &elements;
  };
  append(j["bufferViews"], "bufferViews", deferred.arrays.views);
  append(j["accessors"], "accessors", deferred.arrays.accessors);
  for (std::size_t i = 0; i < deferred.targets.size(); ++i) {
    const DeferredJson::List& t = deferred.targets[i];
    nlohmann::json& targets = j["meshes"][std::size_t(t.mesh)]["primitives"][std::size_t(t.primitive)]["targets"];
    targets = nlohmann::json::array();
    append(targets, "targets/" + std::to_string(i), t.elements);
  }
  for (int m : deferred.name_meshes) {
    nlohmann::json& names = j["meshes"][std::size_t(m)]["extras"]["targetNames"];
    names = nlohmann::json::array();
    append(names, "names", deferred.names);
  }
  j["buffers"][0] = {{"byteLength", bin_size}};
  if (!bin_uri.empty()) j["buffers"][0]["uri"] = bin_uri;
  if (bin_size == 0 && bin_uri.empty()) j.erase("buffers");  // a GLB without a BIN chunk
  return fill_placeholders(pretty ? j.dump(2) : j.dump(), lists, pretty);
}

void write_span(std::ostream& out, const void* bytes, std::size_t size) {
  out.write(static_cast<const char*>(bytes), std::streamsize(size));
}

// Buffer 0's bytes to out: from the model, or the scratch file they were made in.
void write_bin(std::ostream& out, const Built& b) {
  if (b.sink) b.sink->copy_to(out);
  else write_span(out, b.model.buffers[0].data.data(), b.model.buffers[0].data.size());
}

// GLB 2.0: a 12-byte header, the JSON chunk padded with spaces to 4 bytes,
// then the BIN chunk (buffer 0) padded with zeros.
std::size_t write_glb(std::ostream& out, const std::string& json, const Built& b) {
  auto pad = [](std::size_t n) { return (4 - n % 4) % 4; };
  const std::size_t bin = b.bin_size();
  const std::size_t json_len = json.size() + pad(json.size()), bin_len = bin + pad(bin);
  const std::size_t total = 12 + 8 + json_len + (bin == 0 ? 0 : 8 + bin_len);
  if (total > 0xFFFFFFFFull)
    throw UnsupportedError("write_gltf: " + std::to_string(total) +
                           " bytes exceed what a GLB holds (4 GiB): write .gltf instead");
  auto u32 = [&](std::size_t v) {
    const std::uint32_t x = static_cast<std::uint32_t>(v);
    unsigned char le[4] = {static_cast<unsigned char>(x), static_cast<unsigned char>(x >> 8),
                           static_cast<unsigned char>(x >> 16), static_cast<unsigned char>(x >> 24)};
    write_span(out, le, 4);
  };
  write_span(out, "glTF", 4);
  u32(2);
  u32(total);
  u32(json_len);
  write_span(out, "JSON", 4);
  write_span(out, json.data(), json.size());
  write_span(out, "   ", pad(json.size()));
  if (bin != 0) {
    u32(bin_len);
    write_span(out, "BIN\0", 4);
    write_bin(out, b);
    write_span(out, "\0\0\0", pad(bin));
  }
  return total;
}

// Writes what fill puts in the stream to path, checking every write.
template <class Fill>
void write_file(const std::string& path, Fill&& fill) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  fill(f);
  f.close();
  if (!f) throw WriteError(path + ": cannot write the file (disk full or no permission?)");
}

}  // namespace

std::string gltf_bytes(const Asset& target, const SceneMesh& target_mesh, const OutputContent& content,
                       const WriteOptions& options, bool binary, Diagnostics& diag, WriteStats* stats) {
  Built b = build(target, target_mesh, content, options, diag, true);
  check_finite(b, target.path.empty() ? std::string("gltf_bytes") : target.path);
  std::string bytes;
  if (binary) {
    std::ostringstream ss;
    write_glb(ss, document_json(b.model, b.deferred, b.bin_size(), "", false), b);
    bytes = ss.str();
  } else {
    // one self-contained document: the buffer as a data URI
    const auto& data = b.model.buffers[0].data;
    bytes = document_json(b.model, b.deferred, b.bin_size(),
                          "data:application/octet-stream;base64," + gltf_base64(data.data(), data.size()), true);
  }
  b.stats.bytes = bytes.size();
  if (stats) *stats = b.stats;
  return bytes;
}

WriteStats write_gltf(const std::string& path, const Asset& target, const SceneMesh& target_mesh,
                      const OutputContent& content, const WriteOptions& options, Diagnostics& diag) {
  const std::string ext = lower(fs::path(path).extension().string());
  if (ext != ".glb" && ext != ".gltf")
    throw UsageError(path + ": the output must end in .glb or .gltf");
  const bool binary = ext == ".glb";
  // The buffer is made in an unnamed scratch file beside the output (on its
  // file system; the system's temporary folder for a device such as
  // /dev/stdout), then copied into the file: a long clip's one target per
  // frame is never held in memory. The copy needs as much disk again, briefly.
  const fs::path p(path);
  const std::string bin_name = p.stem().string() + ".bin";
  std::optional<AtomicFile> bin;
  if (!binary) bin.emplace((p.parent_path() / bin_name).string());
  AtomicFile file(path);
  std::error_code ec;
  std::string folder = file.direct() ? fs::temp_directory_path(ec).string()
                                     : fs::path(file.temp_path()).parent_path().string();
  if (folder.empty()) folder = ".";
  detail::ScratchFile sink(folder, "the temporary file of " + path + "'s binary buffer");
  Built b = build(target, target_mesh, content, options, diag, true, &sink);
  check_finite(b, path);
  if (binary) {
    const std::string json = document_json(b.model, b.deferred, b.bin_size(), "", false);
    write_file(file.temp_path(), [&](std::ostream& out) { b.stats.bytes = write_glb(out, json, b); });
    file.commit();
  } else {
    const std::string json = document_json(b.model, b.deferred, b.bin_size(), percent_encode(bin_name), true);
    write_file(bin->temp_path(), [&](std::ostream& out) { write_bin(out, b); });
    write_file(file.temp_path(), [&](std::ostream& out) { out << json; });
    commit_together({&*bin, &file});  // a failed .gltf puts the previous .bin back
    b.stats.bytes = json.size() + b.bin_size();
  }
  return b.stats;
}

}  // namespace dtx
