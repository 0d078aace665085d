#pragma once
// Internal: the last check before a glTF leaves dtx.

#include <string>

#include "buffer_builder.h"
#include "dtx/scratch_file.h"
#include "tinygltf.h"

namespace dtx {

//! Refuses a model holding a value a glTF reader cannot take: every float of
//! every float accessor (sparse values included), every accessor min/max,
//! every node translation/rotation/scale/matrix and every mesh weight must be
//! finite and within float range (|x| <= FLT_MAX). Finite inputs can overflow
//! in float on the way (scales of 1e20 nested, translations of 3e38), which
//! would otherwise write Inf morph deltas and `null` bounds with exit 0.
//! buffer: where buffer 0's bytes are when the model's buffer 0 holds none
//! (written to a scratch file as they were made); deferred: the first
//! non-finite float of the accessors kept out of the model (BufferBuilder::defer).
//! \throw InputError naming `path`, the accessor or node and the value
void check_output_finite(const tinygltf::Model& model, const std::string& path,
                         const detail::ScratchFile* buffer = nullptr,
                         const BufferBuilder::NonFinite* deferred = nullptr);

}  // namespace dtx
