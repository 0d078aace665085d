#pragma once
//! \file hash.h
//! Content hashes (XXH3-128, hex) for caches, reports and batch resume.

#include <cstddef>
#include <string>
#include <string_view>

#include "dtx/mesh.h"

namespace dtx {

//! Incremental 128-bit content hash.
class Hasher {
 public:
  Hasher();
  ~Hasher();
  Hasher(const Hasher&) = delete;
  Hasher& operator=(const Hasher&) = delete;
  Hasher& update(const void* data, std::size_t size);
  Hasher& update(std::string_view s) { return update(s.data(), s.size()); }
  Hasher& update(double v) { return update(&v, sizeof v); }
  Hasher& update(long long v) { return update(&v, sizeof v); }
  //! 32 lowercase hex digits.
  std::string hex() const;

 private:
  void* state_;
};

std::string hash_bytes(std::string_view bytes);
//! Hash of a file's bytes. \throw InputError if it cannot be read.
std::string hash_file(const std::string& path);
//! Hash of a mesh's positions and triangles (exact bits).
std::string hash_mesh(const TriMesh& mesh);

}  // namespace dtx
