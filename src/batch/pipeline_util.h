#pragma once
// Internal helpers shared by the pipeline commands.

#include <chrono>
#include <string>
#include <vector>

#include "dtx/mesh.h"
#include "dtx/side.h"

namespace dtx::detail {

class Stopwatch {
 public:
  double lap() {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - t_).count();
    t_ = now;
    return s;
  }

 private:
  std::chrono::steady_clock::time_point t_ = std::chrono::steady_clock::now();
};

//! Lower-case extension without the dot.
std::string extension(const std::string& path);
bool is_static_mesh(const std::string& path);

//! Writes an OBJ of positions and triangles (1-based), atomically.
void write_obj(const std::string& path, const Points& V, const Triangles& F);

}  // namespace dtx::detail
