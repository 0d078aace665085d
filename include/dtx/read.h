#pragma once
//! \file read.h
//! Read stage: glTF 2.0 (.gltf/.glb, Draco, quantized, sparse), FBX and
//! COLLADA (.fbx/.dae via Assimp, converted to metres and +Y up) and static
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
  //! Bytes the decoded geometry may take (vertices x instances x morph
  //! targets, estimated from the accessor counts before decoding, with the
  //! later stages' copies); above it read_asset throws ResourceError. 0 = no limit.
  double max_memory = 8.0 * 1024 * 1024 * 1024;
};

//! A byte count as the memory-budget messages write it: "1.9 GiB", "512 MiB", "64 KiB".
std::string format_bytes(double bytes);

//! Reads any supported file, chosen by extension (case-insensitive): .gltf,
//! .glb, .fbx, .dae, .obj, .ply, .off, .stl. FBX and COLLADA give the same
//! Asset as glTF (nodes, skins, blend shapes as morph targets, node and
//! blend-shape weight animation, one Animation per take), in metres and +Y up
//! (Asset::declared_* keep what the file declared). glTF keeps its scene graph, skins and
//! animations, with Draco/quantized/sparse data decoded, and the normalized
//! document for the writer (Asset::document); a static mesh becomes one node,
//! one mesh, one primitive, with no document. Safe to call from several
//! threads. See docs/reading.md for what is supported and refused.
//! \throw InputError (malformed/unreadable; the message starts with the path),
//!        UnsupportedError (format, glTF version or required extension),
//!        ResourceError (decoded size above options.max_memory)
Asset read_asset(const std::string& path, Diagnostics& diag, const ReadOptions& options = {});

//! Reads a static mesh file (OBJ/PLY/OFF/STL) as stored: vertices in file
//! order (none added, none merged), polygons fan-triangulated.
//! \throw InputError, UnsupportedError (also for .gltf/.glb: use read_asset)
TriMesh read_mesh(const std::string& path, Diagnostics& diag, const ReadOptions& options = {});

}  // namespace dtx
