// dtx_consumer <mesh file> [<animated file> <clip>]: reads the mesh with
// dtx's public API, places the scene at rest, welds it into a solver mesh and
// prints the figures that tests/consumer/run.cmake checks; with an animated
// file, prepares it as `dtx retarget` prepares a source (dtx/side.h), selects
// the clip by name and samples it. Uses only the umbrella header, so it also
// proves that the installed headers need nothing beyond Eigen.
#include <algorithm>
#include <cstdio>
#include <exception>

#include <dtx/dtx.h>

int main(int argc, char** argv) {
  if (argc != 2 && argc != 4) {
    std::fprintf(stderr, "usage: dtx_consumer <mesh.gltf|.glb|.obj|...> [<animated.gltf> <clip>]\n");
    return 2;
  }
  try {
    dtx::Diagnostics diag;
    const dtx::Asset asset = dtx::read_asset(argv[1], diag);
    const dtx::SceneMesh scene = dtx::scene_mesh(asset);
    const dtx::WeldedMesh welded = dtx::weld(scene.mesh);
    const dtx::MeshReport report = dtx::analyze(welded.mesh);
    std::printf("dtx %s: %s: vertices %d welded %d triangles %d edges %d components %d boundary_edges %d\n",
                dtx::version(), argv[1], static_cast<int>(scene.mesh.V.rows()), report.vertices,
                report.triangles, report.edges, report.components, report.boundary_edges);
    if (argc == 4) {
      const dtx::Side side = dtx::load_side(argv[2], {}, /*animated_default=*/true, diag);
      const std::vector<int> clips = dtx::select_animations(side.asset, {argv[3]});
      const std::vector<dtx::Clip> sampled = dtx::sample_animations(side.asset, side.scene, clips, {}, diag);
      // The frames move the render vertices; the solver sees them welded.
      double moved = 0;
      for (const dtx::Points& f : sampled.at(0).frames) moved = std::max(moved, (f - side.scene.mesh.V).norm());
      std::printf("side %s: animated nodes %d vertices %d welded %d clip %d frames %d moved %s\n", argv[2],
                  static_cast<int>(dtx::animated_mesh_nodes(side.asset).size()),
                  static_cast<int>(side.scene.mesh.V.rows()), static_cast<int>(side.welded.mesh.V.rows()),
                  clips.at(0), static_cast<int>(sampled.at(0).frames.size()), moved > 1e-6 ? "yes" : "no");
    }
    return 0;
  } catch (const dtx::Error& e) {
    std::fprintf(stderr, "dtx_consumer: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dtx_consumer: unexpected: %s\n", e.what());
    return 1;
  }
}
