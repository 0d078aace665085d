#pragma once
// The one way dtx includes tinygltf (read and write share this small library,
// src/gltf). Debian's libdraco.so exports its own
// copy of tinygltf:: symbols, and Debian's libtinygltf.so is built without
// Draco; so dtx compiles tinygltf itself (gltf/tinygltf_impl.cpp, the only
// TINYGLTF_IMPLEMENTATION) under a private namespace name, which rules out
// any symbol interposition between the two copies. Images are not decoded:
// dtx carries their bytes through unchanged.
#ifdef TINY_GLTF_H_
#error "include gltf/tinygltf.h, not tiny_gltf.h"
#endif
#define tinygltf dtx_tinygltf
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>

namespace dtx {
//! Base64 of bytes (tinygltf's encoder, for data URIs).
std::string gltf_base64(const unsigned char* bytes, std::size_t n);
}  // namespace dtx
