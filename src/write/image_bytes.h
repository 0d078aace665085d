#pragma once
// Internal: the bytes of a carried-through image of the target's document.

#include <string>
#include <vector>

#include "tinygltf.h"

namespace dtx {

//! Bytes of an image: from its buffer view, a data URI, or a file relative
//! to base_dir. Sets *mime_type when it can tell. \throw InputError
std::vector<unsigned char> image_bytes(const tinygltf::Model& model, int image, const std::string& base_dir,
                                       const std::string& file, std::string* mime_type);

}  // namespace dtx
