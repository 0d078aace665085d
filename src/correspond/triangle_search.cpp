#include "triangle_search.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <thread>

#include <nanoflann.hpp>

namespace dtx::detail {

Eigen::Vector3d closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                          const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double den = d1 - d3;
    return den > 0 ? Eigen::Vector3d(a + (d1 / den) * ab) : a;
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double den = d2 - d6;
    return den > 0 ? Eigen::Vector3d(a + (d2 / den) * ac) : a;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double den = (d4 - d3) + (d5 - d6);
    return den > 0 ? Eigen::Vector3d(b + ((d4 - d3) / den) * (c - b)) : b;
  }
  const double sum = va + vb + vc;
  if (!(sum > 0)) return a;  // degenerate: handled by the edge cases above in practice
  const double v = vb / sum, w = vc / sum;
  return a + ab * v + ac * w;
}

namespace {

struct Cloud {
  const std::vector<double>* xyz;
  std::size_t kdtree_get_point_count() const { return xyz->size() / 3; }
  double kdtree_get_pt(std::size_t i, std::size_t d) const { return (*xyz)[3 * i + d]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};

using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Cloud>, Cloud, 3, uint32_t>;

// nanoflann result-set protocol, forwarding to callbacks.
struct CallbackResult {
  const std::function<double()>* bound;
  const std::function<void(int, double)>* visit;
  bool full() const { return true; }
  double worstDist() const { return (*bound)(); }
  bool addPoint(double d2, uint32_t index) {
    (*visit)(static_cast<int>(index), d2);
    return true;
  }
};

struct RadiusCallback {
  double radius2;
  const std::function<void(int, double)>* visit;
  bool full() const { return true; }
  double worstDist() const { return radius2; }
  bool addPoint(double d2, uint32_t index) {
    if (d2 <= radius2) (*visit)(static_cast<int>(index), d2);
    return true;
  }
};

}  // namespace

struct PointTree::Impl {
  Cloud cloud;
  Tree tree;
  explicit Impl(const std::vector<double>* xyz)
      : cloud{xyz}, tree(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(10)) {}
};

PointTree::PointTree(const Eigen::MatrixX3d& points) : xyz_(3 * static_cast<std::size_t>(points.rows())) {
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    for (int d = 0; d < 3; ++d) xyz_[3 * i + d] = points(i, d);
  if (points.rows() > 0) impl_ = std::make_unique<Impl>(&xyz_);
}

PointTree::~PointTree() = default;

int PointTree::nearest(const Eigen::Vector3d& q, double* d2) const {
  if (!impl_) return -1;
  uint32_t index = 0;
  double dist = 0;
  nanoflann::KNNResultSet<double, uint32_t> result(1);
  result.init(&index, &dist);
  impl_->tree.findNeighbors(result, q.data(), nanoflann::SearchParams());
  if (result.size() == 0) return -1;
  if (d2) *d2 = dist;
  return static_cast<int>(index);
}

void PointTree::within(const Eigen::Vector3d& q, double radius,
                       const std::function<void(int, double)>& visit) const {
  if (!impl_) return;
  RadiusCallback result{radius * radius, &visit};
  impl_->tree.findNeighbors(result, q.data(), nanoflann::SearchParams());
}

void PointTree::search(const Eigen::Vector3d& q, const std::function<double()>& bound,
                       const std::function<void(int, double)>& visit) const {
  if (!impl_) return;
  CallbackResult result{&bound, &visit};
  impl_->tree.findNeighbors(result, q.data(), nanoflann::SearchParams());
}

struct SurfaceLocator::Bucket {
  std::vector<int> triangles;
  double r_max = 0;
  std::unique_ptr<PointTree> tree;
};

SurfaceLocator::SurfaceLocator(const TriMesh& mesh)
    : mesh_(mesh), N_(face_normals(mesh)), C_(face_centroids(mesh)), radius_(mesh.F.rows(), 0.0) {
  std::vector<int> live;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    if (N_(f, 0) == 0 && N_(f, 1) == 0 && N_(f, 2) == 0) continue;  // zero area: never closest
    for (int k = 0; k < 3; ++k) radius_[f] = std::max(radius_[f], (mesh.V.row(mesh.F(f, k)) - C_.row(f)).norm());
    live.push_back(static_cast<int>(f));
  }
  if (live.empty()) return;
  std::vector<double> r;
  for (int f : live) r.push_back(radius_[f]);
  std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
  const double r0 = std::max(2 * r[r.size() / 2], std::numeric_limits<double>::min());
  for (int f : live) {
    const int k = radius_[f] <= r0 ? 0 : static_cast<int>(std::ceil(std::log2(radius_[f] / r0)));
    while (static_cast<int>(buckets_.size()) <= k) buckets_.push_back(std::make_unique<Bucket>());
    buckets_[k]->triangles.push_back(f);
    buckets_[k]->r_max = std::max(buckets_[k]->r_max, radius_[f]);
  }
  std::erase_if(buckets_, [](const std::unique_ptr<Bucket>& b) { return b->triangles.empty(); });
  for (auto& b : buckets_) {
    Eigen::MatrixX3d c(b->triangles.size(), 3);
    for (std::size_t i = 0; i < b->triangles.size(); ++i) c.row(i) = C_.row(b->triangles[i]);
    b->tree = std::make_unique<PointTree>(c);
  }
}

SurfaceLocator::~SurfaceLocator() = default;

template <class Filter>
SurfaceLocator::Hit SurfaceLocator::closest_if(const Eigen::Vector3d& p, Filter&& keep, int hint) const {
  Hit hit;
  if (hint >= 0 && hint < static_cast<int>(radius_.size()) && radius_[hint] > 0 && keep(hint)) {
    const Eigen::Vector3d x = closest_point_on_triangle(p, mesh_.V.row(mesh_.F(hint, 0)), mesh_.V.row(mesh_.F(hint, 1)),
                                                        mesh_.V.row(mesh_.F(hint, 2)));
    hit = {hint, x, (x - p).norm()};
  }
  for (const auto& bucket : buckets_) {  // bucket 0, the bulk of the triangles, first: it tightens the bound
    const double r_max = bucket->r_max;
    const std::vector<int>& tris = bucket->triangles;
    auto bound = [&] {
      const double r = hit.distance + r_max;
      return std::isfinite(r) ? r * r : std::numeric_limits<double>::max();
    };
    auto visit = [&](int i, double centroid_d2) {
      const int f = tris[i];
      const double r = hit.distance + radius_[f];
      if (std::isfinite(r) && centroid_d2 > r * r) return;
      if (!keep(f)) return;
      const Eigen::Vector3d a = mesh_.V.row(mesh_.F(f, 0)), b = mesh_.V.row(mesh_.F(f, 1)),
                            c = mesh_.V.row(mesh_.F(f, 2));
      const Eigen::Vector3d x = closest_point_on_triangle(p, a, b, c);
      const double d = (x - p).norm();
      if (d < hit.distance) {
        hit.distance = d;
        hit.point = x;
        hit.triangle = f;
      }
    };
    bucket->tree->search(p, bound, visit);
  }
  return hit;
}

SurfaceLocator::Hit SurfaceLocator::closest(const Eigen::Vector3d& p, int hint) const {
  return closest_if(p, [](int) { return true; }, hint);
}

SurfaceLocator::Hit SurfaceLocator::closest_facing(const Eigen::Vector3d& p, const Eigen::Vector3d& normal,
                                                   int hint) const {
  return closest_if(p, [&](int f) { return N_.row(f).dot(normal) > 0; }, hint);
}

}  // namespace dtx::detail
