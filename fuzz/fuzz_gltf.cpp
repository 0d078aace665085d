// glTF/GLB reader (JSON, GLB container, accessors, sparse, Draco payloads):
// any input must yield an Asset or a dtx::Error, nothing else.
#include <cstdint>

#include "dtx/error.h"
#include "dtx/read.h"
#include "dtx/sample.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const bool glb = size >= 4 && data[0] == 'g' && data[1] == 'l' && data[2] == 'T' && data[3] == 'F';
  const std::string path = dtx::fuzz::write_input(data, size, glb ? "glb" : "gltf");
  dtx::Diagnostics diag;
  dtx::ReadOptions options;
  options.max_elements = 1 << 20;
  try {
    const dtx::Asset asset = dtx::read_asset(path, diag, options);
    // Exercise the sampler on whatever the reader accepted.
    const dtx::SceneMesh scene = dtx::scene_mesh(asset);
    std::vector<int> anims;
    for (int i = 0; i < static_cast<int>(asset.animations.size()) && i < 2; ++i) anims.push_back(i);
    dtx::SampleOptions so;
    dtx::sample_animations(asset, scene, anims, so, diag);
  } catch (const dtx::Error&) {
  }
  return 0;
}
