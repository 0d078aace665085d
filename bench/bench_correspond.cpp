// Correspondence phase times on the paper's horse -> camel case (107 markers).
// Prints figures; not a test. Usage: bench_correspond [repeats] [threshold]
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <string>

#include <unistd.h>

#include "dtx/correspond.h"
#include "dtx/correspondence_cache.h"
#include "dtx/markers.h"
#include "dtx/prepare.h"
#include "dtx/read.h"
#include "shared_data.h"

int main(int argc, char** argv) {
  using Clock = std::chrono::steady_clock;
  const int repeats = argc > 1 ? std::max(1, std::atoi(argv[1])) : 1;
  if (!dtx_bench::have_shared_data("bench_correspond", {"sumner/horse-reference.obj", "sumner/camel-reference.obj",
                                                          "sumner/horse-camel.cons"}))
    return 0;
  const std::string dir = dtx_bench::shared_data("sumner/");
  dtx::Diagnostics diag;
  auto t0 = Clock::now();
  const dtx::WeldedMesh source = dtx::weld(dtx::read_mesh(dir + "horse-reference.obj", diag));
  const dtx::WeldedMesh target = dtx::weld(dtx::read_mesh(dir + "camel-reference.obj", diag));
  const auto markers = dtx::resolve_markers(dtx::read_markers(dir + "horse-camel.cons"), source, target);
  std::printf("read+weld+markers: %.3f s  source %ld V %ld F, target %ld V %ld F, %zu markers\n",
              std::chrono::duration<double>(Clock::now() - t0).count(), (long)source.mesh.V.rows(),
              (long)source.mesh.F.rows(), (long)target.mesh.V.rows(), (long)target.mesh.F.rows(), markers.size());
  dtx::CorrespondOptions options;
  if (argc > 2) options.threshold = std::atof(argv[2]);
  dtx::CorrespondResult r;
  for (int i = 0; i < repeats; ++i) {
    const std::clock_t c0 = std::clock();
    r = dtx::correspond(source.mesh, target.mesh, markers, options, &diag);
    const double cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
    const auto& p = r.report;
    std::printf("run %d: total %.3f s wall, %.3f s CPU (all threads)  (pre-align %.4f, setup %.3f, distance eval %.3f, compatible %.3f)\n", i + 1,
                p.total_seconds, cpu, p.prealign_seconds, p.setup_seconds, p.distance_seconds, p.compatible_seconds);
    for (std::size_t s = 0; s < p.steps.size(); ++s)
      std::printf("  step %zu  w_C %8.2f  closest %.3f s  solve %.3f s  constrained %d\n", s, p.steps[s].w_closest,
                  p.steps[s].closest_seconds, p.steps[s].solve_seconds, p.steps[s].constrained_vertices);
    std::printf("  mean distance %.4f %%  max %.4f %% of target bbox diagonal; pairs %ld, source unmatched %d, "
                "target fallback %d, flipped %d, threshold %.5f\n",
                100 * p.mean_distance, 100 * p.max_distance, p.pairs, p.source_unmatched, p.target_fallback,
                p.flipped_triangles, p.threshold);
  }
  // Cache write and read-back.
  const std::string cache = std::string("/tmp/bench_correspond_cache");
  const auto key = dtx::correspondence_key(source.mesh, target.mesh, markers, options);
  const std::string path = cache + "." + std::to_string(::getpid()) + ".dtxcorr";
  t0 = Clock::now();
  dtx::write_correspondence(path, r, key);
  const double tw = std::chrono::duration<double>(Clock::now() - t0).count();
  t0 = Clock::now();
  const auto back = dtx::read_correspondence(path, key);
  const double tr = std::chrono::duration<double>(Clock::now() - t0).count();
  std::printf("cache: write %.4f s, read+verify %.4f s, %zu pairs\n", tw, tr, back.pairs.size());
  std::remove(path.c_str());
  return 0;
}
