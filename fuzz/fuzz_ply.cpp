// Static mesh path: PLY: ASCII by dtx's own parser, binary by OpenMesh after dtx's header check.
#include "fuzz_static.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return dtx::fuzz::read_static(data, size, "ply");
}
