#pragma once
//! \file prepare.h
//! Prepare stage: turn a render mesh (split at UV/normal seams) into a solver
//! mesh, and report defects (components, degenerate/duplicate triangles,
//! non-manifold edges) without ever failing on them.

#include <utility>
#include <vector>

#include "dtx/mesh.h"

namespace dtx {

//! A welded solver mesh with maps in both directions.
struct WeldedMesh {
  TriMesh mesh;                  //!< welded vertices, triangles re-indexed
  std::vector<int> to_welded;    //!< #V_original: welded index of each original vertex
  std::vector<int> to_original;  //!< #V_welded: first original vertex merged into it
};

//! Merges vertices whose positions are equal within relative_tolerance times
//! the bounding-box diagonal. Triangles keep their order and orientation
//! (none are removed, so triangle f of the result is triangle f of the input;
//! a triangle whose corners merge keeps the repeated index). Welded vertices
//! are numbered in order of their first original vertex and sit at its
//! position. Expected O(#V) (uniform grid hash); non-finite positions are
//! never merged. A tolerance <= 0 merges exactly equal positions only.
WeldedMesh weld(const TriMesh& mesh, double relative_tolerance = 1e-6);

//! Positions in the original layout from positions of the welded vertices
//! (#V_welded by 3 -> #V_original by 3).
Points unweld(const WeldedMesh& welded, const Points& welded_positions);

//! Positions of the welded vertices from positions in the original layout
//! (takes each welded vertex's first original vertex).
Points weld_positions(const WeldedMesh& welded, const Points& original_positions);

struct MeshReport {
  int vertices = 0;
  int triangles = 0;
  int components = 0;             //!< connected components of the triangle graph (shared vertices)
  int degenerate_triangles = 0;   //!< repeated index or zero area (relative to bbox)
  int duplicate_triangles = 0;    //!< same vertex set as an earlier triangle
  int non_manifold_edges = 0;     //!< edges with more than two incident triangles
  int boundary_edges = 0;
  int unreferenced_vertices = 0;
  int edges = 0;              //!< distinct undirected edges of the valid triangles
  int invalid_triangles = 0;  //!< an index outside 0..#V-1 (also counted as degenerate)
};

//! Counts the defects listed in MeshReport. Never throws on bad geometry.
//! Triangles with an invalid index are left out of every other count; those
//! with a repeated index are left out of the edge counts.
MeshReport analyze(const TriMesh& mesh);

//! Folded triangles: those with an edge neighbour whose normal in `posed`
//! (#V by 3, same triangles) makes more than 90 degrees with theirs, where
//! it did not at rest (inverted triangles, spikes, creases sharper than a
//! right angle). Rigid motion folds nothing. Zero-area triangles are not
//! counted.
int flipped_triangles(const TriMesh& rest, const Points& posed);

//! flipped_triangles for many poses of one rest mesh: the edge neighbours and
//! their rest normals are found once (the mesh is referenced, not copied: it
//! must outlive the counter); count() costs one normal per triangle.
class FoldCounter {
 public:
  explicit FoldCounter(const TriMesh& rest);
  //! flipped_triangles(rest, posed); 0 when posed has another vertex count. Thread-safe.
  int count(const Points& posed) const;

 private:
  const TriMesh& rest_;
  std::vector<std::pair<int, int>> pairs_;  // edge neighbours not folded at rest
};

//! Component id per triangle (triangles sharing a vertex are connected);
//! ids are 0..count-1 in order of first appearance. A triangle with an
//! invalid index forms a component of its own.
std::vector<int> triangle_components(const TriMesh& mesh, int* count = nullptr);

}  // namespace dtx
