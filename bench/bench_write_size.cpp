// Output sizes of the glTF writer for CesiumMan's walk written back as morph
// targets (frames mode), its own skinned poses sampled at the clip's keys:
// dense, sparse, quantized, SVD basis (nonnegative and signed weights).
// Prints figures; see docs/benchmarks.md.
// Usage: bench_write_size [input.glb] [--fps N] (default: the clip's keys)
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>

#include "dtx/read.h"
#include "dtx/sample.h"
#include "dtx/write.h"
#include "shared_data.h"

using namespace dtx;

int main(int argc, char** argv) {
  std::string input;
  SampleOptions so;
  for (int i = 1; i < argc; ++i) {
    if (std::string(argv[i]) == "--fps" && i + 1 < argc)
      so.fps = std::stod(argv[++i]);
    else
      input = argv[i];
  }
  if (input.empty() && !dtx_bench::have_shared_data("bench_write_size", {"gltf/CesiumMan/CesiumMan.glb"})) return 0;
  if (input.empty()) input = dtx_bench::shared_data("gltf/CesiumMan/CesiumMan.glb");
  const std::string dir = (std::filesystem::temp_directory_path() / "dtx_bench_write").string();
  std::filesystem::create_directories(dir);
  Diagnostics diag;
  const Asset asset = read_asset(input, diag);
  const SceneMesh scene = scene_mesh(asset);
  OutputContent content;
  for (Clip& c : sample_animations(asset, scene, {0}, so, diag)) {
    OutputClip oc;
    oc.name = c.name;
    oc.times = c.times;
    oc.frames = c.frames;
    content.clips.push_back(oc);
  }
  std::printf("input %s: %lld vertices, %zu frames, input file %ju bytes\n", input.c_str(),
              (long long)scene.mesh.V.rows(), content.clips[0].frames.size(),
              (std::uintmax_t)std::filesystem::file_size(input));
  struct Case {
    const char* name;
    bool sparse, quantize;
    double max_error;
    WriteOptions::Weights weights = WriteOptions::Weights::Nonnegative;
  };
  constexpr auto kSigned = WriteOptions::Weights::Signed;
  const Case cases[] = {{"dense", false, false, 0},          {"sparse", true, false, 0},
                        {"quantized", true, true, 0},        {"max_error 1e-3", true, false, 1e-3},
                        {"max_error 1e-3 + quantized", true, true, 1e-3}, {"max_error 1e-4", true, false, 1e-4},
                        {"max_error 1e-3 signed", true, false, 1e-3, kSigned}, {"max_error 1e-4 signed", true, false, 1e-4, kSigned},
                        {"max_error 3e-4", true, false, 3e-4}, {"max_error 3e-5", true, false, 3e-5},
                        {"max_error 1e-5", true, false, 1e-5}};
  std::printf("| variant | bytes | targets | basis error / diag | sparse accessors | write s |\n|---|---|---|---|---|---|\n");
  for (const Case& c : cases) {
    WriteOptions o;
    o.sparse = c.sparse;
    o.quantize = c.quantize;
    o.max_error = c.max_error;
    o.weights = c.weights;
    const auto t0 = std::chrono::steady_clock::now();
    const WriteStats s = write_gltf(dir + "/out.glb", asset, scene, content, o, diag);
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("| %s | %zu | %d | %.2e | %d | %.2f |\n", c.name, s.bytes, s.morph_targets, s.basis_error,
                s.sparse_accessors, sec);
  }
  return 0;
}
