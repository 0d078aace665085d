#include "check_finite.h"

#include <cfloat>
#include <cmath>
#include <cstring>
#include <vector>

#include "dtx/error.h"

namespace dtx {

namespace {

bool representable(double x) { return std::isfinite(x) && std::fabs(x) <= double(FLT_MAX); }

std::string show(double x) {
  char s[64];
  std::snprintf(s, sizeof s, "%g", x);
  return s;
}

[[noreturn]] void refuse(const std::string& path, const std::string& where, double x) {
  throw InputError(path + ": " + where + " would be " + show(x) +
                   ", which is not a finite 32-bit float: the input's values overflow on the way "
                   "(scales, translations or deltas too large); nothing was written");
}

// Buffer 0's bytes: in the model, or (when written as it was made) in a scratch file.
class BufferBytes {
 public:
  BufferBytes(const tinygltf::Model& m, const detail::ScratchFile* sink) : m_(m), sink_(sink) {}
  // bytes [at, at + n) of buffer `buffer` into out; false when it has no such bytes
  bool read(int buffer, std::size_t at, std::size_t n, std::vector<unsigned char>& out) const {
    if (buffer < 0 || std::size_t(buffer) >= m_.buffers.size()) return false;
    out.resize(n);
    if (buffer == 0 && sink_ && m_.buffers[0].data.empty()) {
      if (at > sink_->size() || n > sink_->size() - at) return false;
      sink_->read(at, out.data(), n);
      return true;
    }
    const auto& data = m_.buffers[std::size_t(buffer)].data;
    if (at > data.size() || n > data.size() - at) return false;
    std::memcpy(out.data(), data.data() + at, n);
    return true;
  }

 private:
  const tinygltf::Model& m_;
  const detail::ScratchFile* sink_;
};

// Floats of one buffer view region: count elements of n components.
void check_floats(const tinygltf::Model& m, const BufferBytes& bytes, int view, std::size_t offset,
                  std::size_t count, int n, const std::string& path, const std::string& where) {
  if (view < 0 || std::size_t(view) >= m.bufferViews.size() || count == 0) return;
  const tinygltf::BufferView& bv = m.bufferViews[std::size_t(view)];
  const std::size_t stride = bv.byteStride ? bv.byteStride : std::size_t(n) * 4;
  std::vector<unsigned char> region;
  // the writer's own layout: bounds are its job
  if (!bytes.read(bv.buffer, bv.byteOffset + offset, (count - 1) * stride + std::size_t(n) * 4, region)) return;
  for (std::size_t i = 0; i < count; ++i)
    for (int k = 0; k < n; ++k) {
      float f;
      std::memcpy(&f, region.data() + i * stride + std::size_t(k) * 4, 4);
      if (!std::isfinite(f)) refuse(path, where + " element " + std::to_string(i), double(f));
    }
}

void check_values(const std::vector<double>& v, const std::string& path, const std::string& where) {
  for (double x : v)
    if (!representable(x)) refuse(path, where, x);
}

}  // namespace

void check_output_finite(const tinygltf::Model& m, const std::string& path, const detail::ScratchFile* buffer,
                         const BufferBuilder::NonFinite* deferred) {
  if (deferred)
    refuse(path, "accessor " + std::to_string(deferred->accessor) + " element " + std::to_string(deferred->element),
           deferred->value);
  const BufferBytes bytes(m, buffer);
  for (std::size_t a = 0; a < m.accessors.size(); ++a) {
    const tinygltf::Accessor& acc = m.accessors[a];
    const std::string where = "accessor " + std::to_string(a) + (acc.name.empty() ? "" : " '" + acc.name + "'");
    check_values(acc.minValues, path, where + " min");
    check_values(acc.maxValues, path, where + " max");
    if (acc.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT) continue;
    const int n = tinygltf::GetNumComponentsInType(std::uint32_t(acc.type));
    if (n <= 0) continue;
    check_floats(m, bytes, acc.bufferView, acc.byteOffset, acc.count, n, path, where);
    if (acc.sparse.isSparse)
      check_floats(m, bytes, acc.sparse.values.bufferView, std::size_t(acc.sparse.values.byteOffset),
                   std::size_t(acc.sparse.count), n, path, where + " sparse values");
  }
  for (std::size_t i = 0; i < m.nodes.size(); ++i) {
    const tinygltf::Node& nd = m.nodes[i];
    const std::string where = "node " + std::to_string(i) + (nd.name.empty() ? "" : " '" + nd.name + "'");
    check_values(nd.translation, path, where + " translation");
    check_values(nd.rotation, path, where + " rotation");
    check_values(nd.scale, path, where + " scale");
    check_values(nd.matrix, path, where + " matrix");
    check_values(nd.weights, path, where + " weights");
  }
  for (std::size_t i = 0; i < m.meshes.size(); ++i) check_values(m.meshes[i].weights, path, "mesh " + std::to_string(i) + " weights");
}

}  // namespace dtx
