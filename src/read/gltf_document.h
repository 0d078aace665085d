#pragma once
// Internal: the parsed glTF document behind Asset::document, for the writer.

#include <string>

#include "dtx/asset.h"
#include "read/tinygltf.h"

namespace dtx {

struct GltfDocument {
  //! The model as parsed, normalized by the reader: Draco-compressed
  //! primitives are replaced by plain accessors holding the decoded data (the
  //! extension removed), so every primitive's attributes can be read directly.
  tinygltf::Model model;
  std::string base_dir;  //!< folder of the input file, for external URIs
};

}  // namespace dtx
