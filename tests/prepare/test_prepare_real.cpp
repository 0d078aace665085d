// prepare on the Deformation Transfer paper's own meshes.
#include <catch2/catch.hpp>

#include "dtx/prepare.h"
#include "dtx/read.h"

namespace {

dtx::TriMesh load(const char* name) {
  dtx::Diagnostics diag;
  return dtx::read_mesh(std::string(DTX_TEST_DATA) + "/sumner/" + name, diag);
}

}  // namespace

TEST_CASE("horse reference: one component, the open hoof slit shows as boundary edges") {
  const dtx::TriMesh horse = load("horse-reference.obj");
  const dtx::MeshReport r = dtx::analyze(horse);
  INFO("V " << r.vertices << " E " << r.edges << " F " << r.triangles << " boundary " << r.boundary_edges
            << " non-manifold " << r.non_manifold_edges << " degenerate " << r.degenerate_triangles
            << " duplicate " << r.duplicate_triangles << " unreferenced " << r.unreferenced_vertices);
  CHECK(r.vertices == 8431);
  CHECK(r.triangles == 16843);
  CHECK(r.components == 1);
  CHECK(r.boundary_edges > 0);
  CHECK(r.boundary_edges < 100);  // a small slit, not an open surface
  CHECK(r.non_manifold_edges == 0);
  CHECK(r.degenerate_triangles == 0);
  CHECK(r.duplicate_triangles == 0);
  CHECK(r.unreferenced_vertices == 0);
  // The OBJ is already welded: welding changes nothing and round-trips.
  const dtx::WeldedMesh w = dtx::weld(horse);
  CHECK(w.mesh.V.rows() == horse.V.rows());
  CHECK(w.mesh.F == horse.F);
  CHECK(dtx::unweld(w, w.mesh.V) == horse.V);
}

TEST_CASE("camel reference: one component, with the export's own defects counted") {
  // The camel is described as genus 3, but the file as published is not a clean
  // closed surface: it lists 14 triangles twice with reversed orientation, which
  // makes 26 edges non-manifold (25 with 4 triangles, 1 with 3) and leaves 5
  // boundary edges. These counts were derived independently of dtx (a short
  // script over the OBJ's f lines); analyze must find exactly them.
  const dtx::TriMesh camel = load("camel-reference.obj");
  const dtx::MeshReport r = dtx::analyze(camel);
  CHECK(r.vertices == 21887);
  CHECK(r.triangles == 43814);
  CHECK(r.components == 1);
  CHECK(r.edges == 65698);
  CHECK(r.duplicate_triangles == 14);
  CHECK(r.non_manifold_edges == 26);
  CHECK(r.boundary_edges == 5);
  CHECK(r.degenerate_triangles == 0);
  CHECK(r.unreferenced_vertices == 0);
}

TEST_CASE("horse split at every triangle welds back to the reference connectivity") {
  const dtx::TriMesh horse = load("horse-reference.obj");
  dtx::TriMesh split;
  split.V.resize(3 * horse.F.rows(), 3);
  split.F.resize(horse.F.rows(), 3);
  for (Eigen::Index f = 0; f < horse.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      split.V.row(3 * f + k) = horse.V.row(horse.F(f, k));
      split.F(f, k) = static_cast<int>(3 * f + k);
    }
  const dtx::WeldedMesh w = dtx::weld(split);
  CHECK(w.mesh.V.rows() == horse.V.rows());
  CHECK(dtx::analyze(w.mesh).components == 1);
  CHECK(dtx::unweld(w, w.mesh.V) == split.V);
  // Same triangles up to the vertex renumbering.
  for (Eigen::Index f = 0; f < horse.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) CHECK(w.mesh.V.row(w.mesh.F(f, k)) == horse.V.row(horse.F(f, k)));
}
