// The mirror plane of the marker editor (docs/markers.md, "Mirror"): the
// bounding-box-centre plane of the axis whose reflection fits best. Rest
// meshes exported from DCC tools are nearly always modelled symmetric about
// one coordinate plane through their middle, so three candidates suffice and
// no general (rotated) plane search is needed.

#include <algorithm>
#include <cmath>
#include <limits>

#include "triangle_search.h"
#include "dtx/error.h"
#include "dtx/markers.h"

namespace dtx {

SymmetryPlane symmetry_plane(const TriMesh& mesh) {
  const Points& V = mesh.V;
  if (V.rows() == 0) throw CorrespondenceError("symmetry_plane: the mesh has no vertices");
  const Eigen::RowVector3d lo = V.colwise().minCoeff(), hi = V.colwise().maxCoeff();
  const Eigen::RowVector3d centre = 0.5 * (lo + hi);
  const double diagonal = std::max((hi - lo).norm(), std::numeric_limits<double>::min());
  const detail::PointTree tree(V);
  const Eigen::Index stride = std::max<Eigen::Index>(1, V.rows() / 4000);
  SymmetryPlane best;
  best.score = std::numeric_limits<double>::infinity();
  for (int axis = 0; axis < 3; ++axis) {
    double sum = 0;
    long n = 0;
    for (Eigen::Index i = 0; i < V.rows(); i += stride, ++n) {
      Eigen::Vector3d q = V.row(i).transpose();
      q[axis] = 2 * centre[axis] - q[axis];
      double d2 = 0;
      tree.nearest(q, &d2);
      sum += std::sqrt(d2);
    }
    const double score = sum / static_cast<double>(n) / diagonal;
    if (score < best.score) best = {axis, centre[axis], score};
  }
  return best;
}

}  // namespace dtx
