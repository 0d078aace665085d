#pragma once
// Internal: reading accessors of a parsed glTF model (any component type,
// strides, sparse substitution, accessors without a buffer view).

#include <string>
#include <vector>

#include <Eigen/Core>

#include "tinygltf.h"  // src/read: the write->read exception (CMakeLists.txt)

namespace dtx {

int component_size(int component_type);  //!< bytes per component (0 if unknown)
int component_count(int type);           //!< components per element (0 if unknown)

//! The accessor's elements tightly packed (count * element size bytes), sparse
//! substitutions applied. \throw InputError naming `file` when out of bounds
std::vector<unsigned char> accessor_bytes(const tinygltf::Model& model, int accessor,
                                          const std::string& file);

//! The accessor's elements decoded to doubles (normalized integers mapped to
//! [0,1] / [-1,1]): count rows by components columns.
Eigen::MatrixXd accessor_values(const tinygltf::Model& model, int accessor, const std::string& file);

//! Bytes of an image: from its buffer view, a data URI, or a file relative
//! to base_dir. Sets *mime_type when it can tell. \throw InputError
std::vector<unsigned char> image_bytes(const tinygltf::Model& model, int image, const std::string& base_dir,
                                       const std::string& file, std::string* mime_type);

}  // namespace dtx
