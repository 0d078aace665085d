#pragma once
// Internal: glTF 2.0 (.gltf/.glb) into an Asset.

#include <string>

#include "dtx/read.h"

namespace dtx {

//! ext: "gltf" or "glb" (lower case).
Asset read_gltf(const std::string& path, const std::string& ext, Diagnostics& diag,
                const ReadOptions& options);

}  // namespace dtx
