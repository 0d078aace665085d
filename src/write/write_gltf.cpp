#include "dtx/write.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <optional>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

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
};

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower((unsigned char)c));
  return s;
}

// The writer's pipeline, top to bottom (each step in write/gltf_build.h).
Built build(const Asset& input, const SceneMesh& sm, const OutputContent& content, const WriteOptions& opt,
            Diagnostics& diag, bool warn) {
  GltfBuild b(input, sm, content, opt, diag, warn);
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
  finish_document(b);
  if (b.frames_mode && opt.max_error > 0) b.stats.bytes_saved = basis_bytes_saved(b);
  return Built{std::move(b.out), b.stats};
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

// JSON of the model with buffer 0 named by uri (or embedded when uri is
// empty and embed is set); GLB when binary.
std::string serialize(tinygltf::Model& model, bool binary, const std::string& bin_uri) {
  tinygltf::TinyGLTF io;
  std::ostringstream ss;
  if (binary) {
    if (model.buffers[0].data.size() > 0xFFFFFFFFull - (64u << 20))
      throw UnsupportedError("write_gltf: " + std::to_string(model.buffers[0].data.size()) +
                             " bytes of binary data exceed what a GLB holds (4 GiB): write .gltf instead");
    model.buffers[0].uri.clear();
    if (!io.WriteGltfSceneToStream(&model, ss, false, true))
      throw WriteError("write_gltf: serializing the GLB failed");
    return ss.str();
  }
  if (bin_uri.empty()) {
    io.WriteGltfSceneToStream(&model, ss, true, false);
    return ss.str();
  }
  std::vector<unsigned char> data;
  data.swap(model.buffers[0].data);
  io.WriteGltfSceneToStream(&model, ss, true, false);
  data.swap(model.buffers[0].data);
  nlohmann::json j = nlohmann::json::parse(ss.str());
  j["buffers"][0] = {{"byteLength", model.buffers[0].data.size()}, {"uri", bin_uri}};
  return j.dump(2);
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), std::streamsize(bytes.size()));
  f.close();
  if (!f) throw WriteError(path + ": cannot write " + std::to_string(bytes.size()) + " bytes");
}


}  // namespace

std::string gltf_bytes(const Asset& target, const SceneMesh& target_mesh, const OutputContent& content,
                       const WriteOptions& options, bool binary, Diagnostics& diag, WriteStats* stats) {
  Built b = build(target, target_mesh, content, options, diag, true);
  check_output_finite(b.model, target.path.empty() ? std::string("gltf_bytes") : target.path);
  std::string bytes = serialize(b.model, binary, "");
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
  Built b = build(target, target_mesh, content, options, diag, true);
  check_output_finite(b.model, path);
  if (binary) {
    const std::string bytes = serialize(b.model, true, "");
    AtomicFile file(path);
    write_bytes(file.temp_path(), bytes);
    file.commit();
    b.stats.bytes = bytes.size();
  } else {
    const fs::path p(path);
    const std::string bin_name = p.stem().string() + ".bin";
    const std::string bin_path = (p.parent_path() / bin_name).string();
    const std::string json = serialize(b.model, false, percent_encode(bin_name));
    const auto& data = b.model.buffers[0].data;
    AtomicFile bin(bin_path), gltf(path);
    write_bytes(bin.temp_path(), std::string(reinterpret_cast<const char*>(data.data()), data.size()));
    write_bytes(gltf.temp_path(), json);
    commit_together({&bin, &gltf});  // a failed .gltf puts the previous .bin back
    b.stats.bytes = json.size() + data.size();
  }
  return b.stats;
}

}  // namespace dtx
