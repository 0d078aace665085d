#pragma once
// Fuzzer input as a file: the readers take paths (they resolve sibling
// files), so each input is written to a private RAM-backed temporary.

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>

namespace dtx::fuzz {

inline std::string write_input(const std::uint8_t* data, std::size_t size, const char* ext) {
  static const std::string dir = [] {
    std::string d = (access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp");
    return d + "/dtx-fuzz-" + std::to_string(getpid());
  }();
  static bool made = false;
  if (!made) {
    std::string cmd = "mkdir -p " + dir;
    if (std::system(cmd.c_str()) != 0) std::abort();
    made = true;
  }
  const std::string path = dir + "/input." + ext;
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size) std::fwrite(data, 1, size, f);
  std::fclose(f);
  return path;
}

}  // namespace dtx::fuzz
