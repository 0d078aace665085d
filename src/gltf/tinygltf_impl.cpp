// The single translation unit that compiles tinygltf (see gltf/tinygltf.h).
#define TINYGLTF_IMPLEMENTATION
#include "tinygltf.h"

namespace dtx {
std::string gltf_base64(const unsigned char* bytes, std::size_t n) {
  return tinygltf::base64_encode(bytes, static_cast<unsigned int>(n));
}
}  // namespace dtx
