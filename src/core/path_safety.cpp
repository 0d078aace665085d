#include "dtx/path_safety.h"

#include <sys/stat.h>
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "dtx/error.h"

namespace dtx {

namespace fs = std::filesystem;

void check_path_characters(const std::string& path, const std::string& what) {
  for (std::size_t i = 0; i < path.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(path[i]);
    if (c < 0x20 || c == 0x7f) {
      char code[8];
      std::snprintf(code, sizeof code, "0x%02x", c);
      std::string shown;
      for (char ch : path.substr(0, 80)) shown += (static_cast<unsigned char>(ch) < 0x20 || ch == 0x7f) ? '?' : ch;
      throw InputError(what + ": path '" + shown + "' holds control character " + code + " at position " +
                       std::to_string(i) + "; paths must not contain NUL or control characters");
    }
  }
}

std::string resolved_path(const std::string& path) {
  std::error_code ec;
  fs::path a = fs::absolute(path, ec);
  if (ec) return fs::path(path).lexically_normal().string();
  fs::path r = fs::weakly_canonical(a, ec);
  std::string out = (ec ? a : r).lexically_normal().string();
  while (out.size() > 1 && out.back() == '/') out.pop_back();  // "frames/" and "frames" are one folder
  return out;
}

bool same_file(const std::string& a, const std::string& b) {
  if (a.empty() || b.empty()) return false;
  if (resolved_path(a) == resolved_path(b)) return true;
  struct stat sa {}, sb {};
  return ::stat(a.c_str(), &sa) == 0 && ::stat(b.c_str(), &sb) == 0 && sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

bool is_under(const std::string& path, const std::string& root) {
  const std::string p = resolved_path(path);
  std::string r = resolved_path(root);
  if (!r.empty() && r.back() != '/') r += '/';
  return p.size() >= r.size() && p.compare(0, r.size(), r) == 0;
}

namespace {

std::string percent_decode(const std::string& s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%' && i + 2 < s.size() && std::isxdigit((unsigned char)s[i + 1]) && std::isxdigit((unsigned char)s[i + 2])) {
      out += char(std::stoi(s.substr(i + 1, 2), nullptr, 16));
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}

std::string gltf_json(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return {};
  char head[20] = {};
  in.read(head, 20);
  if (in.gcount() == 20 && std::memcmp(head, "glTF", 4) == 0) {
    std::uint32_t len = 0;
    std::memcpy(&len, head + 12, 4);
    if (std::memcmp(head + 16, "JSON", 4) != 0 || len > (64u << 20)) return {};
    std::string j(len, '\0');
    in.read(j.data(), len);
    return in.gcount() == std::streamsize(len) ? j : std::string();
  }
  in.clear();
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size <= 0 || size > (256 << 20)) return {};
  in.seekg(0);
  std::string j(std::size_t(size), '\0');
  in.read(j.data(), size);
  return j;
}

bool frame_name(const fs::path& p) {
  const std::string n = p.filename().string();
  return n.rfind("frame_", 0) == 0 && p.extension() == ".obj";
}

}  // namespace

std::vector<std::string> referenced_files(const std::string& gltf_path) {
  std::string ext = fs::path(gltf_path).extension().string();
  for (char& c : ext) c = char(std::tolower((unsigned char)c));
  if (ext != ".gltf" && ext != ".glb") return {};
  const nlohmann::json doc = nlohmann::json::parse(gltf_json(gltf_path), nullptr, false);
  if (!doc.is_object()) return {};
  std::vector<std::string> out;
  const fs::path base = fs::path(gltf_path).parent_path();
  for (const char* key : {"buffers", "images"}) {
    auto it = doc.find(key);
    if (it == doc.end() || !it->is_array()) continue;
    for (const auto& e : *it) {
      if (!e.is_object() || !e.contains("uri") || !e["uri"].is_string()) continue;
      const std::string uri = e["uri"].get<std::string>();
      if (uri.rfind("data:", 0) == 0 || uri.empty()) continue;
      out.push_back((base / percent_decode(uri)).string());
    }
  }
  return out;
}

void check_outputs(const std::vector<PathRole>& inputs, const std::vector<PathRole>& outputs) {
  auto clash = [](const PathRole& out, const PathRole& other, bool other_is_input) {
    throw UsageError(out.role + " " + out.path + ": is " + (other_is_input ? "the input " : "also the output ") +
                     other.role + " " + other.path + (other.path != out.path ? " (the same file)" : "") +
                     "; writing it would destroy " + (other_is_input ? "the input" : "the other output") +
                     " (give --force to do so anyway)");
  };
  // Does writing `out` touch the file or folder `other`?
  auto touches = [](const PathRole& out, const PathRole& other) {
    if (out.path.empty() || other.path.empty()) return false;
    if (!out.folder && !other.folder) return same_file(out.path, other.path);
    if (out.folder && other.folder) return same_file(out.path, other.path);
    const PathRole& folder = out.folder ? out : other;
    const PathRole& file = out.folder ? other : out;
    return frame_name(file.path) && same_file(fs::path(file.path).parent_path().string(), folder.path);
  };
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    for (const PathRole& in : inputs)
      if (touches(outputs[i], in)) clash(outputs[i], in, true);
    for (std::size_t j = 0; j < i; ++j)
      if (touches(outputs[i], outputs[j])) clash(outputs[i], outputs[j], false);
  }
}

namespace {

// With the effective IDs and capabilities, which the write itself will use
// (access(2) checks the real ones, and grants root everything).
bool can_access(const std::string& path, int mode) {
  return ::faccessat(AT_FDCWD, path.c_str(), mode, AT_EACCESS) == 0;
}

}  // namespace

void check_writable(const std::string& path) {
  if (path.empty()) return;
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {  // a frames folder that exists
    if (!can_access(path, W_OK | X_OK))
      throw WriteError(path + ": cannot write into this folder: " + std::strerror(errno));
    return;
  }
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode)) {
    if (!can_access(path, W_OK))
      throw WriteError(path + ": cannot be written: " + std::strerror(errno));
    return;  // a device or FIFO, written in place
  }
  fs::path dir = fs::path(resolved_path(path)).parent_path();
  std::error_code ec;
  while (!dir.empty() && !fs::exists(dir, ec)) dir = dir.parent_path();
  if (dir.empty()) dir = ".";
  if (!fs::is_directory(dir, ec))
    throw WriteError(path + ": cannot be written: " + dir.string() + " is not a folder");
  if (!can_access(dir.string(), W_OK | X_OK))
    throw WriteError(path + ": cannot be written: folder " + dir.string() + ": " + std::strerror(errno));
}

}  // namespace dtx
