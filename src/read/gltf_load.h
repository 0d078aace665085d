#pragma once
// Internal: file → validated tinygltf model (GLB container, URIs, base64,
// buffer sizes and required extensions checked before tinygltf sees them).

#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "dtx/read.h"
#include "gltf_document.h"

namespace dtx {

//! KHR_draco_mesh_compression parameters of one primitive.
struct DracoPrimitive {
  int mesh = -1;
  int primitive = -1;
  int buffer_view = -1;
  std::map<std::string, int> attributes;  //!< glTF attribute name → Draco unique id
};

struct LoadedGltf {
  std::shared_ptr<GltfDocument> document;
  std::vector<DracoPrimitive> draco;
};

//! Extensions dtx reads (or carries through untouched, for materials and
//! textures) when they appear in extensionsRequired.
bool gltf_extension_supported(const std::string& name);

LoadedGltf load_gltf(const std::string& path, Diagnostics& diag, const ReadOptions& options);

}  // namespace dtx
