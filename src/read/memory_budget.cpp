#include "memory_budget.h"

#include <cstdio>
#include <vector>

#include "dtx/error.h"

namespace dtx {

namespace {
constexpr double kWorkFactor = 4.0;
}

std::string format_bytes(double b) {
  char s[32];
  if (b >= 1024.0 * 1024 * 1024)
    std::snprintf(s, sizeof s, "%.1f GiB", b / (1024.0 * 1024 * 1024));
  else if (b >= 1024.0 * 1024)
    std::snprintf(s, sizeof s, "%.0f MiB", b / (1024.0 * 1024));
  else
    std::snprintf(s, sizeof s, "%.0f KiB", b / 1024.0);
  return s;
}

double estimate_decoded_bytes(const tinygltf::Model& m) {
  std::vector<double> instances(m.meshes.size(), 0.0);
  for (const tinygltf::Node& n : m.nodes)
    if (n.mesh >= 0 && std::size_t(n.mesh) < m.meshes.size()) instances[std::size_t(n.mesh)] += 1;
  auto count = [&](int a) -> double {
    return a >= 0 && std::size_t(a) < m.accessors.size() ? double(m.accessors[std::size_t(a)].count) : 0.0;
  };
  double total = 0;
  for (std::size_t i = 0; i < m.meshes.size(); ++i) {
    double mesh = 0;
    for (const tinygltf::Primitive& p : m.meshes[i].primitives) {
      auto pos = p.attributes.find("POSITION");
      const double nv = pos == p.attributes.end() ? 0.0 : count(pos->second);
      double attrs = double(p.attributes.size());
      for (const auto& t : p.targets) attrs += double(t.size());
      const double ni = p.indices >= 0 ? count(p.indices) : nv;
      mesh += nv * attrs * 3 * sizeof(double) + ni * sizeof(int);
    }
    total += mesh * std::max(1.0, instances[i]);
  }
  return total * kWorkFactor;
}

void check_memory_budget(const tinygltf::Model& model, const std::string& path, const ReadOptions& options) {
  if (options.max_memory <= 0) return;
  const double need = estimate_decoded_bytes(model);
  if (need > options.max_memory)
    throw ResourceError(path + ": decoding its meshes (vertices x instances x morph targets) would take about " +
                        format_bytes(need) + ", above the memory budget of " + format_bytes(options.max_memory) +
                        " (raise it with --max-memory)");
}

}  // namespace dtx
