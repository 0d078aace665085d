#include "dtx/scratch_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <ostream>
#include <vector>

#include "dtx/error.h"

namespace dtx::detail {

namespace {

[[noreturn]] void fail(const ScratchFile& f, const std::string& what) {
  throw WriteError(f.name() + ": " + what + ": " + std::strerror(errno));
}

}  // namespace

ScratchFile::ScratchFile(std::string folder, std::string what)
    : folder_(folder.empty() ? std::string(".") : std::move(folder)), what_(std::move(what)) {
#ifdef O_TMPFILE
  fd_ = ::open(folder_.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
#endif
  if (fd_ < 0) {  // no O_TMPFILE here (or on this file system): a named file, unlinked at once
    std::string path = (std::filesystem::path(folder_) / ".dtx-scratch-XXXXXX").string();
    fd_ = ::mkostemp(path.data(), O_CLOEXEC);
    if (fd_ < 0) fail(*this, "cannot create it");
    ::unlink(path.c_str());
  }
}

ScratchFile::~ScratchFile() {
  if (fd_ >= 0) ::close(fd_);
}

void ScratchFile::append(const void* bytes, std::size_t n) {
  const char* p = static_cast<const char*>(bytes);
  for (std::size_t done = 0; done < n;) {
    const ssize_t k = ::pwrite(fd_, p + done, n - done, off_t(size_ + done));
    if (k < 0 && errno == EINTR) continue;
    if (k <= 0) {
      if (k == 0) errno = ENOSPC;
      fail(*this, "cannot write " + std::to_string(n) + " bytes at " + std::to_string(size_));
    }
    done += std::size_t(k);
  }
  size_ += n;
}

void ScratchFile::read(std::size_t offset, void* out, std::size_t n) const {
  if (offset > size_ || n > size_ - offset) {
    errno = EINVAL;
    fail(*this, "bytes " + std::to_string(offset) + " to " + std::to_string(offset + n) + " asked of " +
                    std::to_string(size_));
  }
  char* p = static_cast<char*>(out);
  for (std::size_t done = 0; done < n;) {
    const ssize_t k = ::pread(fd_, p + done, n - done, off_t(offset + done));
    if (k < 0 && errno == EINTR) continue;
    if (k <= 0) {
      if (k == 0) errno = EIO;  // shorter than what was written to it
      fail(*this, "cannot read " + std::to_string(n) + " bytes at " + std::to_string(offset));
    }
    done += std::size_t(k);
  }
}

void ScratchFile::copy_to(std::ostream& out) const {
  std::vector<char> chunk(std::min<std::size_t>(size_, std::size_t(4) << 20));
  for (std::size_t at = 0; at < size_ && out;) {
    const std::size_t n = std::min(chunk.size(), size_ - at);
    read(at, chunk.data(), n);
    out.write(chunk.data(), std::streamsize(n));
    at += n;
  }
}

}  // namespace dtx::detail
