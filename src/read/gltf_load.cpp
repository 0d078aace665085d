#include "gltf_load.h"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>

#include <nlohmann/json.hpp>

#include "json_unique.h"
#include "dtx/error.h"

namespace dtx {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr std::uint32_t kGlbMagic = 0x46546C67;  // "glTF"
constexpr std::uint32_t kChunkJson = 0x4E4F534A;
constexpr std::uint32_t kChunkBin = 0x004E4942;

std::vector<unsigned char> read_file(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path + ": file not found");
  if (!fs::is_regular_file(path, ec)) throw InputError(path + ": not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open file");
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(path + ": read error");
  return bytes;
}

std::uint32_t u32(const unsigned char* p) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  return v;
}

struct GlbParts {
  std::string json;
  const unsigned char* bin = nullptr;
  std::size_t bin_size = 0;
  bool has_bin = false;
};

GlbParts split_glb(const std::string& path, const std::vector<unsigned char>& b, Diagnostics& diag) {
  if (b.size() < 12) throw InputError(path + ": truncated GLB: " + std::to_string(b.size()) + " bytes, header needs 12");
  if (u32(b.data()) != kGlbMagic) throw InputError(path + ": not a GLB file (bad magic)");
  const std::uint32_t version = u32(b.data() + 4);
  if (version != 2) throw UnsupportedError(path + ": GLB version " + std::to_string(version) + " (only 2 is supported)");
  const std::uint32_t length = u32(b.data() + 8);
  if (length > b.size())
    throw InputError(path + ": truncated GLB: header says " + std::to_string(length) + " bytes, file has " +
                     std::to_string(b.size()));
  if (length < b.size())
    diag.warn(path + ": " + std::to_string(b.size() - length) + " bytes after the GLB end ignored");
  GlbParts parts;
  std::size_t pos = 12;
  for (int chunk = 0; pos < length; ++chunk) {
    if (length - pos < 8)
      throw InputError(path + ": truncated GLB: chunk " + std::to_string(chunk) + " header needs 8 bytes, " +
                       std::to_string(length - pos) + " remain");
    const std::uint32_t clen = u32(b.data() + pos), ctype = u32(b.data() + pos + 4);
    pos += 8;
    if (clen > length - pos)
      throw InputError(path + ": truncated GLB: chunk " + std::to_string(chunk) + " needs " + std::to_string(clen) +
                       " bytes, " + std::to_string(length - pos) + " remain");
    if (chunk == 0) {
      if (ctype != kChunkJson) throw InputError(path + ": GLB: first chunk is not JSON");
      parts.json.assign(reinterpret_cast<const char*>(b.data() + pos), clen);
    } else if (ctype == kChunkBin && !parts.has_bin) {
      parts.bin = b.data() + pos;
      parts.bin_size = clen;
      parts.has_bin = true;
    }
    pos += clen;
  }
  if (parts.json.empty()) throw InputError(path + ": GLB has no JSON chunk");
  return parts;
}

std::vector<unsigned char> build_glb(const std::string& json_text, const GlbParts& parts) {
  std::string js = json_text;
  while (js.size() % 4) js.push_back(' ');
  const std::size_t bin_padded = (parts.bin_size + 3) / 4 * 4;
  const std::size_t total = 12 + 8 + js.size() + (parts.has_bin ? 8 + bin_padded : 0);
  std::vector<unsigned char> out(total, 0);
  auto put = [&](std::size_t at, std::uint32_t v) { std::memcpy(out.data() + at, &v, 4); };
  put(0, kGlbMagic);
  put(4, 2);
  put(8, std::uint32_t(total));
  put(12, std::uint32_t(js.size()));
  put(16, kChunkJson);
  std::memcpy(out.data() + 20, js.data(), js.size());
  if (parts.has_bin) {
    const std::size_t at = 20 + js.size();
    put(at, std::uint32_t(bin_padded));
    put(at + 4, kChunkBin);
    if (parts.bin_size) std::memcpy(out.data() + at + 8, parts.bin, parts.bin_size);
  }
  return out;
}

std::string percent_decode(const std::string& s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    auto hex = [](char c) -> int {
      if (c >= '0' && c <= '9') return c - '0';
      if (c >= 'a' && c <= 'f') return c - 'a' + 10;
      if (c >= 'A' && c <= 'F') return c - 'A' + 10;
      return -1;
    };
    if (s[i] == '%' && i + 2 < s.size() && hex(s[i + 1]) >= 0 && hex(s[i + 2]) >= 0) {
      out += char(hex(s[i + 1]) * 16 + hex(s[i + 2]));
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}

bool is_data_uri(const std::string& uri) { return uri.rfind("data:", 0) == 0; }

// Relative path inside the input's folder, or refused: glTF files from
// elsewhere must not make dtx read (and later copy) arbitrary files.
std::string checked_relative_uri(const std::string& path, const std::string& what, const std::string& uri) {
  const std::string decoded = percent_decode(uri);
  if (decoded.empty()) throw InputError(path + ": " + what + ": empty uri");
  if (decoded.find("://") != std::string::npos || decoded.rfind("file:", 0) == 0)
    throw InputError(path + ": " + what + ": uri '" + uri + "' is not a relative file path (refused)");
  if (decoded[0] == '/' || decoded[0] == '\\' || (decoded.size() > 1 && decoded[1] == ':'))
    throw InputError(path + ": " + what + ": uri '" + uri + "' is an absolute path (refused)");
  if (decoded.find('\0') != std::string::npos)
    throw InputError(path + ": " + what + ": uri contains a NUL character");
  std::size_t start = 0;
  while (start <= decoded.size()) {
    std::size_t end = decoded.find_first_of("/\\", start);
    if (end == std::string::npos) end = decoded.size();
    if (decoded.compare(start, end - start, "..") == 0)
      throw InputError(path + ": " + what + ": uri '" + uri + "' points outside the folder of the file (refused)");
    start = end + 1;
  }
  return decoded;
}

// Payload size of a base64 data URI, after checking every character.
std::size_t check_base64_uri(const std::string& path, const std::string& what, const std::string& uri) {
  const std::size_t comma = uri.find(',');
  if (comma == std::string::npos) throw InputError(path + ": " + what + ": data URI has no ',' separator");
  const std::string header = uri.substr(0, comma);
  if (header.size() < 7 || header.compare(header.size() - 7, 7, ";base64") != 0)
    throw UnsupportedError(path + ": " + what + ": data URI is not base64-encoded");
  std::size_t n = 0, pad = 0;
  for (std::size_t i = comma + 1; i < uri.size(); ++i) {
    const char c = uri[i];
    const bool alpha = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '+' ||
                       c == '/';
    if (c == '=') {
      ++pad;
      continue;
    }
    if (!alpha || pad > 0)
      throw InputError(path + ": " + what + ": bad base64 in data URI (character '" + std::string(1, c) +
                       "' at offset " + std::to_string(i - comma - 1) + ")");
    ++n;
  }
  if (pad > 2 || (n + pad) % 4 == 1 || (pad > 0 && (n + pad) % 4 != 0))
    throw InputError(path + ": " + what + ": bad base64 in data URI (length " + std::to_string(n + pad) + ")");
  return n * 3 / 4;
}

// nlohmann (ours and tinygltf's copy) recurses per nesting level when
// dumping and destroying; a hostile "[[[[..." must not overflow the stack.
void check_json_depth(const std::string& path, const std::string& text) {
  constexpr int kMaxDepth = 256;
  int depth = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (c == '\\') ++i;
      else if (c == '"') in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > kMaxDepth)
        throw InputError(path + ": JSON nested deeper than " + std::to_string(kMaxDepth) + " levels");
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
}

std::uint64_t get_uint(const std::string& path, const json& o, const char* key, const std::string& what,
                       bool required, std::uint64_t fallback = 0) {
  auto it = o.find(key);
  if (it == o.end()) {
    if (required) throw InputError(path + ": " + what + ": missing '" + key + "'");
    return fallback;
  }
  if (it->is_number_unsigned()) return it->get<std::uint64_t>();
  if (it->is_number_integer() && it->get<std::int64_t>() >= 0) return std::uint64_t(it->get<std::int64_t>());
  if (it->is_number_float()) {
    const double d = it->get<double>();
    if (d >= 0 && d == double(std::uint64_t(d))) return std::uint64_t(d);
  }
  throw InputError(path + ": " + what + ": '" + key + "' must be a non-negative integer");
}

const json& array_or_empty(const json& root, const char* key, const std::string& path) {
  static const json empty = json::array();
  auto it = root.find(key);
  if (it == root.end()) return empty;
  if (!it->is_array()) throw InputError(path + ": '" + key + "' is not an array");
  for (const json& e : *it)
    if (!e.is_object()) throw InputError(path + ": '" + key + "' contains a non-object entry");
  return *it;
}

// tinygltf reads external buffers through these; they refuse anything
// outside the input's folder (tinygltf alone also searches the current
// directory).
struct ConfinedFs {
  fs::path root;
  bool inside(const std::string& p) const {
    std::error_code ec;
    const fs::path c = fs::weakly_canonical(fs::path(p), ec);
    if (ec) return false;
    auto r = root.begin(), q = c.begin();
    for (; r != root.end(); ++r, ++q)
      if (q == c.end() || *r != *q) return false;
    return true;
  }
};

bool confined_exists(const std::string& p, void* user) {
  const auto* cfs = static_cast<const ConfinedFs*>(user);
  std::error_code ec;
  return cfs->inside(p) && fs::is_regular_file(p, ec);
}
std::string confined_expand(const std::string& p, void*) { return p; }
bool confined_read(std::vector<unsigned char>* out, std::string* err, const std::string& p, void* user) {
  if (!confined_exists(p, user)) {
    if (err) *err += "refused or missing: " + p;
    return false;
  }
  std::ifstream in(p, std::ios::binary);
  if (!in) return false;
  out->assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return !in.bad();
}
bool refuse_write(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
  if (err) *err += "the reader does not write files";
  return false;
}

// Images are carried through undecoded: their bytes stay in the buffer view
// (GLB) or the uri (external file or data URI, restored after loading).
bool keep_image_undecoded(tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int,
                          void*) {
  return true;
}

}  // namespace

bool gltf_extension_supported(const std::string& name) {
  static const std::set<std::string> supported = {
      "KHR_draco_mesh_compression", "KHR_mesh_quantization", "KHR_texture_transform", "KHR_texture_basisu",
      "EXT_texture_webp",           "KHR_materials_unlit",   "KHR_lights_punctual"};
  return supported.count(name) > 0 || name.rfind("KHR_materials_", 0) == 0;
}

LoadedGltf load_gltf(const std::string& path, Diagnostics& diag, const ReadOptions& options) {
  const std::vector<unsigned char> bytes = read_file(path);
  const bool glb = bytes.size() >= 4 && u32(bytes.data()) == kGlbMagic;
  GlbParts parts;
  if (glb) {
    parts = split_glb(path, bytes, diag);
  } else {
    parts.json.assign(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    if (parts.json.empty()) throw InputError(path + ": empty file");
  }

  check_json_depth(path, parts.json);
  json root;
  try {
    root = detail::parse_json_unique(parts.json, path);
  } catch (const json::exception& e) {
    throw InputError(path + ": invalid JSON: " + e.what());
  }
  if (!root.is_object()) throw InputError(path + ": JSON root is not an object");
  {
    auto a = root.find("asset");
    if (a == root.end() || !a->is_object() || !a->contains("version") || !(*a)["version"].is_string())
      throw InputError(path + ": not a glTF file (no asset.version)");
    const std::string version = (*a)["version"];
    if (version.rfind("2.", 0) != 0) throw UnsupportedError(path + ": glTF version " + version + " (dtx reads 2.x)");
  }
  for (const char* key : {"extensionsRequired", "extensionsUsed"}) {
    auto it = root.find(key);
    if (it != root.end() && !it->is_array()) throw InputError(path + ": '" + std::string(key) + "' is not an array");
  }
  if (root.contains("extensionsRequired"))
    for (const json& e : root["extensionsRequired"]) {
      if (!e.is_string()) throw InputError(path + ": extensionsRequired holds a non-string");
      if (!gltf_extension_supported(e.get<std::string>()))
        throw UnsupportedError(path + ": required extension " + e.get<std::string>() + " is not supported");
    }

  const fs::path base = fs::absolute(fs::path(path)).parent_path();
  std::error_code ec;
  ConfinedFs cfs{fs::weakly_canonical(base, ec)};

  // Buffers: sources and sizes.
  const json& buffers = array_or_empty(root, "buffers", path);
  std::vector<std::uint64_t> buffer_length;
  for (std::size_t i = 0; i < buffers.size(); ++i) {
    const json& b = buffers[i];
    const std::string what = "buffer " + std::to_string(i);
    const std::uint64_t len = get_uint(path, b, "byteLength", what, true);
    if (len > (std::uint64_t(1) << 40)) throw InputError(path + ": " + what + ": byteLength " + std::to_string(len) + " is implausible");
    buffer_length.push_back(len);
    if (b.contains("uri")) {
      if (!b["uri"].is_string()) throw InputError(path + ": " + what + ": uri is not a string");
      const std::string uri = b["uri"];
      if (is_data_uri(uri)) {
        const std::size_t n = check_base64_uri(path, what, uri);
        if (n != len)
          throw InputError(path + ": " + what + ": data URI holds " + std::to_string(n) + " bytes, byteLength says " +
                           std::to_string(len));
      } else {
        const std::string rel = checked_relative_uri(path, what, uri);
        const fs::path file = base / rel;
        if (!fs::is_regular_file(file, ec)) throw InputError(path + ": " + what + ": file '" + uri + "' not found");
        if (!cfs.inside(file.string()))
          throw InputError(path + ": " + what + ": uri '" + uri + "' resolves outside the folder of the file (refused)");
        const std::uintmax_t size = fs::file_size(file, ec);
        if (size != len)
          throw InputError(path + ": " + what + ": '" + uri + "' has " + std::to_string(size) +
                           " bytes, byteLength says " + std::to_string(len));
      }
    } else if (!glb || i != 0) {
      throw InputError(path + ": " + what + ": no uri (only the first buffer of a GLB may omit it)");
    } else if (!parts.has_bin) {
      throw InputError(path + ": " + what + ": GLB has no BIN chunk");
    } else if (len > parts.bin_size) {
      throw InputError(path + ": " + what + ": byteLength " + std::to_string(len) + " exceeds the GLB BIN chunk (" +
                       std::to_string(parts.bin_size) + " bytes)");
    }
  }

  // Buffer views against the declared buffer sizes (tinygltf has checked
  // that the data is exactly that long by the time anything reads it).
  const json& views = array_or_empty(root, "bufferViews", path);
  for (std::size_t i = 0; i < views.size(); ++i) {
    const json& v = views[i];
    const std::string what = "buffer view " + std::to_string(i);
    const std::uint64_t b = get_uint(path, v, "buffer", what, true);
    if (b >= buffers.size())
      throw InputError(path + ": " + what + ": buffer " + std::to_string(b) + " does not exist (" +
                       std::to_string(buffers.size()) + " buffers)");
    const std::uint64_t off = get_uint(path, v, "byteOffset", what, false);
    const std::uint64_t len = get_uint(path, v, "byteLength", what, true);
    if (off > buffer_length[b] || len > buffer_length[b] - off)
      throw InputError(path + ": " + what + " (offset " + std::to_string(off) + ", " + std::to_string(len) +
                       " bytes) exceeds buffer " + std::to_string(b) + " (" + std::to_string(buffer_length[b]) +
                       " bytes)");
  }

  // Images: kept as they are, but their sources checked.
  const json& images = array_or_empty(root, "images", path);
  std::vector<std::string> image_data_uris(images.size());
  for (std::size_t i = 0; i < images.size(); ++i) {
    const json& im = images[i];
    const std::string what = "image " + std::to_string(i);
    if (im.contains("bufferView")) {
      const std::uint64_t v = get_uint(path, im, "bufferView", what, true);
      if (v >= views.size()) throw InputError(path + ": " + what + ": buffer view " + std::to_string(v) + " does not exist");
    } else if (im.contains("uri") && im["uri"].is_string()) {
      const std::string uri = im["uri"];
      if (is_data_uri(uri)) {
        check_base64_uri(path, what, uri);
        image_data_uris[i] = uri;
      } else {
        const std::string rel = checked_relative_uri(path, what, uri);
        if (!fs::is_regular_file(base / rel, ec))
          diag.warn(path + ": " + what + ": file '" + uri + "' not found");
        else if (!cfs.inside((base / rel).string()))
          throw InputError(path + ": " + what + ": uri '" + uri + "' resolves outside the folder of the file (refused)");
      }
    }
  }

  // Primitives: Draco parameters, and index accessors without a buffer view
  // (the Draco case; tinygltf 2.7 rejects them) detached until tinygltf is done.
  const json& accessors = array_or_empty(root, "accessors", path);
  LoadedGltf out;
  std::vector<std::tuple<int, int, int>> detached;  // mesh, primitive, accessor
  if (root.contains("meshes")) {
    json& meshes = root["meshes"];
    if (!meshes.is_array()) throw InputError(path + ": 'meshes' is not an array");
    for (std::size_t m = 0; m < meshes.size(); ++m) {
      if (!meshes[m].is_object() || !meshes[m].contains("primitives") || !meshes[m]["primitives"].is_array())
        throw InputError(path + ": mesh " + std::to_string(m) + " has no primitives array");
      json& prims = meshes[m]["primitives"];
      for (std::size_t p = 0; p < prims.size(); ++p) {
        json& prim = prims[p];
        const std::string what = "mesh " + std::to_string(m) + " primitive " + std::to_string(p);
        if (!prim.is_object() || !prim.contains("attributes") || !prim["attributes"].is_object())
          throw InputError(path + ": " + what + ": no attributes");
        if (prim.contains("indices")) {
          const std::uint64_t a = get_uint(path, prim, "indices", what, true);
          if (a >= accessors.size())
            throw InputError(path + ": " + what + ": indices accessor " + std::to_string(a) + " does not exist (" +
                             std::to_string(accessors.size()) + " accessors)");
          if (!accessors[a].contains("bufferView")) {
            detached.emplace_back(int(m), int(p), int(a));
            prim.erase("indices");
          }
        }
        auto ext = prim.find("extensions");
        if (ext != prim.end() && ext->is_object() && ext->contains("KHR_draco_mesh_compression")) {
          const json& d = (*ext)["KHR_draco_mesh_compression"];
          const std::string dwhat = what + ": KHR_draco_mesh_compression";
          if (!d.is_object() || !d.contains("attributes") || !d["attributes"].is_object())
            throw InputError(path + ": " + dwhat + ": no attributes object");
          DracoPrimitive dp;
          dp.mesh = int(m);
          dp.primitive = int(p);
          const std::uint64_t v = get_uint(path, d, "bufferView", dwhat, true);
          if (v >= views.size()) throw InputError(path + ": " + dwhat + ": buffer view " + std::to_string(v) + " does not exist");
          dp.buffer_view = int(v);
          for (auto it = d["attributes"].begin(); it != d["attributes"].end(); ++it)
            dp.attributes[it.key()] = int(get_uint(path, d["attributes"], it.key().c_str(), dwhat, true));
          out.draco.push_back(std::move(dp));
        }
      }
    }
  }

  // tinygltf parses the (possibly edited) document.
  auto doc = std::make_shared<GltfDocument>();
  doc->base_dir = base.string();
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(&keep_image_undecoded, nullptr);
  tinygltf::FsCallbacks callbacks{&confined_exists, &confined_expand, &confined_read, &refuse_write, &cfs};
  loader.SetFsCallbacks(callbacks);
  std::string err, warn;
  bool ok;
  const std::string text = root.dump();
  if (glb) {
    const std::vector<unsigned char> rebuilt = build_glb(text, parts);
    if (rebuilt.size() > 0xFFFFFFFFu) throw InputError(path + ": GLB too large");
    ok = loader.LoadBinaryFromMemory(&doc->model, &err, &warn, rebuilt.data(), unsigned(rebuilt.size()),
                                     doc->base_dir);
  } else {
    if (text.size() > 0xFFFFFFFFu) throw InputError(path + ": JSON too large");
    ok = loader.LoadASCIIFromString(&doc->model, &err, &warn, text.data(), unsigned(text.size()), doc->base_dir);
  }
  auto trim = [](std::string s) {
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
    for (char& c : s)
      if (c == '\n') c = ';';
    return s;
  };
  if (!ok) throw InputError(path + ": " + (err.empty() ? std::string("glTF parse failed") : trim(err)));
  if (!warn.empty()) diag.warn(path + ": " + trim(warn));

  tinygltf::Model& model = doc->model;
  for (auto [m, p, a] : detached) model.meshes[std::size_t(m)].primitives[std::size_t(p)].indices = a;
  for (std::size_t i = 0; i < image_data_uris.size() && i < model.images.size(); ++i)
    if (!image_data_uris[i].empty()) model.images[i].uri = image_data_uris[i];
  out.document = std::move(doc);
  return out;
}

}  // namespace dtx
