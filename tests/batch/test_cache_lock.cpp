// The correspondence cache lock (dtx::CacheLock, flock(2) on "<entry>.lock"):
// exclusive across processes, and a killed holder never blocks the others.

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <future>
#include <thread>

#include "common/cli_test.h"
#include "dtx/correspondence_cache.h"

using Clock = std::chrono::steady_clock;

namespace {

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// A child process that takes the lock on entry and holds it until killed
// (by the test, by Holder's destructor if the test fails, or with its parent).
pid_t fork_holder(const std::string& entry) {
  int ready[2];
  REQUIRE(::pipe(ready) == 0);
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    ::close(ready[0]);
    char c = 'n';
    try {
      dtx::CacheLock lock(entry, 0);
      c = lock.held() ? 'y' : 'n';
      [[maybe_unused]] auto n = ::write(ready[1], &c, 1);
      for (;;) ::pause();
    } catch (...) {
    }
    [[maybe_unused]] auto n = ::write(ready[1], &c, 1);
    ::_exit(1);
  }
  ::close(ready[1]);
  char c = 0;
  REQUIRE(::read(ready[0], &c, 1) == 1);
  ::close(ready[0]);
  REQUIRE(c == 'y');
  return pid;
}

// A retarget of the samples with --markers and --cache-dir, the name of its
// cache entry (from a first run into dir/c0, whose output is dir/ref.glb),
// and the empty cache folder dir/c1 the tests then lock that entry in.
struct Entry {
  std::string args;  // " -q retarget SOURCE TARGET --markers M"
  std::string name;  // "corr-....dtxcorr"
  fs::path cache;    // dir/c1
};

Entry held_entry(const fs::path& dir) {
  Entry e;
  e.args = " -q retarget " + quote(kSamples + "source.gltf") + " " + quote(kSamples + "target.gltf") + " --markers " +
           quote(kSamples + "markers.json");
  const auto first = run(dtx::test::dtx_exe() + e.args + " --cache-dir " + quote((dir / "c0").string()) + " -o " +
                         quote((dir / "ref.glb").string()));
  REQUIRE(first.code == 0);
  for (const auto& f : fs::directory_iterator(dir / "c0")) e.name = f.path().filename().string();
  REQUIRE(e.name.rfind("corr-", 0) == 0);
  e.cache = dir / "c1";
  fs::create_directories(e.cache);
  return e;
}

void kill_and_reap(pid_t& pid) {
  REQUIRE(pid > 0);
  REQUIRE(::kill(pid, SIGKILL) == 0);
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  pid = 0;
  REQUIRE(WIFSIGNALED(status));
}

// Kills the holder when a failed REQUIRE leaves the test early.
struct Holder {
  pid_t pid;
  explicit Holder(const std::string& entry) : pid(fork_holder(entry)) {}
  ~Holder() {
    if (pid > 0) ::kill(pid, SIGKILL), ::waitpid(pid, nullptr, 0);
  }
};

}  // namespace

TEST_CASE("the cache lock excludes other processes, and when its holder is killed a waiter takes over") {
  const fs::path dir = dtx::test::fresh_dir("cache-lock");
  const std::string entry = (dir / "corr-test.dtxcorr").string();
  Holder holder(entry);

  // Another process cannot take it while the holder lives; it learns who holds it.
  std::string seen;
  const auto t0 = Clock::now();
  {
    dtx::CacheLock busy(entry, 0.3, [&](const std::string& h) { seen = h; });
    CHECK_FALSE(busy.held());
    CHECK_FALSE(busy.unsupported());
  }
  CHECK(since(t0) >= 0.3);
  CHECK(seen.find(" " + std::to_string(holder.pid)) != std::string::npos);

  // A waiter with a long timeout gets it as soon as the holder is killed.
  std::atomic<bool> acquired{false};
  std::atomic<double> at{0};
  const auto t_wait = Clock::now();
  auto waiter = std::async(std::launch::async, [&] {
    dtx::CacheLock lock(entry, 60);
    at = since(t_wait);
    acquired = lock.held();
    return lock.held();
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(700));
  CHECK_FALSE(acquired.load());  // still waiting: the holder is alive
  const double killed_at = since(t_wait);
  kill_and_reap(holder.pid);
  REQUIRE(waiter.wait_for(std::chrono::seconds(10)) == std::future_status::ready);
  CHECK(waiter.get());
  CHECK(at.load() >= killed_at);
  CHECK(at.load() - killed_at < 2.0);  // polls at most every 250 ms
  CHECK_FALSE(fs::exists(entry + ".lock"));  // the holder that finishes removes the lock file
}

TEST_CASE("a lock file left behind by a dead holder does not block: no staleness rule to wait out") {
  const fs::path dir = dtx::test::fresh_dir("cache-lock-stale");
  const std::string entry = (dir / "corr-test.dtxcorr").string();
  dtx::write_file_atomic(entry + ".lock", "otherhost 99999\n");  // what a killed holder leaves
  const auto t0 = Clock::now();
  {
    bool waited = false;
    dtx::CacheLock lock(entry, 60, [&](const std::string&) { waited = true; });
    CHECK(lock.held());
    CHECK_FALSE(waited);
    CHECK(since(t0) < 1.0);
    CHECK(dtx::read_file(entry + ".lock").find(" " + std::to_string(::getpid())) != std::string::npos);
  }
  CHECK_FALSE(fs::exists(entry + ".lock"));
}

TEST_CASE("dtx retarget waits for the process holding a cache entry's lock and computes it when that one dies") {
  const fs::path dir = dtx::test::fresh_dir("cache-lock-dtx");
  const Entry entry = held_entry(dir);
  const std::string &args = entry.args, &name = entry.name;
  const fs::path& cache = entry.cache;
  Holder holder((cache / name).string());
  const std::string report = (dir / "r.json").string(), err = (dir / "err.txt").string();
  auto waiter = std::async(std::launch::async, [&] {
    return run("( DTX_CACHE_LOCK_TIMEOUT=120 " + dtx::test::dtx_exe() + args.substr(3) + " --cache-dir " +
               quote(cache.string()) + " -o " + quote((dir / "out.glb").string()) + " --report " + quote(report) +
               " 2>" + quote(err) + " )");
  });
  // Wait until dtx says it waits for the holder (as it goes: warnings are printed at once).
  bool waiting = false;
  for (int i = 0; i < 1200 && !waiting; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    waiting = dtx::test::slurp(err).find("waiting for ") != std::string::npos;
  }
  INFO(dtx::test::slurp(err));
  REQUIRE(waiting);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  CHECK(waiter.wait_for(std::chrono::seconds(0)) == std::future_status::timeout);  // still waiting
  CHECK_FALSE(fs::exists(dir / "out.glb"));
  kill_and_reap(holder.pid);
  REQUIRE(waiter.wait_for(std::chrono::seconds(120)) == std::future_status::ready);
  const auto r = waiter.get();
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto rep = nlohmann::json::parse(dtx::read_file(report));
  CHECK(rep["counts"]["correspondence_from_cache"] == 0);  // it computed it itself
  bool took_over = false;
  for (const auto& w : rep["warnings"])
    took_over |= w.get<std::string>().find("without writing " + (cache / name).string() +
                                           " (it died or failed); computing it here") != std::string::npos;
  CHECK(took_over);
  CHECK(dtx::read_file((dir / "out.glb").string()) == dtx::read_file((dir / "ref.glb").string()));
  CHECK(dtx::read_file((cache / name).string()) == dtx::read_file((dir / "c0" / name).string()));
  CHECK_FALSE(fs::exists(cache / (name + ".lock")));
}

TEST_CASE("a waiter gives up after DTX_CACHE_LOCK_TIMEOUT and computes the entry itself") {
  const fs::path dir = dtx::test::fresh_dir("cache-lock-timeout");
  const Entry entry = held_entry(dir);
  const std::string &args = entry.args, &name = entry.name;
  const fs::path& cache = entry.cache;
  Holder holder((cache / name).string());
  const auto r = run("DTX_CACHE_LOCK_TIMEOUT=0.5 " + dtx::test::dtx_exe() + args + " --cache-dir " +
                     quote(cache.string()) + " -o " + quote((dir / "out.glb").string()) + " --report " +
                     quote((dir / "r.json").string()));
  kill_and_reap(holder.pid);
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(dtx::read_file((dir / "r.json").string()).find("(DTX_CACHE_LOCK_TIMEOUT); computing it here too") !=
        std::string::npos);
  CHECK(dtx::read_file((dir / "out.glb").string()) == dtx::read_file((dir / "ref.glb").string()));
}
