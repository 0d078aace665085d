#pragma once
//! \file read.h
//! Read stage: glTF 2.0 (.gltf/.glb, Draco, quantized, sparse) and static
//! meshes (OBJ/PLY/OFF/STL via OpenMesh) into an Asset.

#include <cstddef>
#include <string>
#include <vector>

#include "dtx/asset.h"
#include "dtx/diagnostics.h"
#include "dtx/mesh.h"

namespace dtx {

struct ReadOptions {
  //! Largest element count accepted for any accessor, index list or mesh;
  //! larger counts are refused with the number named, before allocating.
  std::size_t max_elements = 50'000'000;
};

//! Reads any supported file, chosen by extension (case-insensitive).
//! \throw InputError (malformed/unreadable), UnsupportedError (feature or format)
Asset read_asset(const std::string& path, Diagnostics& diag, const ReadOptions& options = {});

//! Reads a static mesh file (OBJ/PLY/OFF/STL) as stored: vertices in file
//! order (none added, none merged), polygons fan-triangulated.
//! \throw InputError, UnsupportedError
TriMesh read_mesh(const std::string& path, Diagnostics& diag, const ReadOptions& options = {});

}  // namespace dtx
