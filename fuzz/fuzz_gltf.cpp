// glTF reader on JSON documents (accessors, sparse, data URIs, Draco
// payloads); an input that starts with the GLB magic is read as GLB.
#include "fuzz_asset.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const bool glb = size >= 4 && data[0] == 'g' && data[1] == 'l' && data[2] == 'T' && data[3] == 'F';
  return dtx::fuzz::read_and_sample(data, size, glb ? "glb" : "gltf");
}
