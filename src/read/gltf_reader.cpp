#include "read/gltf_reader.h"

#include "dtx/error.h"

namespace dtx {

Asset read_gltf(const std::string& path, const std::string& ext, Diagnostics& diag,
                const ReadOptions& options) {
  throw UnsupportedError(path + ": glTF reading is not implemented yet");
}

}  // namespace dtx
