// Correspondence cache reader: header JSON, checksums, binary payload.
#include <cstdint>

#include "dtx/correspondence_cache.h"
#include "dtx/error.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = dtx::fuzz::write_input(data, size, "dtxcorr");
  try {
    dtx::CorrespondenceKey key;
    dtx::read_correspondence_unchecked(path, &key);
  } catch (const dtx::Error&) {
  }
  return 0;
}
