#pragma once
//! \file atomic_file.h
//! Writes a file through a temporary in the same folder and renames it into
//! place, so readers never see half a file and failures leave nothing behind.
//!
//! A path that is not a regular file is never renamed over: a character
//! device, FIFO or socket (`/dev/stdout`, `/dev/null`, a pipe) is written
//! directly; a symlink to a regular file is followed and its target replaced;
//! a folder or a dangling symlink is refused. Temporary names carry the
//! writing process's pid and host, so the next process writing into a folder
//! removes the temporaries of processes that died there (SIGKILL, power loss).

#include <initializer_list>
#include <string>
#include <string_view>
#include <vector>

namespace dtx {

//! Writes bytes to path atomically. \throw WriteError naming the path.
void write_file_atomic(const std::string& path, std::string_view bytes);

//! A temporary file beside `path`, removed on destruction unless commit()ed.
//! Temporary names are registered so a signal handler can remove them.
class AtomicFile {
 public:
  //! \throw WriteError when path is a folder or a dangling symlink
  explicit AtomicFile(std::string path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  //! Path to write to: a temporary, or the path itself when direct().
  const std::string& temp_path() const { return temp_; }
  const std::string& path() const { return path_; }
  //! True when path is a device, FIFO or socket, written in place.
  bool direct() const { return direct_; }
  //! fsyncs and renames the temporary onto path; inside an active
  //! OutputTransaction that captures path, hands it over to be renamed by
  //! OutputTransaction::commit(). \throw WriteError
  void commit();

 private:
  friend void commit_together(std::initializer_list<AtomicFile*> files);
  friend class OutputTransaction;
  std::string path_, dest_, temp_;
  bool direct_ = false;
  bool committed_ = false;
  bool handed_over_ = false;  // to an OutputTransaction, which removes or renames the temporary
};

//! Commits several files as one: every temporary is fsync'd, then renamed in
//! the given order; if a rename fails, the files already renamed get their
//! previous content back (or are removed if they did not exist), so a failed
//! .gltf never leaves a new .bin beside the old .gltf. \throw WriteError
void commit_together(std::initializer_list<AtomicFile*> files);

//! Defers the commits of a group of outputs (one batch job: glTF, .bin, OBJ
//! frames, fitted mesh, completion record) so that they land together or not
//! at all. While a Scope is active on a thread, AtomicFile::commit() of a path
//! the transaction captures (exactly, or inside a captured folder) only
//! fsyncs; commit() then renames everything in the order the files were
//! handed over. Destroyed without commit(), it removes the temporaries.
class OutputTransaction {
 public:
  OutputTransaction() = default;
  ~OutputTransaction();
  OutputTransaction(const OutputTransaction&) = delete;
  OutputTransaction& operator=(const OutputTransaction&) = delete;

  //! Captures a file path, or (folder = true) every file inside a folder.
  void capture(const std::string& path, bool folder = false);
  //! Whether a commit of `path` is deferred to this transaction.
  bool captures(const std::string& path) const;

  //! Activates a transaction on the calling thread for its lifetime.
  class Scope {
   public:
    explicit Scope(OutputTransaction& t);
    ~Scope();
    Scope(const Scope&) = delete;
    Scope& operator=(const Scope&) = delete;

   private:
    OutputTransaction* previous_;
  };

  struct Pending {
    std::string path, dest, temp;
  };
  //! Files handed over so far, in order.
  const std::vector<Pending>& pending() const { return pending_; }
  //! Renames every pending file in order, rolling back on failure, then
  //! removes the files scheduled by remove_stale_frames(). \throw WriteError
  void commit();

 private:
  friend class AtomicFile;
  friend void remove_stale_frames(const std::string&, const std::vector<std::string>&);
  std::vector<std::pair<std::string, bool>> captured_;
  std::vector<Pending> pending_;
  std::vector<std::string> removals_;  // after the renames, at commit
};

//! Removes, in `folder`, the files named like dtx's frame OBJs
//! (`frame_<digits>.obj`) whose names are not in `keep`: the frames an
//! earlier, longer run (or one with wider numbers) left there, which would
//! otherwise be read as part of this run's sequence. Other files are left
//! alone. Inside an active OutputTransaction that captures the folder, the
//! removal is deferred to its commit(), after the renames, so a job that fails
//! leaves the previous frames as they were. \throw WriteError
void remove_stale_frames(const std::string& folder, const std::vector<std::string>& keep);

//! Removes every registered temporary file; async-signal-safe.
void remove_pending_temporaries() noexcept;

//! Removes, in `folder`, the temporaries left by dead processes of this
//! host (names `*.tmp-<pid>-…`); done once per folder per process by every
//! AtomicFile. Returns the number removed.
int remove_stale_temporaries(const std::string& folder);

//! Reads a whole file. \throw InputError naming the path.
std::string read_file(const std::string& path);

}  // namespace dtx
