#include "frame_spill.h"

#include "dtx/error.h"

namespace dtx::detail {

FrameSpill::FrameSpill(const std::string& folder, Eigen::Index vertices)
    : file_(folder, "the temporary file of the transferred frames"), vertices_(vertices) {}

void FrameSpill::append(const Points& frame) {
  if (frame.rows() != vertices_)
    throw WriteError(file_.name() + ": a transferred frame has " + std::to_string(frame.rows()) + " vertices, not " +
                     std::to_string(vertices_));
  file_.append(frame.data(), std::size_t(frame.size()) * sizeof(double));
  ++frames_;
}

void FrameSpill::read(std::size_t first, std::vector<Points>& out) const {
  if (first + out.size() > frames_)
    throw WriteError(file_.name() + ": frames " + std::to_string(first) + " to " + std::to_string(first + out.size()) +
                     " asked of " + std::to_string(frames_) + " spilled");
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i].resize(vertices_, 3);
    const std::size_t bytes = std::size_t(out[i].size()) * sizeof(double);
    file_.read((first + i) * bytes, out[i].data(), bytes);
  }
}

}  // namespace dtx::detail
