#include "dtx/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>

#include "dtx/error.h"

namespace dtx {

namespace {

// Fixed-size registry of temporaries, readable from a signal handler.
constexpr int kMaxPending = 64;
constexpr int kMaxPath = 4096;
std::array<std::atomic<bool>, kMaxPending> g_used{};
std::array<std::array<char, kMaxPath>, kMaxPending> g_paths{};

int register_temp(const std::string& path) {
  if (path.size() + 1 > kMaxPath) return -1;
  for (int i = 0; i < kMaxPending; ++i) {
    bool expected = false;
    if (g_used[i].compare_exchange_strong(expected, true)) {
      std::memcpy(g_paths[i].data(), path.c_str(), path.size() + 1);
      return i;
    }
  }
  return -1;
}

void unregister_temp(const std::string& path) {
  for (int i = 0; i < kMaxPending; ++i)
    if (g_used[i].load() && path == g_paths[i].data()) g_used[i].store(false);
}

std::string temp_name(const std::string& path) {
  static std::atomic<unsigned> counter{0};
  std::random_device rd;
  std::ostringstream s;
  s << path << ".tmp-" << getpid() << "-" << counter++ << "-" << (rd() & 0xffff);
  return s.str();
}

}  // namespace

void remove_pending_temporaries() noexcept {
  for (int i = 0; i < kMaxPending; ++i)
    if (g_used[i].load()) ::unlink(g_paths[i].data());
}

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)), temp_(temp_name(path_)) {
  register_temp(temp_);
}

AtomicFile::~AtomicFile() {
  if (!committed_) ::unlink(temp_.c_str());
  unregister_temp(temp_);
}

void AtomicFile::commit() {
  const int fd = ::open(temp_.c_str(), O_RDONLY);
  if (fd < 0) throw WriteError(path_ + ": temporary file " + temp_ + " vanished: " + std::strerror(errno));
  ::fsync(fd);
  ::close(fd);
  if (::rename(temp_.c_str(), path_.c_str()) != 0)
    throw WriteError(path_ + ": cannot rename temporary file into place: " + std::strerror(errno));
  committed_ = true;
}

void write_file_atomic(const std::string& path, std::string_view bytes) {
  AtomicFile file(path);
  {
    std::ofstream out(file.temp_path(), std::ios::binary | std::ios::trunc);
    if (!out) throw WriteError(path + ": cannot create file: " + std::strerror(errno));
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) throw WriteError(path + ": write failed: " + std::strerror(errno));
  }
  file.commit();
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open file: " + std::strerror(errno));
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) throw InputError(path + ": is a directory");
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) throw InputError(path + ": read failed");
  return s.str();
}

}  // namespace dtx
