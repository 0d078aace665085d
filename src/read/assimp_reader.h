#pragma once
// FBX and COLLADA through Assimp (libassimp-dev 5.2): the same Asset as the
// glTF reader, converted to metres and +Y up as the file declares its units
// and axes. Assimp's headers stay in assimp_reader.cpp.

#include <string>

#include "dtx/asset.h"
#include "dtx/diagnostics.h"
#include "dtx/read.h"

namespace dtx {

//! Reads an .fbx (binary or ASCII, FBX 7100 and later) or .dae file.
//! Blender's per-vertex blend-shape FullWeights, which Assimp ignores, are
//! read from the file's own records (assimp_fbx_tree.h).
//! \throw InputError (Assimp rejects the file: its message, after the path;
//!        a record of the file that cannot be read),
//!        UnsupportedError (FBX before 7100, in-between blend shapes,
//!        FullWeights other than Blender's per-vertex ones, a left-handed
//!        declared axis system, sheared animated nodes, ...)
Asset read_assimp(const std::string& path, const std::string& ext, Diagnostics& diag, const ReadOptions& options);

}  // namespace dtx
