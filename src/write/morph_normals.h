#pragma once
// Internal: normals (and tangents) that follow a deformation. Each original
// vertex's normal is rotated by the rotation that best maps a set of its
// triangles at rest onto the same triangles deformed (exact for rigid
// motions), corrected so that the set's area-weighted normal maps exactly onto
// its deformed counterpart. The set is
// the vertex's own triangles when it is flat-shaded (its normal equals theirs),
// else the triangles around its welded position whose rest normals lie within
// 60 degrees of its normal, so seam-split copies keep their own normals and
// creases stay sharp.

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "dtx/mesh.h"

namespace dtx {

//! Vertex indices merged where positions agree within tolerance (absolute):
//! #V entries, the smallest original index of each group.
std::vector<int> weld_by_position(const Points& V, double tolerance);

class NormalRotator {
 public:
  //! rest: the mesh at rest (unwelded); normals: #V by 3 unit rest normals
  //! in the same space (zero rows: no normal); tolerance: absolute weld tolerance.
  NormalRotator(const TriMesh& rest, const Eigen::MatrixX3d& normals, double tolerance);

  //! One rotation per vertex taking rest to `deformed` (#V by 3).
  std::vector<Eigen::Quaterniond> rotations(const Points& deformed) const;

 private:
  Triangles F_;  // welded
  std::vector<int> set_of_;         // per vertex: its set of triangles, -1 if none (identity)
  std::vector<int> start_, faces_;  // per set: faces_[start_[k] .. start_[k+1])
  Eigen::MatrixX3d rest_sum_;       // per set: area-weighted rest normal
  std::vector<Eigen::Matrix3d> rest_frames_;  // per welded triangle: two edges and a scaled normal
};

}  // namespace dtx
