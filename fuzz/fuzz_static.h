#pragma once
// One static-mesh harness body, instantiated per format (fuzz_obj, fuzz_off,
// fuzz_ply, fuzz_stl) so each format gets its own corpus and run time.
#include <cstdint>

#include "dtx/error.h"
#include "dtx/read.h"
#include "fuzz_input.h"

namespace dtx::fuzz {

inline int read_static(const std::uint8_t* data, std::size_t size, const char* ext) {
  const std::string path = write_input(data, size, ext);
  Diagnostics diag;
  ReadOptions options;
  options.max_elements = 1 << 20;
  try {
    read_mesh(path, diag, options);
  } catch (const Error&) {
  }
  return 0;
}

}  // namespace dtx::fuzz
