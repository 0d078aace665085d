#pragma once
// Spatial queries on triangle sets for the correspond stage: closest point on
// a surface (optionally only triangles facing a given normal) and centroid
// radius queries. nanoflann stays behind this header.

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "dtx/mesh.h"

namespace dtx::detail {

//! Closest point to p on triangle (a, b, c) (Ericson, Real-Time Collision
//! Detection 5.1.5); works for degenerate triangles too.
Eigen::Vector3d closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                          const Eigen::Vector3d& b, const Eigen::Vector3d& c);

//! KD-tree over a point set (rows of a #P by 3 matrix, copied).
class PointTree {
 public:
  explicit PointTree(const Eigen::MatrixX3d& points);
  ~PointTree();
  PointTree(const PointTree&) = delete;
  PointTree& operator=(const PointTree&) = delete;

  int size() const { return static_cast<int>(xyz_.size() / 3); }
  const double* point(int i) const { return &xyz_[3 * static_cast<std::size_t>(i)]; }

  //! Nearest point index to q (-1 if empty); squared distance in *d2.
  int nearest(const Eigen::Vector3d& q, double* d2 = nullptr) const;

  //! Calls visit(index, squared distance) for every point within radius of q
  //! (order unspecified).
  void within(const Eigen::Vector3d& q, double radius, const std::function<void(int, double)>& visit) const;

  //! Generic bounded search: visits points in roughly nearest-first order;
  //! bound() is re-read between leaves and returns the current squared
  //! search radius (points farther than it are skipped, subtrees pruned).
  //! visit(index, squared distance) may shrink the bound.
  void search(const Eigen::Vector3d& q, const std::function<double()>& bound,
              const std::function<void(int, double)>& visit) const;

  struct Impl;

 private:
  std::vector<double> xyz_;
  std::unique_ptr<Impl> impl_;
};

//! Exact closest point on a triangle mesh surface, optionally restricted to
//! triangles whose normal is within 90 degrees of a query normal. Triangles
//! are bucketed by their bounding radius r (largest centroid-to-corner
//! distance; bucket k holds r in (r0 2^(k-1), r0 2^k]) and each bucket gets a
//! KD-tree on its centroids. Every point of a triangle lies within r of its
//! centroid, so a bucket search bounded by (best distance so far + the
//! bucket's largest r) cannot miss a closer point: the result is exact, and
//! the few large triangles no longer widen the search around small ones.
class SurfaceLocator {
 public:
  explicit SurfaceLocator(const TriMesh& mesh);
  ~SurfaceLocator();

  struct Hit {
    int triangle = -1;  //!< -1: no (valid) triangle
    Eigen::Vector3d point = Eigen::Vector3d::Zero();
    double distance = std::numeric_limits<double>::infinity();
  };

  //! Closest point on any triangle of nonzero area. `hint`: a triangle likely
  //! to be close (e.g. the previous answer), used only to start with a tight
  //! bound; the result is exact either way.
  Hit closest(const Eigen::Vector3d& p, int hint = -1) const;
  //! Closest point on triangles with dot(face normal, normal) > 0.
  Hit closest_facing(const Eigen::Vector3d& p, const Eigen::Vector3d& normal, int hint = -1) const;

  const Eigen::MatrixX3d& normals() const { return N_; }
  const Eigen::MatrixX3d& centroids() const { return C_; }
  int buckets() const { return static_cast<int>(buckets_.size()); }

 private:
  struct Bucket;
  template <class Filter>
  Hit closest_if(const Eigen::Vector3d& p, Filter&& keep, int hint) const;
  const TriMesh& mesh_;
  Eigen::MatrixX3d N_, C_;
  std::vector<double> radius_;
  std::vector<std::unique_ptr<Bucket>> buckets_;
};


}  // namespace dtx::detail
