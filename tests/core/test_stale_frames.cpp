// Issue 13: a frames folder holds exactly this run's frames; the frames of an
// earlier, longer run go, at the commit of the job that replaces them.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>

#include "dtx/atomic_file.h"

namespace fs = std::filesystem;

namespace {

fs::path fresh(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("dtx-core-stale-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::set<std::string> names(const fs::path& d) {
  std::set<std::string> out;
  for (const auto& e : fs::directory_iterator(d)) out.insert(e.path().filename().string());
  return out;
}

void touch(const fs::path& p) { std::ofstream(p) << "v 0 0 0\n"; }

}  // namespace

TEST_CASE("stale frames: only frame_<digits>.obj files not written by this run are removed", "[core][hostile]") {
  const fs::path d = fresh("plain");
  for (const char* n : {"frame_0000.obj", "frame_0001.obj", "frame_0002.obj", "frame_00000.obj", "frame_x.obj",
                        "frame_0003.obj.txt", "notes.obj", "frame_.obj"})
    touch(d / n);
  fs::create_directory(d / "frame_0009.obj");  // a folder is not a frame
  dtx::remove_stale_frames(d.string(), {"frame_0000.obj", "frame_0001.obj"});
  CHECK(names(d) == std::set<std::string>{"frame_0000.obj", "frame_0001.obj", "frame_x.obj", "frame_0003.obj.txt",
                                          "notes.obj", "frame_.obj", "frame_0009.obj"});
  // a missing folder is an error naming it
  CHECK_THROWS_WITH(dtx::remove_stale_frames((d / "missing").string(), {}), Catch::Contains("missing"));
}

TEST_CASE("stale frames: inside a transaction the removal waits for the commit, and a failed job keeps them",
          "[core][hostile]") {
  const fs::path d = fresh("tx");
  for (const char* n : {"frame_0000.obj", "frame_0001.obj", "frame_0002.obj"}) touch(d / n);
  {
    dtx::OutputTransaction tx;
    tx.capture(d.string(), true);
    dtx::OutputTransaction::Scope scope(tx);
    dtx::write_file_atomic((d / "frame_0000.obj").string(), "v 1 1 1\n");
    dtx::remove_stale_frames(d.string(), {"frame_0000.obj"});
    CHECK(names(d).count("frame_0002.obj") == 1);  // not yet
    // destroyed without commit: the job failed, the earlier frames stay
  }
  CHECK(names(d).count("frame_0001.obj") == 1);
  CHECK(names(d).count("frame_0002.obj") == 1);
  {
    dtx::OutputTransaction tx;
    tx.capture(d.string(), true);
    {
      dtx::OutputTransaction::Scope scope(tx);
      dtx::write_file_atomic((d / "frame_0000.obj").string(), "v 1 1 1\n");
      dtx::remove_stale_frames(d.string(), {"frame_0000.obj"});
    }
    CHECK(names(d).count("frame_0001.obj") == 1);
    tx.commit();
  }
  CHECK(names(d) == std::set<std::string>{"frame_0000.obj"});
}
