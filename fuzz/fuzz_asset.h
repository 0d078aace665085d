#pragma once
// One glTF/GLB harness body, instantiated as fuzz_gltf (JSON documents, with
// their data URIs) and fuzz_glb (the binary container and its BIN chunk), so
// each container gets its own corpus and run time.
#include <cstdint>
#include <vector>

#include "dtx/error.h"
#include "dtx/read.h"
#include "dtx/sample.h"
#include "fuzz_input.h"

namespace dtx::fuzz {

// Any input must yield an Asset (then a scene mesh and sampled clips) or a
// dtx::Error, nothing else.
inline int read_and_sample(const std::uint8_t* data, std::size_t size, const char* ext) {
  const std::string path = write_input(data, size, ext);
  Diagnostics diag;
  ReadOptions options;
  options.max_elements = 1 << 20;
  try {
    const Asset asset = read_asset(path, diag, options);
    const SceneMesh scene = scene_mesh(asset);
    std::vector<int> anims;
    for (int i = 0; i < static_cast<int>(asset.animations.size()) && i < 2; ++i) anims.push_back(i);
    SampleOptions so;
    sample_animations(asset, scene, anims, so, diag);
  } catch (const Error&) {
  }
  return 0;
}

}  // namespace dtx::fuzz
