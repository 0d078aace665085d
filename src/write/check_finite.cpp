#include "check_finite.h"

#include <cfloat>
#include <cmath>
#include <cstring>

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

// Floats of one buffer view region: count elements of n components.
void check_floats(const tinygltf::Model& m, int view, std::size_t offset, std::size_t count, int n,
                  const std::string& path, const std::string& where) {
  if (view < 0 || std::size_t(view) >= m.bufferViews.size()) return;
  const tinygltf::BufferView& bv = m.bufferViews[std::size_t(view)];
  if (bv.buffer < 0 || std::size_t(bv.buffer) >= m.buffers.size()) return;
  const auto& data = m.buffers[std::size_t(bv.buffer)].data;
  const std::size_t stride = bv.byteStride ? bv.byteStride : std::size_t(n) * 4;
  const std::size_t base = bv.byteOffset + offset;
  for (std::size_t i = 0; i < count; ++i)
    for (int k = 0; k < n; ++k) {
      const std::size_t at = base + i * stride + std::size_t(k) * 4;
      if (at + 4 > data.size()) return;  // the writer's own layout; bounds are its job
      float f;
      std::memcpy(&f, data.data() + at, 4);
      if (!std::isfinite(f)) refuse(path, where + " element " + std::to_string(i), double(f));
    }
}

void check_values(const std::vector<double>& v, const std::string& path, const std::string& where) {
  for (double x : v)
    if (!representable(x)) refuse(path, where, x);
}

}  // namespace

void check_output_finite(const tinygltf::Model& m, const std::string& path) {
  for (std::size_t a = 0; a < m.accessors.size(); ++a) {
    const tinygltf::Accessor& acc = m.accessors[a];
    const std::string where = "accessor " + std::to_string(a) + (acc.name.empty() ? "" : " '" + acc.name + "'");
    check_values(acc.minValues, path, where + " min");
    check_values(acc.maxValues, path, where + " max");
    if (acc.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT) continue;
    const int n = tinygltf::GetNumComponentsInType(std::uint32_t(acc.type));
    if (n <= 0) continue;
    check_floats(m, acc.bufferView, acc.byteOffset, acc.count, n, path, where);
    if (acc.sparse.isSparse)
      check_floats(m, acc.sparse.values.bufferView, std::size_t(acc.sparse.values.byteOffset),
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
