#include "accessor_io.h"

#include <algorithm>
#include <cctype>
#include <cstring>
#include <filesystem>

#include "dtx/atomic_file.h"
#include "dtx/error.h"

namespace dtx {

int component_size(int component_type) {
  return std::max(0, tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(component_type)));
}

int component_count(int type) { return std::max(0, tinygltf::GetNumComponentsInType(type)); }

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

double decode_component(const unsigned char* p, int type, bool normalized) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      int8_t v; std::memcpy(&v, p, 1);
      return normalized ? std::max(v / 127.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: {
      uint8_t v; std::memcpy(&v, p, 1);
      return normalized ? v / 255.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      int16_t v; std::memcpy(&v, p, 2);
      return normalized ? std::max(v / 32767.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      uint16_t v; std::memcpy(&v, p, 2);
      return normalized ? v / 65535.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_INT: {
      int32_t v; std::memcpy(&v, p, 4);
      return v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
      uint32_t v; std::memcpy(&v, p, 4);
      return v;
    }
    case TINYGLTF_COMPONENT_TYPE_FLOAT: {
      float v; std::memcpy(&v, p, 4);
      return v;
    }
    case TINYGLTF_COMPONENT_TYPE_DOUBLE: {
      double v; std::memcpy(&v, p, 8);
      return v;
    }
    default: return 0;
  }
}

}  // namespace

std::vector<unsigned char> accessor_bytes(const tinygltf::Model& model, int index, const std::string& file) {
  if (index < 0 || index >= int(model.accessors.size()))
    throw InputError(file + ": missing accessor " + std::to_string(index));
  const tinygltf::Accessor& a = model.accessors[index];
  const std::string what = "accessor " + std::to_string(index);
  const std::size_t element = std::size_t(component_size(a.componentType)) * component_count(a.type);
  if (element == 0) throw InputError(file + ": " + what + " has an unknown component type or type");
  std::vector<unsigned char> out(a.count * element, 0);
  if (a.bufferView >= 0) {
    const tinygltf::BufferView& bv = model.bufferViews.at(a.bufferView);
    std::size_t stride = bv.byteStride ? bv.byteStride : element;
    const unsigned char* p = view_data(model, a.bufferView, a.byteOffset, a.count, element, stride, what, file);
    for (std::size_t i = 0; i < a.count; ++i) std::memcpy(out.data() + i * element, p + i * stride, element);
  }
  if (a.sparse.isSparse && a.sparse.count > 0) {
    const std::size_t n = std::size_t(a.sparse.count);
    const int isize = component_size(a.sparse.indices.componentType);
    if (isize == 0) throw InputError(file + ": " + what + " sparse indices have an unknown component type");
    const unsigned char* ip = view_data(model, a.sparse.indices.bufferView, a.sparse.indices.byteOffset, n,
                                        isize, isize, what + " sparse indices", file);
    const unsigned char* vp = view_data(model, a.sparse.values.bufferView, a.sparse.values.byteOffset, n,
                                        element, element, what + " sparse values", file);
    for (std::size_t i = 0; i < n; ++i) {
      std::size_t k = std::size_t(decode_component(ip + i * isize, a.sparse.indices.componentType, false));
      if (k >= a.count)
        throw InputError(file + ": " + what + " sparse index " + std::to_string(k) + " out of range (count " +
                         std::to_string(a.count) + ")");
      std::memcpy(out.data() + k * element, vp + i * element, element);
    }
  }
  return out;
}

Eigen::MatrixXd accessor_values(const tinygltf::Model& model, int index, const std::string& file) {
  std::vector<unsigned char> bytes = accessor_bytes(model, index, file);
  const tinygltf::Accessor& a = model.accessors[index];
  const int nc = component_count(a.type), cs = component_size(a.componentType);
  Eigen::MatrixXd out(Eigen::Index(a.count), nc);
  for (std::size_t i = 0; i < a.count; ++i)
    for (int c = 0; c < nc; ++c)
      out(Eigen::Index(i), c) = decode_component(bytes.data() + (i * nc + c) * cs, a.componentType, a.normalized);
  return out;
}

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
