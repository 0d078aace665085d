#pragma once
// Internal: the transferred frames of a retarget, spilled to an anonymous
// temporary file as they are made and read back in blocks by the writer
// (docs/architecture.md, "Streaming"). Plain write()/pread(), not mmap: the
// file's pages are the kernel's cache, not the process's resident memory.

#include <cstddef>
#include <string>

#include "dtx/mesh.h"
#include "dtx/write.h"

namespace dtx::detail {

class FrameSpill : public FrameSource {
 public:
  //! An unnamed file in folder (O_TMPFILE, else created and unlinked at once):
  //! nothing is left behind whatever ends the process. \throw WriteError
  FrameSpill(const std::string& folder, Eigen::Index vertices);
  ~FrameSpill() override;
  FrameSpill(const FrameSpill&) = delete;
  FrameSpill& operator=(const FrameSpill&) = delete;

  //! Appends one frame (vertices by 3). \throw WriteError (e.g. the disk is full)
  void append(const Points& frame);
  std::size_t size() const override { return frames_; }
  void read(std::size_t first, std::vector<Points>& out) const override;

 private:
  std::string folder_;
  Eigen::Index vertices_;
  int fd_ = -1;
  std::size_t frames_ = 0;
};

}  // namespace dtx::detail
