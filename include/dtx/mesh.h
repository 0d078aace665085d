#pragma once
//! \file mesh.h
//! The triangle mesh every solver stage works on.

#include <Eigen/Core>

namespace dtx {

using Points = Eigen::MatrixX3d;     //!< #V by 3 vertex positions
using Triangles = Eigen::MatrixX3i;  //!< #F by 3 vertex indices (0-based, counter-clockwise)

//! Indexed triangle mesh: V #V by 3 positions, F #F by 3 indices into V.
struct TriMesh {
  Points V;
  Triangles F;
};

//! Length of the diagonal of the axis-aligned bounding box of V (0 if empty).
double bbox_diagonal(const Points& V);

//! Unit face normals, #F by 3 (zero rows for zero-area triangles).
Eigen::MatrixX3d face_normals(const TriMesh& mesh);

//! Area-weighted vertex normals, #V by 3, normalized (zero rows where undefined).
Eigen::MatrixX3d vertex_normals(const TriMesh& mesh);

//! Face centroids, #F by 3.
Eigen::MatrixX3d face_centroids(const TriMesh& mesh);

}  // namespace dtx
