// The unnamed scratch file behind the frame spill and the writer's buffer.
#include <catch2/catch.hpp>

#include <filesystem>
#include <numeric>
#include <sstream>
#include <vector>

#include "dtx/error.h"
#include "dtx/scratch_file.h"

namespace fs = std::filesystem;
using dtx::detail::ScratchFile;

TEST_CASE("scratch file: bytes read back where appended, copied whole, nothing left in its folder", "[core]") {
  const fs::path folder = fs::temp_directory_path() / "dtx-scratch-test";
  fs::remove_all(folder);
  fs::create_directories(folder);
  {
    ScratchFile f(folder.string(), "the test's bytes");
    // more than one copy chunk (4 MiB), in uneven pieces
    std::vector<unsigned char> all(9u << 20);
    std::iota(all.begin(), all.end(), 0);
    for (std::size_t at = 0; at < all.size();) {
      const std::size_t n = std::min<std::size_t>(all.size() - at, 1000003);
      f.append(all.data() + at, n);
      at += n;
    }
    CHECK(f.size() == all.size());
    std::vector<unsigned char> back(77);
    f.read(5000000, back.data(), back.size());
    CHECK(std::equal(back.begin(), back.end(), all.begin() + 5000000));
    std::ostringstream copy;
    f.copy_to(copy);
    CHECK(copy.str() == std::string(all.begin(), all.end()));
    // beyond what was written: refused, naming the file
    CHECK_THROWS_WITH(f.read(all.size() - 10, back.data(), 11), Catch::Contains("the test's bytes"));
    CHECK(fs::is_empty(folder));  // unnamed: no entry in the folder, even while open
  }
  CHECK(fs::is_empty(folder));
  fs::remove_all(folder);
  // a folder that does not exist: a WriteError naming it
  CHECK_THROWS_AS(ScratchFile((folder / "missing").string(), "x"), dtx::WriteError);
  CHECK_THROWS_WITH(ScratchFile((folder / "missing").string(), "x"), Catch::Contains("missing"));
}
