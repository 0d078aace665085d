// Read-stage timings on the shared assets: prints milliseconds per read.
// Usage: bench_read [repeats]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "dtx/read.h"
#include "shared_data.h"

int main(int argc, char** argv) {
  const int repeats = argc > 1 ? std::atoi(argv[1]) : 10;
  const std::string data = DTX_SHARED_DATA;
  const char* files[] = {"sumner/horse-reference.obj", "sumner/camel-reference.obj",
                         "gltf/CesiumMan/CesiumMan.glb", "gltf/CesiumMan/CesiumMan_draco.glb",
                         "gltf/AnimatedMorphCube/AnimatedMorphCube.gltf"};
  for (const char* f : files)
    if (!dtx_bench::have_shared_data("bench_read", {f})) return 0;
  for (const char* f : files) {
    dtx::Diagnostics diag;
    double best = 1e30, total = 0;
    std::size_t vertices = 0;
    for (int r = 0; r < repeats; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      dtx::Asset a = dtx::read_asset(data + "/" + f, diag);
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      best = std::min(best, ms);
      total += ms;
      vertices = 0;
      for (const auto& m : a.meshes)
        for (const auto& p : m.primitives) vertices += std::size_t(p.position.rows());
    }
    std::printf("%-48s %8zu vertices  best %7.2f ms  mean %7.2f ms  (%d reads)\n", f, vertices, best,
                total / repeats, repeats);
  }
}
