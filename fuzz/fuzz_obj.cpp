// Static mesh path: OBJ (dtx's own parser).
#include "fuzz_static.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return dtx::fuzz::read_static(data, size, "obj");
}
