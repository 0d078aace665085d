// Static mesh path: STL (OpenMesh, after dtx's size check).
#include "fuzz_static.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return dtx::fuzz::read_static(data, size, "stl");
}
