#pragma once
// Internal: KHR_draco_mesh_compression primitives decoded with Draco and
// rewritten as plain accessors in the model.

#include <string>
#include <vector>

#include "dtx/read.h"
#include "gltf_load.h"

namespace dtx {

//! Decodes every Draco primitive of `model` and replaces it by plain
//! accessors/buffer views (data appended to the buffer that held the
//! compressed bytes); the extension is removed from the primitives and from
//! extensionsUsed/Required. Accessors shared with other primitives are
//! cloned rather than overwritten.
void decompress_draco(tinygltf::Model& model, const std::vector<DracoPrimitive>& draco, const std::string& file,
                      Diagnostics& diag, const ReadOptions& options);

}  // namespace dtx
