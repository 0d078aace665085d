// Issue 13: outputs never land outside the job, never replace a non-regular
// file, commit together or not at all, and dead processes' temporaries go.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "common/permissions.h"
#include "dtx/atomic_file.h"
#include "dtx/error.h"
#include "dtx/path_safety.h"

namespace fs = std::filesystem;

namespace {

fs::path fresh(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("dtx-core-hostile-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

int temporaries(const fs::path& dir) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.path().filename().string().find(".tmp-") != std::string::npos;
  return n;
}

// A pid that belonged to a process which has exited.
pid_t dead_pid() {
  const pid_t p = ::fork();
  if (p == 0) ::_exit(0);
  int status = 0;
  ::waitpid(p, &status, 0);
  return p;
}

}  // namespace

TEST_CASE("path safety: NUL and control characters are input errors", "[core][hostile]") {
  CHECK_THROWS_AS(dtx::check_path_characters(std::string("../victim2.txt\0.glb", 19), "job 0: output"), dtx::InputError);
  CHECK_THROWS_AS(dtx::check_path_characters("a\nb.glb", "-o"), dtx::InputError);
  CHECK_THROWS_AS(dtx::check_path_characters("a\x7f.glb", "-o"), dtx::InputError);
  try {
    dtx::check_path_characters(std::string("v.txt\0.glb", 10), "m.json: job 0: option 'output'");
  } catch (const dtx::InputError& e) {
    CHECK(std::string(e.what()).find("m.json: job 0: option 'output'") == 0);
    CHECK(std::string(e.what()).find("0x00 at position 5") != std::string::npos);
  }
  CHECK_NOTHROW(dtx::check_path_characters("caf\xc3\xa9 out/x y.glb", "-o"));  // UTF-8 and spaces are fine
}

TEST_CASE("path safety: same file through symlinked folders and hard links; under a root", "[core][hostile]") {
  const fs::path d = fresh("same");
  fs::create_directories(d / "real");
  std::ofstream(d / "real" / "a.glb") << "x";
  fs::create_directory_symlink(d / "real", d / "link");
  fs::create_hard_link(d / "real" / "a.glb", d / "hard.glb");
  CHECK(dtx::same_file((d / "link" / "a.glb").string(), (d / "real" / "a.glb").string()));
  CHECK(dtx::same_file((d / "link" / "new.glb").string(), (d / "real" / "sub" / ".." / "new.glb").string()));
  CHECK(dtx::same_file((d / "hard.glb").string(), (d / "real" / "a.glb").string()));
  CHECK_FALSE(dtx::same_file((d / "real" / "b.glb").string(), (d / "real" / "a.glb").string()));
  CHECK(dtx::is_under((d / "real" / "x" / "y.glb").string(), (d / "real").string()));
  CHECK_FALSE(dtx::is_under((d / "real" / ".." / ".." / "victim.txt").string(), (d / "real").string()));
  fs::create_directory_symlink(fs::temp_directory_path(), d / "real" / "escape");
  CHECK_FALSE(dtx::is_under((d / "real" / "escape" / "v.txt").string(), (d / "real").string()));
  CHECK_FALSE(dtx::is_under((d / "realm" / "v.txt").string(), (d / "real").string()));  // prefix is not containment

  // an output that is an input, or another output, is refused naming both
  try {
    dtx::check_outputs({{"SOURCE", (d / "real" / "a.glb").string()}}, {{"-o", (d / "link" / "a.glb").string()}});
    FAIL("not refused");
  } catch (const dtx::UsageError& e) {
    CHECK(std::string(e.what()).find("is the input SOURCE") != std::string::npos);
    CHECK(std::string(e.what()).find("--force") != std::string::npos);
  }
  CHECK_THROWS_AS(dtx::check_outputs({}, {{"-o", (d / "o.glb").string()}, {"--report", (d / "link" / ".." / "o.glb").string()}}),
                  dtx::UsageError);
  // a frames folder holding an input named like a frame
  std::ofstream(d / "real" / "frame_0003.obj") << "v 0 0 0\n";
  CHECK_THROWS_AS(dtx::check_outputs({{"--source-frames", (d / "real" / "frame_0003.obj").string()}},
                                     {{"--frames-obj", (d / "link").string(), true}}),
                  dtx::UsageError);
  CHECK_NOTHROW(dtx::check_outputs({{"SOURCE", (d / "real" / "a.glb").string()}}, {{"-o", (d / "b.glb").string()}}));
}

TEST_CASE("path safety: a glTF's buffers and images are inputs too", "[core][hostile]") {
  const fs::path d = fresh("refs");
  std::ofstream(d / "m.gltf") << R"({"asset":{"version":"2.0"},"buffers":[{"uri":"m%200.bin","byteLength":4},)"
                                 R"({"uri":"data:application/octet-stream;base64,AAAA","byteLength":3}],)"
                                 R"("images":[{"uri":"tex/skin.png"}]})";
  const auto refs = dtx::referenced_files((d / "m.gltf").string());
  REQUIRE(refs.size() == 2);
  CHECK(refs[0] == (d / "m 0.bin").string());
  CHECK(refs[1] == (d / "tex/skin.png").string());
  CHECK(dtx::referenced_files((d / "x.obj").string()).empty());
}

TEST_CASE("path safety: an unwritable folder is found before the work, naming the path and the reason",
          "[core][hostile]") {
  const fs::path d = fresh("ro");
  fs::create_directories(d / "ro");
  fs::permissions(d / "ro", fs::perms::owner_read | fs::perms::owner_exec);
  {
    const dtx::test::WithoutDacOverride as_owner;  // as root (CI) too
    REQUIRE(as_owner.active());
    try {
      dtx::check_writable((d / "ro" / "deeper" / "out.glb").string());
      FAIL("not refused");
    } catch (const dtx::WriteError& e) {
      CHECK(std::string(e.what()).find("out.glb") != std::string::npos);
      CHECK(std::string(e.what()).find("Permission denied") != std::string::npos);
      CHECK(std::string(e.what()).find(".tmp-") == std::string::npos);
    }
  }
  fs::permissions(d / "ro", fs::perms::owner_all);
  CHECK_NOTHROW(dtx::check_writable((d / "ro" / "deeper" / "out.glb").string()));
}

TEST_CASE("atomic file: devices and FIFOs are written in place, symlinks followed, never renamed over",
          "[core][hostile]") {
  const fs::path d = fresh("nonregular");
  // /dev/null: written directly, still a character device
  dtx::write_file_atomic("/dev/null", "{}\n");
  CHECK(fs::is_character_file("/dev/null"));
  // a FIFO with a reader: the bytes go through the FIFO, which stays a FIFO
  const fs::path fifo = d / "report.fifo";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  std::string got;
  std::thread reader([&] { got = slurp(fifo); });
  dtx::write_file_atomic(fifo.string(), "{\"ok\":1}\n");
  reader.join();
  CHECK(got == "{\"ok\":1}\n");
  CHECK(fs::is_fifo(fs::symlink_status(fifo)));
  // a symlink to a regular file: the target gets the bytes, the link stays
  std::ofstream(d / "target.json") << "old";
  fs::create_symlink(d / "target.json", d / "link.json");
  dtx::write_file_atomic((d / "link.json").string(), "new");
  CHECK(fs::is_symlink(fs::symlink_status(d / "link.json")));
  CHECK(slurp(d / "target.json") == "new");
  // a symlink to a FIFO (as /dev/stdout is to a pipe): stays a symlink
  fs::create_symlink(fifo, d / "stdout-like");
  std::thread reader2([&] { got = slurp(fifo); });
  dtx::write_file_atomic((d / "stdout-like").string(), "piped");
  reader2.join();
  CHECK(got == "piped");
  CHECK(fs::is_symlink(fs::symlink_status(d / "stdout-like")));
  // a dangling symlink or a folder: refused, not replaced
  fs::create_symlink(d / "nowhere", d / "dangling");
  CHECK_THROWS_AS(dtx::write_file_atomic((d / "dangling").string(), "x"), dtx::WriteError);
  CHECK(fs::is_symlink(fs::symlink_status(d / "dangling")));
  fs::create_directories(d / "folder.glb");
  CHECK_THROWS_AS(dtx::write_file_atomic((d / "folder.glb").string(), "x"), dtx::WriteError);
  CHECK(temporaries(d) == 0);
}

TEST_CASE("atomic file: a failed second rename puts the first file back (.gltf + .bin)", "[core][hostile]") {
  const fs::path d = fresh("together");
  std::ofstream(d / "out.bin") << "old bin";
  std::ofstream(d / "out.gltf") << "old gltf";
  {
    dtx::AtomicFile bin((d / "out.bin").string()), gltf((d / "blocked.gltf").string());
    std::ofstream(bin.temp_path()) << "new bin";
    std::ofstream(gltf.temp_path()) << "new gltf";
    // the .gltf's place becomes a non-empty folder after the check: its rename fails
    fs::create_directories(d / "blocked.gltf" / "x");
    CHECK_THROWS_AS(dtx::commit_together({&bin, &gltf}), dtx::WriteError);
  }
  CHECK(slurp(d / "out.bin") == "old bin");  // the previous good .bin is kept
  CHECK(temporaries(d) == 0);
  {
    dtx::AtomicFile bin((d / "out.bin").string()), gltf((d / "out.gltf").string());
    std::ofstream(bin.temp_path()) << "new bin";
    std::ofstream(gltf.temp_path()) << "new gltf";
    dtx::commit_together({&bin, &gltf});
  }
  CHECK(slurp(d / "out.bin") == "new bin");
  CHECK(slurp(d / "out.gltf") == "new gltf");
  CHECK(temporaries(d) == 0);
}

TEST_CASE("output transaction: captured outputs land together at commit, or not at all", "[core][hostile]") {
  const fs::path d = fresh("tx");
  fs::create_directories(d / "frames");
  std::ofstream(d / "frames" / "frame_0000.obj") << "old frame";
  {
    dtx::OutputTransaction tx;
    tx.capture((d / "out.glb").string());
    tx.capture((d / "frames").string(), true);
    dtx::OutputTransaction::Scope scope(tx);
    dtx::write_file_atomic((d / "out.glb").string(), "glb");
    dtx::write_file_atomic((d / "frames" / "frame_0000.obj").string(), "new frame");
    dtx::write_file_atomic((d / "other.txt").string(), "not captured");  // committed at once
    CHECK(!fs::exists(d / "out.glb"));
    CHECK(slurp(d / "frames" / "frame_0000.obj") == "old frame");
    CHECK(fs::exists(d / "other.txt"));
    CHECK(tx.pending().size() == 2);
    // the job fails here (e.g. disk full writing its completion record): destroyed without commit
  }
  CHECK(!fs::exists(d / "out.glb"));
  CHECK(slurp(d / "frames" / "frame_0000.obj") == "old frame");
  CHECK(temporaries(d) == 0);
  CHECK(temporaries(d / "frames") == 0);
  {
    dtx::OutputTransaction tx;
    tx.capture((d / "out.glb").string());
    tx.capture((d / "frames").string(), true);
    {
      dtx::OutputTransaction::Scope scope(tx);
      dtx::write_file_atomic((d / "frames" / "frame_0000.obj").string(), "new frame");
      dtx::write_file_atomic((d / "out.glb").string(), "glb");
    }
    tx.commit();
  }
  CHECK(slurp(d / "out.glb") == "glb");
  CHECK(slurp(d / "frames" / "frame_0000.obj") == "new frame");
  CHECK(temporaries(d / "frames") == 0);
}

TEST_CASE("atomic file: temporaries of dead processes are removed by the next writer in that folder",
          "[core][hostile]") {
  const fs::path d = fresh("stale");
  const pid_t dead = dead_pid();
  const std::string stale = "out.glb.tmp-" + std::to_string(dead) + "-3-1234";  // as written after SIGKILL
  const std::string alive = "out.glb.tmp-" + std::to_string(::getppid()) + "-0-1";
  const std::string foreign = "out.glb.tmp-" + std::to_string(dead) + "-0badcafe-0-1";  // another host's
  for (const std::string& n : {stale, alive, foreign}) std::ofstream(d / n) << std::string(1000, 'x');
  dtx::write_file_atomic((d / "out.glb").string(), "fresh");
  CHECK(!fs::exists(d / stale));
  CHECK(fs::exists(d / alive));
  CHECK(fs::exists(d / foreign));  // kept: this host cannot tell whether it lives
  CHECK(slurp(d / "out.glb") == "fresh");
}
