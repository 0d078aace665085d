#pragma once
// Runs a shell command for CLI tests, capturing stdout, stderr and the exit code.

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace dtx::test {

struct CommandResult {
  int code = -1;
  std::string out, err;
};

inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

inline CommandResult run(const std::string& command) {
  static int counter = 0;
  const auto dir = std::filesystem::temp_directory_path();
  const std::string err = (dir / ("dtx-test-stderr-" + std::to_string(::getpid()) + "-" + std::to_string(counter++))).string();
  CommandResult r;
  std::FILE* p = ::popen((command + " 2>" + err).c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  std::size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
  const int status = ::pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.err = slurp(err);
  std::filesystem::remove(err);
  return r;
}

inline std::string quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

//! The dtx executable, quoted.
inline std::string dtx_exe() { return quote(DTX_EXE); }

//! Validates glTF files with the Khronos validator (tests/js/validate.mjs).
inline CommandResult validate_gltf(const std::string& file) {
  return run("node " + quote(std::string(DTX_SOURCE_DIR) + "/tests/js/validate.mjs") + " " + quote(file));
}

//! The ten posed horse OBJs of tests/data/sumner, quoted, each after a space.
inline std::string horse_pose_args() {
  std::string frames;
  for (int i = 1; i <= 10; ++i) {
    char name[64];
    std::snprintf(name, sizeof name, "/sumner/horse-poses/horse-%02d.obj", i);
    frames += " " + quote(std::string(DTX_TEST_DATA) + name);
  }
  return frames;
}

//! A fresh empty folder under the temp dir.
inline std::filesystem::path fresh_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / ("dtx-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace dtx::test
