// Prepare-stage timings: weld and analyze on the paper's meshes and on a
// 50K-vertex seam-split grid. Run: build/bench/bench_prepare
#include <chrono>
#include <cstdio>
#include <functional>

#include "dtx/prepare.h"
#include "dtx/read.h"
#include "shared_data.h"

namespace {
double best_ms(const std::function<void()>& f, int reps = 5) {
  double best = 1e300;
  for (int i = 0; i < reps; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    best = std::min(best, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}
}  // namespace

int main() {
  if (!dtx_bench::have_shared_data("bench_prepare", {"sumner/horse-reference.obj", "sumner/camel-reference.obj"})) return 0;
  dtx::Diagnostics diag;
  std::printf("%-28s %10s %10s %10s\n", "mesh", "vertices", "weld ms", "analyze ms");
  for (const char* name : {"horse-reference.obj", "camel-reference.obj"}) {
    const dtx::TriMesh m = dtx::read_mesh(dtx_bench::shared_data(std::string("sumner/") + name), diag);
    std::printf("%-28s %10ld %10.2f %10.2f\n", name, static_cast<long>(m.V.rows()),
                best_ms([&] { dtx::weld(m); }), best_ms([&] { dtx::analyze(m); }));
  }
  const int nx = 100, ny = 125;
  dtx::TriMesh g;
  g.V.resize(4 * nx * ny, 3);
  g.F.resize(2 * nx * ny, 3);
  for (int y = 0, q = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x, ++q) {
      for (int k = 0; k < 4; ++k) g.V.row(4 * q + k) << x + (k & 1), y + (k >> 1), 0.0;
      g.F.row(2 * q) << 4 * q, 4 * q + 1, 4 * q + 3;
      g.F.row(2 * q + 1) << 4 * q, 4 * q + 3, 4 * q + 2;
    }
  std::printf("%-28s %10ld %10.2f %10.2f\n", "split grid", static_cast<long>(g.V.rows()),
              best_ms([&] { dtx::weld(g); }), best_ms([&] { dtx::analyze(g); }));
}
