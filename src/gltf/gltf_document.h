#pragma once
// Internal (shared by read and write): the parsed glTF document behind
// Asset::document.

#include <string>

#include "dtx/asset.h"
#include "tinygltf.h"

namespace dtx {

struct GltfDocument {
  //! The model as parsed, geometry untouched (Draco primitives still
  //! compressed): the reader decodes every accessor once into the Asset, and
  //! the writer takes geometry, skins and node transforms from the Asset. The
  //! document is kept only to carry through what the Asset does not hold:
  //! materials, textures, images, samplers, cameras, extensions and extras.
  //! Images are not decoded: `uri` (relative file or data URI) or
  //! `bufferView` + `mimeType` are kept as in the file. All buffer and image
  //! URIs were checked to stay inside `base_dir`.
  tinygltf::Model model;
  std::string base_dir;  //!< absolute folder of the input file, for external URIs
};

}  // namespace dtx
