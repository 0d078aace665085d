// Static mesh path: OBJ (dtx's own parser; PLY/STL go through OpenMesh).
#include <cstdint>

#include "dtx/error.h"
#include "dtx/read.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = dtx::fuzz::write_input(data, size, "obj");
  dtx::Diagnostics diag;
  dtx::ReadOptions options;
  options.max_elements = 1 << 20;
  try {
    dtx::read_mesh(path, diag, options);
  } catch (const dtx::Error&) {
  }
  return 0;
}
