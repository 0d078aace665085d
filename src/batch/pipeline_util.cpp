#include "pipeline_util.h"

#include <algorithm>
#include <cstdio>

#include "dtx/atomic_file.h"
#include "dtx/error.h"
#include "dtx/read.h"

namespace dtx::detail {

std::string extension(const std::string& path) {
  const auto dot = path.find_last_of('.');
  const auto slash = path.find_last_of('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string e = path.substr(dot + 1);
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e;
}

bool is_static_mesh(const std::string& path) {
  const std::string e = extension(path);
  return e == "obj" || e == "ply" || e == "off" || e == "stl";
}

void write_obj(const std::string& path, const Points& V, const Triangles& F) {
  std::string s;
  s.reserve(static_cast<std::size_t>(V.rows()) * 40 + F.rows() * 24);
  char line[128];
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    std::snprintf(line, sizeof line, "v %.9g %.9g %.9g\n", V(i, 0), V(i, 1), V(i, 2));
    s += line;
  }
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    std::snprintf(line, sizeof line, "f %d %d %d\n", F(f, 0) + 1, F(f, 1) + 1, F(f, 2) + 1);
    s += line;
  }
  write_file_atomic(path, s);
}

}  // namespace dtx::detail
