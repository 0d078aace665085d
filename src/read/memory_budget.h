#pragma once
// Internal: the decoded size of a glTF, estimated from its accessor counts
// before anything is decoded.

#include <cstdint>
#include <string>

#include "dtx/read.h"
#include "tinygltf.h"

namespace dtx {

//! Bytes the decoded geometry will take once every mesh is placed in the
//! scene: per primitive, POSITION's count x (its attributes + every morph
//! target's attributes) x 3 doubles, plus its triangles, times the number of
//! nodes instancing the mesh, times kWorkFactor for the copies the later
//! stages make (welded mesh, posed frames, solver). Accessor limits are per
//! accessor, so references multiply: 400 targets sharing one accessor, or
//! 250 000 nodes instancing one mesh, stay small files.
double estimate_decoded_bytes(const tinygltf::Model& model);

//! Refuses a model whose estimate exceeds options.max_memory.
//! \throw ResourceError naming the file, the estimate and the budget
void check_memory_budget(const tinygltf::Model& model, const std::string& path, const ReadOptions& options);

}  // namespace dtx
