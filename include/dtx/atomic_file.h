#pragma once
//! \file atomic_file.h
//! Writes a file through a temporary in the same folder and renames it into
//! place, so readers never see half a file and failures leave nothing behind.

#include <string>
#include <string_view>

namespace dtx {

//! Writes bytes to path atomically. \throw WriteError naming the path.
void write_file_atomic(const std::string& path, std::string_view bytes);

//! A temporary file beside `path`, removed on destruction unless commit()ed.
//! Temporary names are registered so a signal handler can remove them.
class AtomicFile {
 public:
  explicit AtomicFile(std::string path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  //! Path of the temporary file to write to.
  const std::string& temp_path() const { return temp_; }
  const std::string& path() const { return path_; }
  //! fsyncs and renames the temporary onto path. \throw WriteError
  void commit();

 private:
  std::string path_, temp_;
  bool committed_ = false;
};

//! Removes every registered temporary file; async-signal-safe.
void remove_pending_temporaries() noexcept;

//! Reads a whole file. \throw InputError naming the path.
std::string read_file(const std::string& path);

}  // namespace dtx
