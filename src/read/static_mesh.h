#pragma once
// Internal: OBJ/PLY/OFF/STL through OpenMesh's readers, vertices as stored.

#include <string>

#include "dtx/read.h"

namespace dtx {

//! ext: lower-case extension without the dot ("obj"), used in messages.
TriMesh read_static_mesh(const std::string& path, const std::string& ext, Diagnostics& diag,
                         const ReadOptions& options);

}  // namespace dtx
