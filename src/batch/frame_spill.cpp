#include "frame_spill.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "dtx/error.h"

namespace dtx::detail {

namespace {

std::string spill_error(const std::string& folder, const std::string& what) {
  return folder + ": the temporary file of the transferred frames: " + what + ": " + std::strerror(errno);
}

}  // namespace

FrameSpill::FrameSpill(const std::string& folder, Eigen::Index vertices)
    : folder_(folder.empty() ? std::string(".") : folder), vertices_(vertices) {
#ifdef O_TMPFILE
  fd_ = ::open(folder_.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
#endif
  if (fd_ < 0) {  // no O_TMPFILE here (or on this file system): a named file, unlinked at once
    std::string name = (std::filesystem::path(folder_) / ".dtx-frames-XXXXXX").string();
    fd_ = ::mkstemp(name.data());
    if (fd_ < 0) throw WriteError(spill_error(folder_, "cannot create it"));
    ::unlink(name.c_str());
  }
}

FrameSpill::~FrameSpill() {
  if (fd_ >= 0) ::close(fd_);
}

void FrameSpill::append(const Points& frame) {
  if (frame.rows() != vertices_)
    throw WriteError(folder_ + ": a transferred frame has " + std::to_string(frame.rows()) + " vertices, not " +
                     std::to_string(vertices_));
  const std::size_t bytes = std::size_t(frame.size()) * sizeof(double);
  const char* p = reinterpret_cast<const char*>(frame.data());
  off_t at = off_t(frames_ * bytes);
  for (std::size_t done = 0; done < bytes;) {
    const ssize_t n = ::pwrite(fd_, p + done, bytes - done, at + off_t(done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw WriteError(spill_error(folder_, "cannot write frame " + std::to_string(frames_)));
    done += std::size_t(n);
  }
  ++frames_;
}

void FrameSpill::read(std::size_t first, std::vector<Points>& out) const {
  if (first + out.size() > frames_)
    throw WriteError(folder_ + ": frames " + std::to_string(first) + " to " + std::to_string(first + out.size()) +
                     " asked of " + std::to_string(frames_) + " spilled");
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i].resize(vertices_, 3);
    const std::size_t bytes = std::size_t(out[i].size()) * sizeof(double);
    char* p = reinterpret_cast<char*>(out[i].data());
    const off_t at = off_t((first + i) * bytes);
    for (std::size_t done = 0; done < bytes;) {
      const ssize_t n = ::pread(fd_, p + done, bytes - done, at + off_t(done));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) throw WriteError(spill_error(folder_, "cannot read frame " + std::to_string(first + i)));
      done += std::size_t(n);
    }
  }
}

}  // namespace dtx::detail
