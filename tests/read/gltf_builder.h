#pragma once
// Test helper: builds small glTF files in code (one data-URI buffer).

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace dtx_test {

inline std::string base64(const std::vector<std::uint8_t>& in) {
  static const char* tbl = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  std::size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const std::uint32_t v = (in[i] << 16) | (in[i + 1] << 8) | in[i + 2];
    for (int k = 3; k >= 0; --k) out += tbl[(v >> (6 * k)) & 63];
  }
  if (i + 1 == in.size()) {
    const std::uint32_t v = in[i] << 16;
    out += tbl[(v >> 18) & 63];
    out += tbl[(v >> 12) & 63];
    out += "==";
  } else if (i + 2 == in.size()) {
    const std::uint32_t v = (in[i] << 16) | (in[i + 1] << 8);
    out += tbl[(v >> 18) & 63];
    out += tbl[(v >> 12) & 63];
    out += tbl[(v >> 6) & 63];
    out += '=';
  }
  return out;
}

inline std::string temp_dir() {
  std::filesystem::path dir = std::filesystem::path(DTX_BINARY_DIR) / "test_read_tmp";
  std::filesystem::create_directories(dir);
  return dir.string();
}

inline std::string write_text(const std::string& name, const std::string& text) {
  const std::string p = temp_dir() + "/" + name;
  std::ofstream(p, std::ios::binary) << text;
  return p;
}

inline std::string write_bytes(const std::string& name, const std::vector<unsigned char>& bytes) {
  const std::string p = temp_dir() + "/" + name;
  std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
  return p;
}

inline std::vector<unsigned char> read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

struct GltfBuilder {
  nlohmann::json j = {{"asset", {{"version", "2.0"}}}};
  std::vector<std::uint8_t> bin;

  template <class T>
  int view(const std::vector<T>& values, int stride = 0) {
    while (bin.size() % 4) bin.push_back(0);
    nlohmann::json v = {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", values.size() * sizeof(T)}};
    if (stride) v["byteStride"] = stride;
    const auto* p = reinterpret_cast<const std::uint8_t*>(values.data());
    bin.insert(bin.end(), p, p + values.size() * sizeof(T));
    j["bufferViews"].push_back(v);
    return int(j["bufferViews"].size() - 1);
  }
  int accessor(int view, int component_type, std::size_t count, const std::string& type, bool normalized = false,
               std::size_t offset = 0) {
    nlohmann::json a = {{"componentType", component_type}, {"count", count}, {"type", type}};
    if (view >= 0) a["bufferView"] = view;
    if (offset) a["byteOffset"] = offset;
    if (normalized) a["normalized"] = true;
    j["accessors"].push_back(a);
    return int(j["accessors"].size() - 1);
  }
  template <class T>
  int data(const std::vector<T>& values, int component_type, std::size_t count, const std::string& type,
           bool normalized = false) {
    return accessor(view(values), component_type, count, type, normalized);
  }
  //! Adds a mesh with the given primitives and a node using it (in the default scene).
  int mesh(const std::vector<nlohmann::json>& primitives) {
    j["meshes"].push_back({{"primitives", primitives}});
    const int m = int(j["meshes"].size() - 1);
    j["nodes"].push_back({{"mesh", m}});
    if (!j.contains("scenes")) j["scenes"] = nlohmann::json::array({{{"nodes", nlohmann::json::array()}}});
    j["scenes"][0]["nodes"].push_back(j["nodes"].size() - 1);
    return m;
  }
  nlohmann::json finished() const {
    nlohmann::json out = j;
    out["buffers"] = nlohmann::json::array(
        {{{"byteLength", bin.size()}, {"uri", "data:application/octet-stream;base64," + base64(bin)}}});
    return out;
  }
  std::string write(const std::string& name) const { return write_text(name, finished().dump()); }
};

}  // namespace dtx_test
