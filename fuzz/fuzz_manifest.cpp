// Batch manifest reader.
#include <cstdint>

#include "dtx/batch.h"
#include "dtx/error.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = dtx::fuzz::write_input(data, size, "json");
  try {
    dtx::read_manifest(path);
  } catch (const dtx::Error&) {
  }
  return 0;
}
