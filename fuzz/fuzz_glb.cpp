// glTF reader on the binary container: header, chunk table, BIN chunk, and
// the JSON and accessors inside it. Every input is read as a .glb.
#include "fuzz_asset.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return dtx::fuzz::read_and_sample(data, size, "glb");
}
