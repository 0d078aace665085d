#pragma once
// Internal: the transferred frames of a retarget, spilled to an anonymous
// temporary file as they are made and read back in blocks by the writer
// (docs/architecture.md, "Streaming"), in a dtx/scratch_file.h file.

#include <cstddef>
#include <string>

#include "dtx/mesh.h"
#include "dtx/scratch_file.h"
#include "dtx/write.h"

namespace dtx::detail {

class FrameSpill : public FrameSource {
 public:
  //! An unnamed file in folder: nothing is left behind whatever ends the
  //! process. \throw WriteError
  FrameSpill(const std::string& folder, Eigen::Index vertices);

  //! Appends one frame (vertices by 3). \throw WriteError (e.g. the disk is full)
  void append(const Points& frame);
  std::size_t size() const override { return frames_; }
  void read(std::size_t first, std::vector<Points>& out) const override;

 private:
  ScratchFile file_;
  Eigen::Index vertices_;
  std::size_t frames_ = 0;
};

}  // namespace dtx::detail
