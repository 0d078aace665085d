// Read-stage timings on the shared assets: prints milliseconds per read.
// Usage: bench_read [repeats]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "dtx/read.h"
#include "shared_data.h"

int main(int argc, char** argv) {
  const int repeats = argc > 1 ? std::atoi(argv[1]) : 10;
  const std::string data = DTX_SHARED_DATA;
  const char* files[] = {"sumner/horse-reference.obj", "sumner/camel-reference.obj",
                         "gltf/CesiumMan/CesiumMan.glb", "gltf/CesiumMan/CesiumMan_draco.glb",
                         "gltf/AnimatedMorphCube/AnimatedMorphCube.gltf",
                         // FBX through Assimp (the table of fbx/README.md)
                         "fbx/blender_279_sausage_7400_binary.fbx", "fbx/maya_game_sausage_7500_binary_wiggle.fbx",
                         "fbx/maya_game_sausage_7500_binary_combined.fbx",
                         "fbx/blender440_shape_weight_anim_7400_binary.fbx", "fbx/maya_blend_inbetween_7500_binary.fbx",
                         "fbx/max7_blend_cube_5000_binary.fbx", "fbx/max7_skin_5000_binary.fbx"};
  for (const char* f : files)
    if (!dtx_bench::have_shared_data("bench_read", {f})) return 0;
  // The same FBX as ASCII, and declared Z up (tests/data/fbx_derived, in the repository).
  const std::string derived = std::string(DTX_TEST_DATA) + "/fbx_derived/";
  std::vector<std::string> paths;
  for (const char* f : files) paths.push_back(data + "/" + f);
  for (const char* f : {"blender440_shape_weight_anim_7400_ascii.fbx", "maya_game_sausage_7500_wiggle_ascii.fbx",
                        "blender_279_sausage_zup_binary.fbx"})
    paths.push_back(derived + f);
  for (const std::string& path : paths) {
    const std::string shown = path.substr(path.rfind('/', path.rfind('/') - 1) + 1);
    const char* f = shown.c_str();
    dtx::Diagnostics diag;
    double best = 1e30, total = 0;
    std::size_t vertices = 0;
    bool refused = false;
    for (int r = 0; r < repeats && !refused; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      dtx::Asset a;
      try {
        a = dtx::read_asset(path, diag);
      } catch (const std::exception& e) {  // refused (FBX gaps) or absent (no ../shared): say so, time the refusal
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        std::printf("%-48s refused in %.2f ms: %.90s\n", f, ms, e.what());
        refused = true;
        continue;
      }
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      best = std::min(best, ms);
      total += ms;
      vertices = 0;
      for (const auto& m : a.meshes)
        for (const auto& p : m.primitives) vertices += std::size_t(p.position.rows());
    }
    if (!refused)
        std::printf("%-48s %8zu vertices  best %7.2f ms  mean %7.2f ms  (%d reads)\n", f, vertices, best,
                  total / repeats, repeats);
  }
}
