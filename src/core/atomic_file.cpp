#include "dtx/atomic_file.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <random>
#include <set>
#include <sstream>

#include "dtx/error.h"

namespace dtx {

namespace fs = std::filesystem;

namespace {

// Fixed-size registry of temporaries, readable from a signal handler. Large
// enough for a transaction holding every OBJ frame of a long clip; a path
// that does not fit is still cleaned by the next run (remove_stale_temporaries).
constexpr int kMaxPending = 4096;
constexpr int kMaxPath = 1024;
std::array<std::atomic<bool>, kMaxPending> g_used{};
std::array<std::array<char, kMaxPath>, kMaxPending> g_paths{};

void register_temp(const std::string& path) {
  if (path.size() + 1 > kMaxPath) return;
  for (int i = 0; i < kMaxPending; ++i) {
    bool expected = false;
    if (g_used[i].compare_exchange_strong(expected, true)) {
      std::memcpy(g_paths[i].data(), path.c_str(), path.size() + 1);
      return;
    }
  }
}

void unregister_temp(const std::string& path) {
  for (int i = 0; i < kMaxPending; ++i)
    if (g_used[i].load() && path == g_paths[i].data()) {
      g_used[i].store(false);
      return;
    }
}

// Eight hex digits naming this host, so a folder shared over NFS by several
// hosts is cleaned only of this host's dead processes.
const std::string& host_tag() {
  static const std::string tag = [] {
    char name[256] = {};
    ::gethostname(name, sizeof name - 1);
    std::uint32_t h = 2166136261u;
    for (const char* c = name; *c; ++c) h = (h ^ std::uint8_t(*c)) * 16777619u;
    char out[9];
    std::snprintf(out, sizeof out, "%08x", h);
    return std::string(out);
  }();
  return tag;
}

std::string temp_name(const std::string& path) {
  static std::atomic<unsigned> counter{0};
  std::random_device rd;
  std::ostringstream s;
  s << path << ".tmp-" << getpid() << "-" << host_tag() << "-" << counter++ << "-" << (rd() & 0xffff);
  return s.str();
}

void clean_folder_once(const fs::path& folder) {
  static std::mutex m;
  static std::set<std::string> done;
  const std::string key = folder.empty() ? "." : folder.string();
  {
    std::lock_guard lock(m);
    if (!done.insert(key).second) return;
  }
  remove_stale_temporaries(key);
}

void fsync_file(const std::string& temp, const std::string& path) {
  const int fd = ::open(temp.c_str(), O_RDONLY);
  if (fd < 0) throw WriteError(path + ": temporary file " + temp + " vanished: " + std::strerror(errno));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0 && err != EINVAL && err != EROFS)
    throw WriteError(path + ": cannot flush to disk: " + std::strerror(err));
}

bool is_regular(const std::string& p) {
  struct stat st {};
  return ::lstat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

thread_local OutputTransaction* t_active = nullptr;

// Renames temporaries in order; on a failure, puts back what was renamed.
void rename_all(const std::vector<OutputTransaction::Pending>& items) {
  for (const auto& it : items) fsync_file(it.temp, it.path);
  std::vector<std::string> backups(items.size());
  for (std::size_t i = 0; items.size() > 1 && i < items.size(); ++i)
    if (is_regular(items[i].dest)) {
      const std::string bak = items[i].temp + "-bak";
      if (::link(items[i].dest.c_str(), bak.c_str()) == 0) {
        backups[i] = bak;
        register_temp(bak);
      }
    }
  auto drop_backups = [&] {
    for (const std::string& b : backups)
      if (!b.empty()) ::unlink(b.c_str()), unregister_temp(b);
  };
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (::rename(items[i].temp.c_str(), items[i].dest.c_str()) == 0) continue;
    const std::string why = std::strerror(errno);
    for (std::size_t j = 0; j < i; ++j) {
      if (!backups[j].empty())
        ::rename(backups[j].c_str(), items[j].dest.c_str()), unregister_temp(backups[j]), backups[j].clear();
      else
        ::unlink(items[j].dest.c_str());
    }
    for (std::size_t j = i; j < items.size(); ++j) ::unlink(items[j].temp.c_str());
    drop_backups();
    throw WriteError(items[i].path + ": cannot rename temporary file into place: " + why +
                     (i > 0 ? " (the outputs renamed before it were put back)" : ""));
  }
  drop_backups();
}

std::string absolute_normal(const std::string& p) {
  std::error_code ec;
  fs::path a = fs::absolute(p, ec);
  if (ec) a = p;
  return a.lexically_normal().string();
}

}  // namespace

void remove_pending_temporaries() noexcept {
  for (int i = 0; i < kMaxPending; ++i)
    if (g_used[i].load()) ::unlink(g_paths[i].data());
}

int remove_stale_temporaries(const std::string& folder) {
  std::error_code ec;
  int removed = 0;
  for (fs::directory_iterator it(folder.empty() ? "." : folder, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    const std::size_t at = name.rfind(".tmp-");
    if (at == std::string::npos) continue;
    // <name>.tmp-<pid>-<host>-<n>-<r>[-bak], or the older <name>.tmp-<pid>-<n>-<r>
    std::vector<std::string> f;
    std::stringstream ss(name.substr(at + 5));
    for (std::string part; std::getline(ss, part, '-');) f.push_back(part);
    auto digits = [](const std::string& s) {
      return !s.empty() && s.size() < 10 && s.find_first_not_of("0123456789") == std::string::npos;
    };
    if (f.size() < 3 || !digits(f[0])) continue;
    const bool tagged = f.size() >= 4 && f[1].size() == 8 && f[1].find_first_not_of("0123456789abcdef") == std::string::npos;
    if (tagged && f[1] != host_tag()) continue;  // another host's process: cannot tell whether it lives
    if (!tagged && !(f.size() == 3 && digits(f[1]) && digits(f[2]))) continue;
    const long pid = std::stol(f[0]);
    if (pid <= 0 || pid == long(::getpid())) continue;
    if (::kill(pid_t(pid), 0) == 0 || errno != ESRCH) continue;  // alive (or not ours to signal)
    if (!it->is_regular_file(ec)) continue;
    if (::unlink(it->path().c_str()) == 0) ++removed;
  }
  return removed;
}

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)), dest_(path_) {
  struct stat st {};
  if (::lstat(path_.c_str(), &st) == 0 && S_ISLNK(st.st_mode)) {
    if (::stat(path_.c_str(), &st) != 0)
      throw WriteError(path_ + ": is a symlink to nothing (" + std::strerror(errno) + "); refusing to replace it");
    if (!S_ISREG(st.st_mode)) {  // e.g. /dev/stdout -> /proc/self/fd/1 -> a pipe: no path to resolve to
      if (S_ISDIR(st.st_mode)) throw WriteError(path_ + ": is a folder");
      direct_ = true;
      temp_ = dest_;
      return;
    }
    std::error_code ec;
    const fs::path target = fs::canonical(path_, ec);
    if (ec) throw WriteError(path_ + ": cannot resolve its symlink (" + ec.message() + "); refusing to replace it");
    dest_ = target.string();
  }
  if (::stat(dest_.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) throw WriteError(path_ + ": is a folder");
    if (S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode) || S_ISSOCK(st.st_mode)) {
      direct_ = true;  // written in place, never renamed over
      temp_ = dest_;
      return;
    }
    if (!S_ISREG(st.st_mode)) throw WriteError(path_ + ": is not a regular file; refusing to replace it");
  }
  clean_folder_once(fs::path(dest_).parent_path());
  temp_ = temp_name(dest_);
  register_temp(temp_);
}

AtomicFile::~AtomicFile() {
  if (direct_) return;
  if (!committed_) ::unlink(temp_.c_str());
  if (!handed_over_) unregister_temp(temp_);
}

void AtomicFile::commit() {
  if (direct_) {
    committed_ = true;
    return;
  }
  if (t_active && t_active->captures(path_)) {
    fsync_file(temp_, path_);
    t_active->pending_.push_back({path_, dest_, temp_});
    committed_ = handed_over_ = true;  // the transaction owns the temporary (still registered) from now on
    return;
  }
  rename_all({{path_, dest_, temp_}});
  committed_ = true;
}

void commit_together(std::initializer_list<AtomicFile*> files) {
  std::vector<OutputTransaction::Pending> items;
  for (AtomicFile* f : files) {
    if (f->direct_) continue;
    if (t_active && t_active->captures(f->path_)) {
      f->commit();
      continue;
    }
    items.push_back({f->path_, f->dest_, f->temp_});
  }
  rename_all(items);
  for (AtomicFile* f : files) f->committed_ = true;
}

OutputTransaction::~OutputTransaction() {
  for (const Pending& p : pending_) {
    ::unlink(p.temp.c_str());
    unregister_temp(p.temp);
  }
}

void OutputTransaction::capture(const std::string& path, bool folder) {
  captured_.emplace_back(absolute_normal(path), folder);
}

bool OutputTransaction::captures(const std::string& path) const {
  const std::string p = absolute_normal(path);
  for (const auto& [c, folder] : captured_) {
    if (!folder && p == c) return true;
    if (folder && p.size() > c.size() + 1 && p.compare(0, c.size(), c) == 0 && p[c.size()] == '/') return true;
  }
  return false;
}

OutputTransaction::Scope::Scope(OutputTransaction& t) : previous_(t_active) { t_active = &t; }
OutputTransaction::Scope::~Scope() { t_active = previous_; }

void OutputTransaction::commit() {
  std::vector<Pending> items = std::move(pending_);
  pending_.clear();
  rename_all(items);
  for (const Pending& p : items) unregister_temp(p.temp);
  std::vector<std::string> removals = std::move(removals_);
  removals_.clear();
  for (const std::string& r : removals)
    if (::unlink(r.c_str()) != 0 && errno != ENOENT)
      throw WriteError(r + ": cannot remove a stale frame of an earlier run: " + std::strerror(errno));
}

namespace {

bool frame_file_name(const std::string& n) {
  constexpr std::string_view head = "frame_", tail = ".obj";
  if (n.size() <= head.size() + tail.size() || n.compare(0, head.size(), head) != 0 ||
      n.compare(n.size() - tail.size(), tail.size(), tail) != 0)
    return false;
  for (std::size_t i = head.size(); i < n.size() - tail.size(); ++i)
    if (n[i] < '0' || n[i] > '9') return false;
  return true;
}

}  // namespace

void remove_stale_frames(const std::string& folder, const std::vector<std::string>& keep) {
  const std::set<std::string> kept(keep.begin(), keep.end());
  std::vector<std::string> stale;
  std::error_code ec;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    std::error_code sec;
    if (!frame_file_name(name) || kept.count(name) || !it->is_regular_file(sec)) continue;
    stale.push_back(it->path().string());
  }
  if (ec) throw WriteError(folder + ": cannot list the frames folder: " + ec.message());
  if (t_active && t_active->captures((fs::path(folder) / "frame_0.obj").string())) {
    for (std::string& s : stale) t_active->removals_.push_back(std::move(s));
    return;
  }
  for (const std::string& s : stale)
    if (::unlink(s.c_str()) != 0 && errno != ENOENT)
      throw WriteError(s + ": cannot remove a stale frame of an earlier run: " + std::strerror(errno));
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
