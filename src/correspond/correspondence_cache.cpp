#include "json_unique.h"
#include "dtx/correspondence_cache.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <bit>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <optional>
#include <thread>

#include <nlohmann/json.hpp>

#include "dtx/atomic_file.h"
#include "dtx/error.h"
#include "dtx/hash.h"
#include "dtx/version.h"

namespace dtx {

static_assert(std::endian::native == std::endian::little, "correspondence files are little-endian");

namespace {

constexpr const char* kMagic = "dtx-correspondence";
constexpr int kVersion = 1;
// Bumped whenever the fitting or matching algorithm changes its output.
constexpr int kAlgorithmRevision = 1;

using Clock = std::chrono::steady_clock;

std::string fmt_seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f s", s);
  return buf;
}

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

using json = nlohmann::json;

const json& field(const json& j, const char* name, const std::string& path) {
  if (!j.is_object() || !j.contains(name)) throw InputError(path + ": corrupted correspondence header: missing \"" + name + "\"");
  return j.at(name);
}
std::string str_field(const json& j, const char* name, const std::string& path) {
  const json& v = field(j, name, path);
  if (!v.is_string()) throw InputError(path + ": corrupted correspondence header: \"" + name + "\" is not a string");
  return v.get<std::string>();
}
long long int_field(const json& j, const char* name, const std::string& path) {
  const json& v = field(j, name, path);
  if (!v.is_number_integer() || v.get<long long>() < 0)
    throw InputError(path + ": corrupted correspondence header: \"" + name + "\" is not a non-negative integer");
  return v.get<long long>();
}
double num_field(const json& j, const char* name, const std::string& path) {
  const json& v = field(j, name, path);
  if (!v.is_number()) throw InputError(path + ": corrupted correspondence header: \"" + name + "\" is not a number");
  return v.get<double>();
}

}  // namespace

std::string parameters_json(const CorrespondOptions& o) {
  std::string s = "{\"algorithm\":" + std::to_string(kAlgorithmRevision) + ",\"w_smooth\":" + fmt(o.w_smooth) +
                  ",\"w_identity\":" + fmt(o.w_identity) + ",\"w_closest\":[";
  for (std::size_t i = 0; i < o.w_closest.size(); ++i) s += (i ? "," : "") + fmt(o.w_closest[i]);
  s += "],\"threshold\":" + fmt(o.threshold) + "}";
  return s;
}

CorrespondenceKey correspondence_key(const TriMesh& source, const TriMesh& target, const std::vector<Marker>& markers,
                                     const CorrespondOptions& options) {
  CorrespondenceKey k;
  k.source_mesh = hash_mesh(source);
  k.target_mesh = hash_mesh(target);
  k.markers = hash_markers(markers);
  k.parameters_text = parameters_json(options);
  k.parameters = hash_bytes(k.parameters_text);
  k.source_vertices = static_cast<int>(source.V.rows());
  k.source_triangles = static_cast<int>(source.F.rows());
  k.target_vertices = static_cast<int>(target.V.rows());
  k.target_triangles = static_cast<int>(target.F.rows());
  k.marker_count = static_cast<int>(markers.size());
  return k;
}

std::string cache_key(const CorrespondenceKey& key) {
  Hasher h;
  h.update(key.source_mesh).update("|").update(key.target_mesh).update("|").update(key.markers).update("|").update(
      key.parameters);
  return "corr-" + h.hex() + ".dtxcorr";
}

// Layout: "dtx-correspondence <xxh3-128 of the header line>\n", the header
// (one line of JSON) and "\n", then the payload: int32le (source, target)
// per pair, then float64le (x, y, z) per fitted source vertex.
void write_correspondence(const std::string& path, const CorrespondResult& result, const CorrespondenceKey& key) {
  const std::size_t np = result.pairs.size(), nv = static_cast<std::size_t>(result.fitted.rows());
  std::string payload(np * 8 + nv * 24, '\0');
  char* p = payload.data();
  for (const TrianglePair& tp : result.pairs) {
    const int32_t v[2] = {tp.source, tp.target};
    std::memcpy(p, v, 8);
    p += 8;
  }
  for (std::size_t i = 0; i < nv; ++i) {
    const double v[3] = {result.fitted(i, 0), result.fitted(i, 1), result.fitted(i, 2)};
    std::memcpy(p, v, 24);
    p += 24;
  }
  const auto& r = result.report;
  json params;
  try {
    params = json::parse(key.parameters_text.empty() ? std::string("{}") : key.parameters_text);
  } catch (const json::exception&) {
    params = key.parameters_text;
  }
  const json h = {
      {"format", kMagic},
      {"version", kVersion},
      {"dtx_version", version()},
      {"source_mesh", {{"hash", key.source_mesh}, {"vertices", key.source_vertices}, {"triangles", key.source_triangles}}},
      {"target_mesh", {{"hash", key.target_mesh}, {"vertices", key.target_vertices}, {"triangles", key.target_triangles}}},
      {"markers", {{"hash", key.markers}, {"count", key.marker_count}}},
      {"parameters", {{"hash", key.parameters}, {"values", params}}},
      {"pairs", np},
      {"fitted_vertices", nv},
      {"payload", {{"bytes", payload.size()}, {"xxh3_128", hash_bytes(payload)}}},
      {"report",
       {{"mean_distance", r.mean_distance},
        {"max_distance", r.max_distance},
        {"source_unmatched", r.source_unmatched},
        {"target_fallback", r.target_fallback},
        {"flipped_triangles", r.flipped_triangles},
        {"threshold", r.threshold},
        {"prealign_scale", r.prealign_scale}}},
  };
  const std::string header = h.dump();
  std::string bytes = std::string(kMagic) + " " + hash_bytes(header) + "\n" + header + "\n";
  bytes += payload;
  write_file_atomic(path, bytes);
}

CorrespondResult read_correspondence_unchecked(const std::string& path, CorrespondenceKey* key) {
  const std::string bytes = read_file(path);
  const std::string magic = std::string(kMagic) + " ";
  if (bytes.compare(0, magic.size(), magic) != 0)
    throw InputError(path + ": not a dtx correspondence file (no \"" + kMagic + "\" signature)");
  const std::size_t eol1 = bytes.find('\n');
  if (eol1 == std::string::npos || eol1 != magic.size() + 32)
    throw InputError(path + ": truncated or corrupted correspondence file (signature line)");
  const std::string header_hash = bytes.substr(magic.size(), 32);
  const std::size_t eol2 = bytes.find('\n', eol1 + 1);
  if (eol2 == std::string::npos) throw InputError(path + ": truncated correspondence file (header incomplete)");
  const std::string header = bytes.substr(eol1 + 1, eol2 - eol1 - 1);
  if (hash_bytes(header) != header_hash) throw InputError(path + ": corrupted correspondence file (header checksum mismatch)");
  json h;
  try {
    h = detail::parse_json_unique(header, path);
  } catch (const json::exception& e) {
    throw InputError(path + ": corrupted correspondence header: " + e.what());
  }
  if (str_field(h, "format", path) != kMagic) throw InputError(path + ": not a dtx correspondence file");
  if (int_field(h, "version", path) != kVersion)
    throw InputError(path + ": correspondence format version " + std::to_string(int_field(h, "version", path)) +
                     " is not supported (this dtx reads " + std::to_string(kVersion) + ")");
  const long long np = int_field(h, "pairs", path), nv = int_field(h, "fitted_vertices", path);
  const json& pl = field(h, "payload", path);
  const long long nbytes = int_field(pl, "bytes", path);
  if (np > (1LL << 40) || nv > (1LL << 40) || nbytes != np * 8 + nv * 24)
    throw InputError(path + ": corrupted correspondence header (payload size does not match the counts)");
  const std::size_t have = bytes.size() - (eol2 + 1);
  if (have < static_cast<std::size_t>(nbytes))
    throw InputError(path + ": truncated correspondence file (payload has " + std::to_string(have) + " of " +
                     std::to_string(nbytes) + " bytes)");
  if (have > static_cast<std::size_t>(nbytes))
    throw InputError(path + ": corrupted correspondence file (" + std::to_string(have - nbytes) +
                     " unexpected bytes after the payload)");
  const std::string_view payload(bytes.data() + eol2 + 1, static_cast<std::size_t>(nbytes));
  if (hash_bytes(payload) != str_field(pl, "xxh3_128", path))
    throw InputError(path + ": corrupted correspondence file (payload checksum mismatch)");

  CorrespondenceKey k;
  const json& sm = field(h, "source_mesh", path);
  const json& tm = field(h, "target_mesh", path);
  const json& mk = field(h, "markers", path);
  const json& pa = field(h, "parameters", path);
  k.source_mesh = str_field(sm, "hash", path);
  k.source_vertices = static_cast<int>(int_field(sm, "vertices", path));
  k.source_triangles = static_cast<int>(int_field(sm, "triangles", path));
  k.target_mesh = str_field(tm, "hash", path);
  k.target_vertices = static_cast<int>(int_field(tm, "vertices", path));
  k.target_triangles = static_cast<int>(int_field(tm, "triangles", path));
  k.markers = str_field(mk, "hash", path);
  k.marker_count = static_cast<int>(int_field(mk, "count", path));
  k.parameters = str_field(pa, "hash", path);
  if (pa.contains("values")) k.parameters_text = pa["values"].dump();

  CorrespondResult r;
  r.pairs.resize(static_cast<std::size_t>(np));
  const char* p = payload.data();
  for (auto& tp : r.pairs) {
    int32_t v[2];
    std::memcpy(v, p, 8);
    p += 8;
    if (v[0] < 0 || v[0] >= k.source_triangles || v[1] < 0 || v[1] >= k.target_triangles)
      throw InputError(path + ": corrupted correspondence file (triangle pair out of range)");
    tp = {v[0], v[1]};
  }
  r.fitted.resize(static_cast<Eigen::Index>(nv), 3);
  for (long long i = 0; i < nv; ++i) {
    double v[3];
    std::memcpy(v, p, 24);
    p += 24;
    r.fitted.row(i) << v[0], v[1], v[2];
  }
  const json& rep = field(h, "report", path);
  r.report.mean_distance = num_field(rep, "mean_distance", path);
  r.report.max_distance = num_field(rep, "max_distance", path);
  r.report.source_unmatched = static_cast<int>(int_field(rep, "source_unmatched", path));
  r.report.target_fallback = static_cast<int>(int_field(rep, "target_fallback", path));
  r.report.flipped_triangles = static_cast<int>(int_field(rep, "flipped_triangles", path));
  r.report.threshold = num_field(rep, "threshold", path);
  r.report.prealign_scale = num_field(rep, "prealign_scale", path);
  r.report.pairs = static_cast<long>(np);
  r.report.markers = k.marker_count;
  r.report.from_cache = true;
  if (key) *key = std::move(k);
  return r;
}

CorrespondResult read_correspondence(const std::string& path, const CorrespondenceKey& expected) {
  const auto t0 = Clock::now();
  CorrespondenceKey got;
  CorrespondResult r = read_correspondence_unchecked(path, &got);
  auto differs = [&](const char* what, const std::string& have, const std::string& want) {
    if (have != want)
      throw CorrespondenceError(path + ": made for a different " + what + " (file records " + have + ", this run has " +
                                want + "); recompute the correspondence or remove the file");
  };
  differs("source mesh", got.source_mesh, expected.source_mesh);
  differs("target mesh", got.target_mesh, expected.target_mesh);
  differs("markers", got.markers, expected.markers);
  differs("parameters", got.parameters, expected.parameters);
  if (got.source_triangles != expected.source_triangles || got.target_triangles != expected.target_triangles ||
      (r.fitted.rows() != 0 && r.fitted.rows() != expected.source_vertices))
    throw InputError(path + ": corrupted correspondence file (mesh sizes do not match the recorded hashes)");
  r.report.cache_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return r;
}

void write_correspondence(const std::string& path, const CorrespondResult& result, const TriMesh& source,
                          const TriMesh& target, const std::vector<Marker>& markers, const CorrespondOptions& options) {
  write_correspondence(path, result, correspondence_key(source, target, markers, options));
}

CorrespondResult load_correspondence(const std::string& path, const TriMesh& source, const TriMesh& target) {
  const auto t0 = Clock::now();
  CorrespondenceKey got;
  CorrespondResult r = read_correspondence_unchecked(path, &got);
  if (got.source_mesh != hash_mesh(source))
    throw CorrespondenceError(path + ": made for a different source mesh (file records " + got.source_mesh +
                              ", this run has " + hash_mesh(source) + ")");
  if (got.target_mesh != hash_mesh(target))
    throw CorrespondenceError(path + ": made for a different target mesh (file records " + got.target_mesh +
                              ", this run has " + hash_mesh(target) + ")");
  if (got.source_triangles != source.F.rows() || got.target_triangles != target.F.rows() ||
      (r.fitted.rows() != 0 && r.fitted.rows() != source.V.rows()))
    throw InputError(path + ": corrupted correspondence file (mesh sizes do not match the recorded hashes)");
  r.report.cache_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return r;
}

namespace {

std::string host_name() {
  char buf[256] = {};
  if (::gethostname(buf, sizeof buf - 1) != 0) return "unknown-host";
  return buf;
}

std::string read_holder(int fd) {
  char buf[300] = {};
  const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
  std::string s = n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : "";
  while (!s.empty() && (s.back() == '\n' || s.back() == '\0')) s.pop_back();
  return s;
}

}  // namespace

CacheLock::CacheLock(const std::string& entry_path, double timeout_seconds,
                     const std::function<void(const std::string&)>& on_wait)
    : path_(entry_path + ".lock") {
  const auto t0 = Clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  bool announced = false;
  int delay_ms = 20;
  for (;;) {
    const int fd = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0666);
    if (fd < 0) throw WriteError(path_ + ": cannot create the cache lock file: " + std::strerror(errno));
    if (::flock(fd, LOCK_EX | LOCK_NB) == 0) {
      // The previous holder may have removed the file between our open and our
      // lock: then we hold a lock nobody else can see; start again.
      struct stat have {}, now {};
      if (::fstat(fd, &have) == 0 && ::stat(path_.c_str(), &now) == 0 && have.st_ino == now.st_ino &&
          have.st_dev == now.st_dev) {
        const std::string me = host_name() + " " + std::to_string(::getpid()) + "\n";
        if (::ftruncate(fd, 0) == 0 && ::pwrite(fd, me.data(), me.size(), 0) < 0) {
          // the holder note is only for people; the lock itself is what counts
        }
        fd_ = fd;
        waited_ = elapsed();
        return;
      }
      ::close(fd);
      continue;
    }
    const int err = errno;
    if (err != EWOULDBLOCK && err != EINTR) {  // ENOLCK, EOPNOTSUPP, EINVAL: no locks on this file system
      ::close(fd);
      unsupported_ = true;
      waited_ = elapsed();
      return;
    }
    if (!announced && err == EWOULDBLOCK) {
      announced = true;
      if (on_wait) on_wait(read_holder(fd));
    }
    ::close(fd);
    if (elapsed() >= timeout_seconds) {
      waited_ = elapsed();
      return;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    delay_ms = std::min(delay_ms * 2, 250);
  }
}

CacheLock::~CacheLock() {
  if (fd_ < 0) return;
  ::unlink(path_.c_str());  // while still holding it: see the class comment
  ::close(fd_);              // releases the lock
}

double cache_lock_timeout() {
  if (const char* v = std::getenv("DTX_CACHE_LOCK_TIMEOUT")) {
    char* end = nullptr;
    const double t = std::strtod(v, &end);
    if (end != v && *end == '\0' && t >= 0) return t;
  }
  return 3600;
}

CorrespondResult load_or_compute(const std::string& cache_dir, const TriMesh& source, const TriMesh& target,
                                 const std::vector<Marker>& markers, const CorrespondOptions& options,
                                 Diagnostics* diag) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(cache_dir, ec);
  if (ec) throw WriteError(cache_dir + ": cannot create the correspondence cache folder: " + ec.message());
  const CorrespondenceKey key = correspondence_key(source, target, markers, options);
  const std::string path = (fs::path(cache_dir) / cache_key(key)).string();
  auto try_read = [&](bool warn) -> std::optional<CorrespondResult> {
    if (!fs::exists(path, ec)) return std::nullopt;
    try {
      return read_correspondence(path, key);
    } catch (const Error& e) {
      if (diag && warn) diag->warn(std::string(e.what()) + "; recomputing it");
      return std::nullopt;
    }
  };
  if (auto r = try_read(false)) return std::move(*r);

  // Someone must compute it: take the entry's lock, so that only one does.
  const double timeout = cache_lock_timeout();
  std::string holder;
  std::optional<CacheLock> lock;
  try {
    lock.emplace(path, timeout, [&](const std::string& h) {
      holder = h.empty() ? "another process" : h;
      if (diag)
        diag->warn("waiting for " + holder + " computing " + path + " (lock " + path + ".lock, up to " +
                   fmt_seconds(timeout) + ")");
    });
  } catch (const WriteError& e) {  // e.g. a read-only cache folder: compute, as without a cache
    if (diag) diag->warn(std::string(e.what()) + "; computing " + path + " without the lock");
  }
  if (lock && lock->held()) {
    // Written meanwhile by the process we waited for (or between our first look and the lock)?
    if (auto r = try_read(true)) return std::move(*r);
    if (!holder.empty() && diag)
      diag->warn("after " + fmt_seconds(lock->waited_seconds()) + ", " + holder + " released " + path +
                 ".lock without writing " + path + " (it died or failed); computing it here");
  } else if (lock && diag) {
    if (lock->unsupported())
      diag->warn(lock->path() + ": the file system does not support locks; other processes may compute " + path +
                 " at the same time");
    else
      diag->warn("gave up after " + fmt_seconds(lock->waited_seconds()) + " waiting for " + holder + " computing " +
                 path + " (DTX_CACHE_LOCK_TIMEOUT); computing it here too");
  }
  CorrespondResult r = correspond(source, target, markers, options, diag);
  try {
    write_correspondence(path, r, key);
  } catch (const WriteError& e) {
    if (diag) diag->warn(std::string(e.what()) + " (correspondence not cached)");
  }
  return r;
}

}  // namespace dtx
