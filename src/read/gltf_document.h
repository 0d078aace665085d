#pragma once
// Internal: the parsed glTF document behind Asset::document, for the writer.

#include <string>

#include "dtx/asset.h"
#include "tinygltf.h"

namespace dtx {

struct GltfDocument {
  //! The model as parsed, normalized by the reader: Draco-compressed
  //! primitives are replaced by plain accessors holding the decoded data (the
  //! extension removed from the primitives and from extensionsUsed/Required),
  //! so every primitive's attributes can be read directly. The decoded bytes
  //! are appended to the buffer that held the compressed ones (its uri is then
  //! cleared: the data no longer matches a file); the compressed buffer views
  //! stay, unreferenced. Images are not decoded: `uri` (relative file or data
  //! URI) or `bufferView` + `mimeType` are kept as in the file. All buffer and
  //! image URIs were checked to stay inside `base_dir`.
  tinygltf::Model model;
  std::string base_dir;  //!< absolute folder of the input file, for external URIs
};

}  // namespace dtx
