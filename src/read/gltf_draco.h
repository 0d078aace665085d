#pragma once
// Internal: KHR_draco_mesh_compression primitives decoded with Draco into
// plain values (the document is left as it is).

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "dtx/read.h"
#include "gltf_accessor.h"
#include "gltf_load.h"

namespace dtx {

//! One Draco primitive, decoded: the compressed attributes (converted to
//! their accessors' component types, then decoded like any accessor) and the
//! triangle indices.
struct DracoData {
  std::size_t points = 0;
  std::map<std::string, AccessorData> attributes;  //!< compressed attributes only
  std::vector<std::uint32_t> indices;              //!< 3 per face, each < points
};

//! Decodes one Draco primitive of `model`. Uncompressed attributes of the
//! primitive are checked to describe the decoded points.
//! \throw InputError naming `file`, the mesh and the primitive
DracoData decode_draco(const tinygltf::Model& model, const DracoPrimitive& draco, const std::string& file,
                       Diagnostics& diag, const ReadOptions& options);

}  // namespace dtx
