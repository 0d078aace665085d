#include "dtx/hash.h"

#include <cstdio>

#include <xxhash.h>

#include "dtx/atomic_file.h"
#include "dtx/error.h"

namespace dtx {

Hasher::Hasher() : state_(XXH3_createState()) { XXH3_128bits_reset(static_cast<XXH3_state_t*>(state_)); }
Hasher::~Hasher() { XXH3_freeState(static_cast<XXH3_state_t*>(state_)); }

Hasher& Hasher::update(const void* data, std::size_t size) {
  XXH3_128bits_update(static_cast<XXH3_state_t*>(state_), data, size);
  return *this;
}

std::string Hasher::hex() const {
  const XXH128_hash_t h = XXH3_128bits_digest(static_cast<XXH3_state_t*>(state_));
  char buf[33];
  std::snprintf(buf, sizeof buf, "%016llx%016llx", static_cast<unsigned long long>(h.high64),
                static_cast<unsigned long long>(h.low64));
  return buf;
}

std::string hash_bytes(std::string_view bytes) { return Hasher().update(bytes).hex(); }

std::string hash_file(const std::string& path) { return hash_bytes(read_file(path)); }

std::string hash_mesh(const TriMesh& mesh) {
  Hasher h;
  const long long nv = mesh.V.rows(), nf = mesh.F.rows();
  h.update(nv).update(nf);
  // Column-major storage: hash coordinates and indices as laid out.
  h.update(mesh.V.data(), sizeof(double) * mesh.V.size());
  h.update(mesh.F.data(), sizeof(int) * mesh.F.size());
  return h.hex();
}

}  // namespace dtx
