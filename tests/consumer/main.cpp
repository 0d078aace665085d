// dtx_consumer <mesh file>: reads it with dtx's public API, places the scene
// at rest, welds it into a solver mesh and prints the figures that
// tests/consumer/run.cmake checks. Uses only the umbrella header, so it also
// proves that the installed headers need nothing beyond Eigen.
#include <cstdio>
#include <exception>

#include <dtx/dtx.h>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: dtx_consumer <mesh.gltf|.glb|.obj|...>\n");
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
    return 0;
  } catch (const dtx::Error& e) {
    std::fprintf(stderr, "dtx_consumer: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dtx_consumer: unexpected: %s\n", e.what());
    return 1;
  }
}
