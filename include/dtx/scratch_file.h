#pragma once
//! \file scratch_file.h
//! An unnamed temporary file for data too large to hold in memory (the
//! transferred frames of a long clip, the binary buffer of a large glTF):
//! written and read back with pwrite()/pread(), so its pages are the kernel's
//! cache, not the process's resident memory. Nothing is left behind whatever
//! ends the process. Namespace detail: a helper, not a stable API.

#include <cstddef>
#include <iosfwd>
#include <string>

namespace dtx::detail {

class ScratchFile {
 public:
  //! An unnamed file in folder (O_TMPFILE, else created and unlinked at once);
  //! `what` says what it holds, in error messages. \throw WriteError
  ScratchFile(std::string folder, std::string what);
  ~ScratchFile();
  ScratchFile(const ScratchFile&) = delete;
  ScratchFile& operator=(const ScratchFile&) = delete;

  //! Appends n bytes. \throw WriteError (e.g. the disk is full)
  void append(const void* bytes, std::size_t n);
  //! n bytes at offset (within size()) into out. \throw WriteError
  void read(std::size_t offset, void* out, std::size_t n) const;
  //! Bytes appended so far.
  std::size_t size() const { return size_; }
  //! Copies every byte to out, a chunk at a time. \throw WriteError when the
  //! scratch file cannot be read (out's own failures are left in its state)
  void copy_to(std::ostream& out) const;
  //! "folder: what", for messages.
  std::string name() const { return folder_ + ": " + what_; }

 private:
  std::string folder_, what_;
  int fd_ = -1;
  std::size_t size_ = 0;
};

}  // namespace dtx::detail
