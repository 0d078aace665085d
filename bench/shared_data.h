#pragma once
// Benchmarks read real assets from the project's asset store beside the repository
// (../shared/data, DTX_SHARED_DATA from bench/CMakeLists.txt); a clone without it skips
// them, saying so, and exits 0.
#include <cstdio>
#include <filesystem>
#include <initializer_list>
#include <string>

namespace dtx_bench {

//! The asset store's path for `rel` ("sumner/camel-reference.obj").
inline std::string shared_data(const std::string& rel) { return std::string(DTX_SHARED_DATA) + "/" + rel; }

//! True when every file in `rels` is in the asset store; otherwise prints why `bench` is skipped.
inline bool have_shared_data(const char* bench, std::initializer_list<const char*> rels) {
  for (const char* rel : rels) {
    const std::string path = shared_data(rel);
    if (!std::filesystem::is_regular_file(path)) {
      std::printf("%s: skipped: %s not found (benchmarks read the asset store ../shared/data beside the repository)\n",
                  bench, path.c_str());
      return false;
    }
  }
  return true;
}

}  // namespace dtx_bench
