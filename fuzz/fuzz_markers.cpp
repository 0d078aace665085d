// Markers reader (JSON and .cons).
#include <cstdint>
#include <string_view>

#include "dtx/error.h"
#include "dtx/markers.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    dtx::parse_markers(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.json");
  } catch (const dtx::Error&) {
  }
  return 0;
}
