// Time, size and error of the --max-error delta basis (src/write/basis.cpp) on
// CesiumMan's walk sampled at 50, 200 and 800 fps (101, 401, 1601 frames):
// the randomized range finder (fit_basis) against the full Gram-matrix
// eigen-decomposition it replaced (fit_basis_gram). Prints figures; see
// docs/benchmarks.md. Usage: bench_basis [input.glb] [--no-old]
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstring>
#include <string>

#include "dtx/read.h"
#include "dtx/sample.h"
#include "write/basis.h"

using namespace dtx;

int main(int argc, char** argv) {
  std::string input = std::string(DTX_TEST_DATA) + "/gltf/CesiumMan/CesiumMan.glb";
  bool old = true;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--no-old") == 0)
      old = false;
    else
      input = argv[i];
  }
  Diagnostics diag;
  const Asset asset = read_asset(input, diag);
  const SceneMesh scene = scene_mesh(asset);
  const Eigen::Index V = scene.mesh.V.rows();
  const double diag_len = (scene.mesh.V.colwise().maxCoeff() - scene.mesh.V.colwise().minCoeff()).norm();
  std::printf("input %s: %lld vertices, bbox diagonal %.4g\n", input.c_str(), (long long)V, diag_len);
  std::printf("| fps | frames | max_error / diag | method | seconds | CPU s | vectors | error / diag |\n|---|---|---|---|---|---|---|---|\n");
  for (double fps : {50.0, 200.0, 800.0}) {
    SampleOptions so;
    so.fps = fps;
    const std::vector<Clip> clips = sample_animations(asset, scene, {0}, so, diag);
    const Clip& clip = clips.at(0);
    const Eigen::Index F = Eigen::Index(clip.frames.size());
    Eigen::MatrixXd D(3 * V, F);
    for (Eigen::Index f = 0; f < F; ++f)
      for (Eigen::Index v = 0; v < V; ++v)
        D.block(3 * v, f, 3, 1) = (clip.frames[std::size_t(f)].row(v) - scene.mesh.V.row(v)).transpose();
    for (double e : {1e-3, 1e-4}) {
      for (int m = 0; m < (old ? 2 : 1); ++m) {
        const auto t0 = std::chrono::steady_clock::now();
        const std::clock_t c0 = std::clock();
        const DeltaBasis b = m == 0 ? fit_basis(D, e * diag_len) : fit_basis_gram(D, e * diag_len);
        const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const double cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
        std::printf("| %g | %lld | %g | %s | %.3f | %.3f | %lld | %.3e |\n", fps, (long long)F, e,
                    m == 0 ? "randomized" : "gram (old)", sec, cpu, (long long)b.vectors.cols(), b.error / diag_len);
        std::fflush(stdout);
      }
    }
  }
  return 0;
}
