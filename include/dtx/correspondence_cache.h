#pragma once
//! \file correspondence_cache.h
//! Correspondence files: a checksummed JSON header (schemas/
//! correspondence.schema.json) followed by binary pairs and the fitted
//! source, tied to the exact inputs they were computed from. See
//! docs/correspondence.md for the byte layout.

#include <functional>
#include <string>
#include <vector>

#include "dtx/correspond.h"
#include "dtx/diagnostics.h"
#include "dtx/markers.h"
#include "dtx/mesh.h"

namespace dtx {

//! Content hashes of everything a correspondence depends on.
struct CorrespondenceKey {
  std::string source_mesh;  //!< hash_mesh of the welded source reference
  std::string target_mesh;  //!< hash_mesh of the welded target reference
  std::string markers;      //!< hash_markers of the resolved markers
  std::string parameters;   //!< hash of parameters_text
  std::string parameters_text;  //!< parameters_json(options), recorded in the file for people to read
  int source_vertices = 0, source_triangles = 0;
  int target_vertices = 0, target_triangles = 0;
  int marker_count = 0;
};

//! Canonical JSON text of the options that change the result (threads excluded).
std::string parameters_json(const CorrespondOptions& options);

CorrespondenceKey correspondence_key(const TriMesh& source, const TriMesh& target, const std::vector<Marker>& markers,
                                     const CorrespondOptions& options);

//! File name (no folder) for a key: "corr-<32 hex digits>.dtxcorr".
std::string cache_key(const CorrespondenceKey& key);

//! Writes result (pairs, fitted source, report figures) atomically.
//! \throw WriteError naming the path
void write_correspondence(const std::string& path, const CorrespondResult& result, const CorrespondenceKey& key);

//! write_correspondence with the key computed from the inputs.
void write_correspondence(const std::string& path, const CorrespondResult& result, const TriMesh& source,
                          const TriMesh& target, const std::vector<Marker>& markers, const CorrespondOptions& options);

//! Reads a correspondence file given by the user (no markers at hand): checks
//! only that it was made for these welded source and target meshes.
//! 	hrow InputError (damaged file), CorrespondenceError (which mesh differs)
CorrespondResult load_correspondence(const std::string& path, const TriMesh& source, const TriMesh& target);

//! Reads a correspondence file and checks it against the expected inputs.
//! \throw InputError naming the path: not a correspondence file, truncated,
//!        corrupted (header or payload checksum), indices out of range
//! \throw CorrespondenceError naming the path and which input differs
//!        (source mesh, target mesh, markers or parameters)
CorrespondResult read_correspondence(const std::string& path, const CorrespondenceKey& expected);

//! Reads and verifies a correspondence file without comparing inputs;
//! *key (if given) receives the inputs recorded in it. \throw InputError
CorrespondResult read_correspondence_unchecked(const std::string& path, CorrespondenceKey* key = nullptr);

//! An exclusive lock on one cache entry, shared by every process (and
//! thread) using the cache folder: flock(2) on "<entry>.lock" beside it.
//! The kernel (or, on NFS, the server's lock manager) drops the lock when its
//! holder exits or is killed, so a dead holder never blocks the others and no
//! staleness rule is needed; a lock file left behind by a killed holder is
//! simply locked again by the next process. The holder removes the lock file
//! before releasing it; a waiter that then gets the lock on the removed file
//! notices (inode check) and locks the new one. The file holds "host pid" of
//! the holder, for the waiting message.
class CacheLock {
 public:
  //! Tries for up to timeout_seconds (polling; 0 = one try). on_wait(holder)
  //! is called once, when the lock is found held ("host pid", or "" if unknown).
  //! Without the lock (timeout, or a file system without locks: see
  //! unsupported()) held() is false. \throw WriteError if the lock file
  //! cannot be created
  CacheLock(const std::string& entry_path, double timeout_seconds,
            const std::function<void(const std::string& holder)>& on_wait = {});
  ~CacheLock();  //!< removes the lock file (if held) and releases the lock
  CacheLock(const CacheLock&) = delete;
  CacheLock& operator=(const CacheLock&) = delete;
  bool held() const { return fd_ >= 0; }
  //! True when the file system refused flock (ENOLCK, EOPNOTSUPP...).
  bool unsupported() const { return unsupported_; }
  double waited_seconds() const { return waited_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
  bool unsupported_ = false;
  double waited_ = 0;
};

//! Seconds load_or_compute waits for another process computing the same
//! entry: DTX_CACHE_LOCK_TIMEOUT if set (seconds), else 3600.
double cache_lock_timeout();

//! Computes the correspondence once per set of inputs and reuses it: looks
//! for cache_dir/cache_key(...) and returns it when valid (report.from_cache);
//! otherwise (missing, stale or damaged: a warning is emitted for the last
//! two) takes the entry's CacheLock, looks again (another process may have
//! written it meanwhile), else computes with correspond() and writes the file
//! atomically, then releases the lock. So processes sharing cache_dir compute
//! each entry once: the others wait (a warning "waiting for HOST PID computing
//! FILE" says so when the wait begins) and read it. If the holder dies the next waiter takes over; after
//! cache_lock_timeout() a waiter computes it itself (a warning; both results
//! are identical and the last rename wins). Failure to write the cache is a
//! warning, not an error.
//! \throw as correspond(); WriteError if cache_dir cannot be created
CorrespondResult load_or_compute(const std::string& cache_dir, const TriMesh& source, const TriMesh& target,
                                 const std::vector<Marker>& markers, const CorrespondOptions& options = {},
                                 Diagnostics* diag = nullptr);

}  // namespace dtx
