#include "image_bytes.h"

#include <algorithm>
#include <cctype>
#include <cstring>
#include <filesystem>

#include "dtx/atomic_file.h"
#include "dtx/error.h"

namespace dtx {

namespace {

// Pointer to `count` elements of `element` bytes, `stride` apart, starting at
// byte `offset` of buffer view `view`; checked against the buffer.
const unsigned char* view_data(const tinygltf::Model& model, int view, std::size_t offset, std::size_t count,
                               std::size_t element, std::size_t stride, const std::string& what,
                               const std::string& file) {
  if (view < 0 || view >= int(model.bufferViews.size()))
    throw InputError(file + ": " + what + " refers to missing buffer view " + std::to_string(view));
  const tinygltf::BufferView& bv = model.bufferViews[view];
  if (bv.buffer < 0 || bv.buffer >= int(model.buffers.size()))
    throw InputError(file + ": buffer view " + std::to_string(view) + " refers to missing buffer " +
                     std::to_string(bv.buffer));
  const auto& data = model.buffers[bv.buffer].data;
  std::size_t need = count == 0 ? 0 : offset + (count - 1) * stride + element;
  if (need > bv.byteLength || bv.byteOffset + bv.byteLength > data.size())
    throw InputError(file + ": " + what + " (" + std::to_string(count) + " elements) exceeds buffer view " +
                     std::to_string(view) + " (" + std::to_string(bv.byteLength) + " bytes)");
  return data.data() + bv.byteOffset + offset;
}

}  // namespace

namespace {
std::string sniff_mime(const std::vector<unsigned char>& b) {
  auto starts = [&](const char* s, std::size_t n) { return b.size() >= n && std::memcmp(b.data(), s, n) == 0; };
  if (starts("\x89PNG", 4)) return "image/png";
  if (starts("\xFF\xD8\xFF", 3)) return "image/jpeg";
  if (b.size() >= 12 && std::memcmp(b.data(), "RIFF", 4) == 0 && std::memcmp(b.data() + 8, "WEBP", 4) == 0)
    return "image/webp";
  if (starts("\xABKTX 20\xBB", 8)) return "image/ktx2";
  return "";
}

std::string url_decode(const std::string& s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%' && i + 2 < s.size() && std::isxdigit((unsigned char)s[i + 1]) &&
        std::isxdigit((unsigned char)s[i + 2])) {
      out += char(std::stoi(s.substr(i + 1, 2), nullptr, 16));
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}
}  // namespace

std::vector<unsigned char> image_bytes(const tinygltf::Model& model, int index, const std::string& base_dir,
                                       const std::string& file, std::string* mime_type) {
  const tinygltf::Image& img = model.images.at(index);
  std::vector<unsigned char> out;
  std::string mime = img.mimeType;
  const std::string what = "image " + std::to_string(index);
  if (img.bufferView >= 0) {
    const auto& bv = model.bufferViews.at(img.bufferView);
    const unsigned char* p = view_data(model, img.bufferView, 0, 1, bv.byteLength, bv.byteLength, what, file);
    out.assign(p, p + bv.byteLength);
  } else if (tinygltf::IsDataURI(img.uri)) {
    std::string uri = img.uri;
    if (!tinygltf::DecodeDataURI(&out, mime, uri, 0, false))
      throw InputError(file + ": " + what + " has an undecodable data URI");
  } else if (!img.uri.empty()) {
    std::filesystem::path p = std::filesystem::path(base_dir) / url_decode(img.uri);
    std::string bytes = read_file(p.string());
    out.assign(bytes.begin(), bytes.end());
  } else if (!img.image.empty()) {
    out = img.image;  // bytes kept as-is by a custom loader
  } else {
    throw InputError(file + ": " + what + " has neither a buffer view nor a URI");
  }
  std::string sniffed = sniff_mime(out);
  if (!sniffed.empty()) mime = sniffed;
  if (mime.empty())
    throw UnsupportedError(file + ": " + what + ": cannot tell the image type to embed it");
  if (mime_type) *mime_type = mime;
  return out;
}

}  // namespace dtx
