#include "gltf_accessor.h"

#include <algorithm>
#include <cstring>

#include "dtx/error.h"

namespace dtx {

namespace {

using u128 = unsigned __int128;

template <class T>
T load(const unsigned char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);  // glTF data is little-endian, as is every target dtx builds for
  return v;
}

}  // namespace

double gltf_component_value(const unsigned char* p, int component_type, bool normalized) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      const double c = load<std::int8_t>(p);
      return normalized ? std::max(c / 127.0, -1.0) : c;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: {
      const double c = load<std::uint8_t>(p);
      return normalized ? c / 255.0 : c;
    }
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      const double c = load<std::int16_t>(p);
      return normalized ? std::max(c / 32767.0, -1.0) : c;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      const double c = load<std::uint16_t>(p);
      return normalized ? c / 65535.0 : c;
    }
    case TINYGLTF_COMPONENT_TYPE_INT:
      return load<std::int32_t>(p);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
      const double c = load<std::uint32_t>(p);
      return normalized ? c / 4294967295.0 : c;
    }
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return load<float>(p);
    case TINYGLTF_COMPONENT_TYPE_DOUBLE:
      return load<double>(p);
  }
  return 0.0;
}

namespace {

std::string component_name(int component_type) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: return "BYTE";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return "UNSIGNED_BYTE";
    case TINYGLTF_COMPONENT_TYPE_SHORT: return "SHORT";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return "UNSIGNED_SHORT";
    case TINYGLTF_COMPONENT_TYPE_INT: return "INT";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: return "UNSIGNED_INT";
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return "FLOAT";
    case TINYGLTF_COMPONENT_TYPE_DOUBLE: return "DOUBLE";
  }
  return "component type " + std::to_string(component_type);
}

// Matrix columns start on 4-byte boundaries (glTF 2.0 §3.6.2.4).
struct ElementLayout {
  std::size_t size = 0;        // bytes per element
  int columns = 1;             // 1 for non-matrix types
  int rows = 1;                // components per column
  std::size_t column_stride = 0;
};

ElementLayout element_layout(int type, int component_size) {
  ElementLayout l;
  const int n = gltf_type_components(type);
  if (type == TINYGLTF_TYPE_MAT2 || type == TINYGLTF_TYPE_MAT3 || type == TINYGLTF_TYPE_MAT4) {
    l.columns = l.rows = type == TINYGLTF_TYPE_MAT2 ? 2 : type == TINYGLTF_TYPE_MAT3 ? 3 : 4;
    l.column_stride = (std::size_t(l.rows * component_size) + 3) / 4 * 4;
    l.size = l.column_stride * std::size_t(l.columns);
  } else {
    l.rows = n;
    l.column_stride = std::size_t(n * component_size);
    l.size = l.column_stride;
  }
  return l;
}

}  // namespace

// tinygltf's own tables; they answer -1 for unknown values, we answer 0.
int gltf_type_components(int type) { return std::max(0, tinygltf::GetNumComponentsInType(type)); }

int gltf_component_size(int component_type) {
  return std::max(0, tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(component_type)));
}

std::string gltf_type_name(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return "SCALAR";
    case TINYGLTF_TYPE_VEC2: return "VEC2";
    case TINYGLTF_TYPE_VEC3: return "VEC3";
    case TINYGLTF_TYPE_VEC4: return "VEC4";
    case TINYGLTF_TYPE_MAT2: return "MAT2";
    case TINYGLTF_TYPE_MAT3: return "MAT3";
    case TINYGLTF_TYPE_MAT4: return "MAT4";
  }
  return "type " + std::to_string(type);
}

void AccessorReader::fail(const std::string& what, const std::string& problem) const {
  throw InputError(file_ + ": " + (what.empty() ? "" : what + ": ") + problem);
}

const tinygltf::Accessor& AccessorReader::accessor(int index, const std::string& what) const {
  if (index < 0 || std::size_t(index) >= model_.accessors.size())
    fail(what, "accessor " + std::to_string(index) + " does not exist (" +
                   std::to_string(model_.accessors.size()) + " accessors)");
  return model_.accessors[std::size_t(index)];
}

AccessorReader::Span AccessorReader::locate(int buffer_view, std::size_t byte_offset, std::size_t count, int type,
                                            int component_type, bool allow_stride, const std::string& what,
                                            const std::string& label) const {
  const int cs = gltf_component_size(component_type);
  if (buffer_view < 0 || std::size_t(buffer_view) >= model_.bufferViews.size())
    fail(what, label + " buffer view " + std::to_string(buffer_view) + " does not exist (" +
                   std::to_string(model_.bufferViews.size()) + " buffer views)");
  const tinygltf::BufferView& bv = model_.bufferViews[std::size_t(buffer_view)];
  if (bv.buffer < 0 || std::size_t(bv.buffer) >= model_.buffers.size())
    fail(what, "buffer view " + std::to_string(buffer_view) + " refers to missing buffer " +
                   std::to_string(bv.buffer));
  const tinygltf::Buffer& buffer = model_.buffers[std::size_t(bv.buffer)];
  if (u128(bv.byteOffset) + bv.byteLength > buffer.data.size())
    fail(what, "buffer view " + std::to_string(buffer_view) + " (offset " + std::to_string(bv.byteOffset) +
                   ", " + std::to_string(bv.byteLength) + " bytes) exceeds buffer " +
                   std::to_string(bv.buffer) + " (" + std::to_string(buffer.data.size()) + " bytes)");
  Span span;
  const ElementLayout layout = element_layout(type, cs);
  span.stride = layout.size;
  if (allow_stride && bv.byteStride != 0) {
    if (bv.byteStride < layout.size)
      fail(what, label + " byte stride " + std::to_string(bv.byteStride) + " of buffer view " +
                     std::to_string(buffer_view) + " is smaller than its element (" +
                     std::to_string(layout.size) + " bytes)");
    span.stride = bv.byteStride;
  }
  if (count > 0) {
    const u128 needed = u128(byte_offset) + u128(count - 1) * span.stride + layout.size;
    if (needed > bv.byteLength)
      fail(what, label + " count " + std::to_string(count) + " exceeds its buffer view " +
                     std::to_string(buffer_view) + " (" + std::to_string(bv.byteLength) + " bytes, offset " +
                     std::to_string(byte_offset) + ", stride " + std::to_string(span.stride) + ")");
  } else if (byte_offset > bv.byteLength) {
    fail(what, label + " byte offset " + std::to_string(byte_offset) + " is past its buffer view");
  }
  span.base = buffer.data.data() + bv.byteOffset + byte_offset;
  span.count = count;
  span.type = type;
  span.component_type = component_type;
  return span;
}

void AccessorReader::decode(const Span& span, bool normalized, double* out) const {
  const int cs = gltf_component_size(span.component_type);
  const int n = gltf_type_components(span.type);
  const ElementLayout layout = element_layout(span.type, cs);
  for (std::size_t i = 0; i < span.count; ++i) {
    const unsigned char* e = span.base + i * span.stride;
    double* row = out + i * std::size_t(n);
    for (int c = 0; c < layout.columns; ++c)
      for (int r = 0; r < layout.rows; ++r)
        row[c * layout.rows + r] = gltf_component_value(e + std::size_t(c) * layout.column_stride + std::size_t(r * cs),
                                                   span.component_type, normalized);
  }
}

AccessorData AccessorReader::read(int index, const std::string& what) const {
  const tinygltf::Accessor& a = accessor(index, what);
  const std::string label = "accessor " + std::to_string(index);
  const int n = gltf_type_components(a.type);
  if (n == 0) fail(what, label + " has an unknown type " + std::to_string(a.type));
  if (gltf_component_size(a.componentType) == 0 || a.componentType == TINYGLTF_COMPONENT_TYPE_DOUBLE)
    fail(what, label + " has an invalid component type " + std::to_string(a.componentType));
  if (a.count > options_.max_elements)
    fail(what, label + " count " + std::to_string(a.count) + " exceeds the limit of " +
                   std::to_string(options_.max_elements) + " elements");

  // Every byte range is checked before anything is allocated.
  Span base;
  if (a.bufferView >= 0)
    base = locate(a.bufferView, a.byteOffset, a.count, a.type, a.componentType, true, what, label);
  else if (a.byteOffset != 0)
    fail(what, label + " has a byte offset but no buffer view");
  Span sparse_indices, sparse_values;
  if (a.sparse.isSparse) {
    const auto& s = a.sparse;
    if (s.count <= 0 || std::size_t(s.count) > a.count)
      fail(what, label + " sparse count " + std::to_string(s.count) + " must be in 1.." + std::to_string(a.count));
    const int ict = s.indices.componentType;
    if (ict != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE && ict != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
        ict != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
      fail(what, label + " sparse indices have invalid component type " + component_name(ict));
    if (s.indices.byteOffset < 0 || s.values.byteOffset < 0) fail(what, label + " sparse byte offset is negative");
    sparse_indices = locate(s.indices.bufferView, std::size_t(s.indices.byteOffset), std::size_t(s.count),
                            TINYGLTF_TYPE_SCALAR, ict, false, what, label + " sparse indices");
    sparse_values = locate(s.values.bufferView, std::size_t(s.values.byteOffset), std::size_t(s.count), a.type,
                           a.componentType, false, what, label + " sparse values");
  }

  AccessorData data;
  data.count = a.count;
  data.components = n;
  data.values.assign(a.count * std::size_t(n), 0.0);  // no buffer view: zeros (then sparse)
  if (a.bufferView >= 0) decode(base, a.normalized, data.values.data());

  if (a.sparse.isSparse) {
    const std::size_t k = std::size_t(a.sparse.count);
    std::vector<double> idx(k), val(k * std::size_t(n));
    decode(sparse_indices, false, idx.data());
    decode(sparse_values, a.normalized, val.data());
    for (std::size_t j = 0; j < k; ++j) {
      if (idx[j] >= double(a.count))
        fail(what, label + " sparse index " + std::to_string(std::uint64_t(idx[j])) + " is out of range (count " +
                       std::to_string(a.count) + ")");
      if (j > 0 && idx[j] <= idx[j - 1])
        fail(what, label + " sparse indices are not strictly increasing (" +
                       std::to_string(std::uint64_t(idx[j - 1])) + " then " + std::to_string(std::uint64_t(idx[j])) +
                       ")");
      std::copy_n(val.data() + j * std::size_t(n), n, data.values.data() + std::size_t(idx[j]) * std::size_t(n));
    }
  }
  return data;
}

AccessorData AccessorReader::read_as(int index, const std::string& what, const std::vector<int>& types,
                                     const std::vector<int>& component_types) const {
  check_type(index, what, types, component_types);
  return read(index, what);
}

void AccessorReader::check_type(int index, const std::string& what, const std::vector<int>& types,
                                const std::vector<int>& component_types) const {
  const tinygltf::Accessor& a = accessor(index, what);
  if (std::find(types.begin(), types.end(), a.type) == types.end()) {
    std::string expected;
    for (int t : types) expected += (expected.empty() ? "" : " or ") + gltf_type_name(t);
    fail(what, "accessor " + std::to_string(index) + " has type " + gltf_type_name(a.type) + ", expected " +
                   expected);
  }
  if (!component_types.empty() &&
      std::find(component_types.begin(), component_types.end(), a.componentType) == component_types.end())
    fail(what, "accessor " + std::to_string(index) + " has component type " + component_name(a.componentType) +
                   (a.normalized ? " (normalized)" : "") + ", which is not allowed here");
}

std::vector<std::uint32_t> AccessorReader::read_indices(int index, std::size_t vertex_count,
                                                        const std::string& what) const {
  const tinygltf::Accessor& a = accessor(index, what);
  if (a.normalized) fail(what, "index accessor " + std::to_string(index) + " is normalized");
  AccessorData d = read_as(index, what, {TINYGLTF_TYPE_SCALAR},
                           {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT,
                            TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT});
  std::vector<std::uint32_t> out(d.count);
  for (std::size_t i = 0; i < d.count; ++i) {
    if (d.values[i] >= double(vertex_count))
      fail(what, "index " + std::to_string(std::uint64_t(d.values[i])) + " at position " + std::to_string(i) +
                     " of accessor " + std::to_string(index) + " is out of range (" + std::to_string(vertex_count) +
                     " vertices)");
    out[i] = std::uint32_t(d.values[i]);
  }
  return out;
}

}  // namespace dtx
