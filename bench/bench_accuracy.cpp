// Accuracy against ground truth on different topologies (issue 16). Prints
// figures; not a test. Usage: build/bench/bench_accuracy [markers]
//
// The horse (Sumner's data) is decimated with OpenMesh's Decimater to about
// 1/2 and 1/4 of its vertices. An edge collapse keeps the surviving vertex
// where it was, so every kept vertex is a horse vertex and its ground truth in
// each pose is that horse vertex posed. Markers come from the vertex identity
// (farthest-point spread over the body). Variants put the decimated target in
// the same frame, rotated 90 deg about X and scaled x100 (a Z-up centimetre
// target), or rotated 25 deg about an oblique axis. The ten horse poses are
// transferred with the default configuration (orientation auto) and the
// paper-literal one (gradients not rotated: eq. 5 as written); errors are
// vertex distances to the ground truth after undoing the variant's
// similarity, as fractions of the horse's bounding-box diagonal.
// Then horse -> camel (107 markers): the orientation chosen and the folds.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <numbers>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "decimate.h"
#include "dtx/correspond.h"
#include "dtx/markers.h"
#include "dtx/prepare.h"
#include "dtx/read.h"
#include "dtx/transfer.h"

namespace {

using dtx::Points;

using dtx_bench::Decimated;
using dtx_bench::decimate;

using dtx_bench::spread;

struct Similarity {
  const char* name;
  double scale;
  Eigen::Matrix3d R;
  Eigen::RowVector3d t;
  Points apply(const Points& P) const { return ((scale * P) * R.transpose()).rowwise() + t; }
  Points undo(const Points& X) const { return ((X.rowwise() - t) * R) / scale; }
};

}  // namespace

int main(int argc, char** argv) {
  const std::string dir = std::string(DTX_SHARED_DATA) + "/sumner/";
  if (!std::filesystem::exists(dir + "horse-reference.obj")) {
    std::printf("bench_accuracy: skipped, %s is absent (Sumner's horse and camel)\n", dir.c_str());
    return 0;
  }
  const int marker_count = argc > 1 ? std::max(3, std::atoi(argv[1])) : 40;
  dtx::Diagnostics quiet([](const std::string&) {}, {});
  const dtx::TriMesh horse = dtx::read_mesh(dir + "horse-reference.obj", quiet);
  std::vector<Points> poses;
  for (int i = 1; i <= 10; ++i) {
    char name[64];
    std::snprintf(name, sizeof name, "horse-poses/horse-%02d.obj", i);
    poses.push_back(dtx::read_mesh(dir + name, quiet).V);
  }
  const double unit = dtx::bbox_diagonal(horse.V);
  int source_folds = 0;
  for (const Points& p : poses) source_folds = std::max(source_folds, dtx::flipped_triangles(horse, p));

  const std::vector<Similarity> variants = {
      {"same frame", 1.0, Eigen::Matrix3d::Identity(), Eigen::RowVector3d::Zero()},
      {"90 deg about X, x100", 100.0, Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix(),
       Eigen::RowVector3d(10, -20, 30)},
      {"25 deg oblique", 1.0,
       Eigen::AngleAxisd(25.0 * std::numbers::pi / 180, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix(),
       Eigen::RowVector3d(0.1, 0.2, -0.3)}};
  std::printf("horse %ld vertices, %ld triangles; %d markers; source folds (max over poses) %d\n",
              long(horse.V.rows()), long(horse.F.rows()), marker_count, source_folds);
  std::printf("| target | variant | orientation (measured deg) | default mean | default worst | paper-literal mean | "
              "paper-literal worst | folds default / literal |\n");
  std::printf("| --- | --- | --- | --- | --- | --- | --- | --- |\n");
  for (const double fraction : {0.5, 0.25}) {
    const int keep = static_cast<int>(std::lround(fraction * double(horse.V.rows())));
    const Decimated dec = decimate(horse, keep);
    double moved = 0;
    for (Eigen::Index v = 0; v < dec.mesh.V.rows(); ++v)
      moved = std::max(moved, (dec.mesh.V.row(v) - horse.V.row(dec.original[v])).norm());
    if (moved != 0) std::printf("warning: decimation moved a kept vertex by %g\n", moved);
    std::vector<dtx::Marker> markers;
    for (int v : spread(dec.mesh.V, marker_count)) markers.push_back({dec.original[v], v});
    for (const Similarity& sim : variants) {
      const dtx::TriMesh target{sim.apply(dec.mesh.V), dec.mesh.F};
      const dtx::CorrespondResult corr = dtx::correspond(horse, target, markers, {}, &quiet);
      double mean[2] = {0, 0}, worst[2] = {0, 0};
      int folds[2] = {0, 0};
      dtx::OrientationChoice choice;
      for (int config = 0; config < 2; ++config) {
        dtx::TransferOptions opt;
        opt.measured_rotation = dtx::marker_similarity(horse, target, markers).rotation;
        opt.orientation = config == 0 ? dtx::Orientation::Auto : dtx::Orientation::Identity;
        const dtx::DeformationTransfer dt(horse, target, corr.pairs, opt, &quiet);
        if (config == 0) choice = dt.stats().orientation;
        const std::vector<Points> out = dt.solve(poses);
        long n = 0;
        for (std::size_t i = 0; i < poses.size(); ++i) {
          const Points back = sim.undo(out[i]);
          folds[config] = std::max(folds[config], dtx::flipped_triangles(target, out[i]));
          for (Eigen::Index v = 0; v < back.rows(); ++v, ++n) {
            const double e = (back.row(v) - poses[i].row(dec.original[v])).norm() / unit;
            mean[config] += e;
            worst[config] = std::max(worst[config], e);
          }
        }
        mean[config] /= double(n);
      }
      std::printf("| horse/%d (%ld V) | %s | %s (%.2f) | %.3f %% | %.3f %% | %.3f %% | %.3f %% | %d / %d |\n",
                  int(std::lround(1 / fraction)), long(target.V.rows()), sim.name, dtx::orientation_name(choice.used),
                  choice.measured_degrees, 100 * mean[0], 100 * worst[0], 100 * mean[1], 100 * worst[1], folds[0],
                  folds[1]);
    }
  }

  // Horse -> camel with the paper's 107 markers.
  const dtx::TriMesh camel = dtx::read_mesh(dir + "camel-reference.obj", quiet);
  std::vector<dtx::Marker> markers;
  for (const dtx::MarkerSpec& m : dtx::read_markers(dir + "horse-camel.cons").markers)
    markers.push_back({m.source.vertex, m.target.vertex});
  const dtx::CorrespondResult corr = dtx::correspond(horse, camel, markers, {}, &quiet);
  std::printf("\nhorse -> camel: fit mean distance %.5f, max %.5f (of the camel's diagonal), %ld pairs, "
              "fit flipped %d\n",
              corr.report.mean_distance, corr.report.max_distance, long(corr.pairs.size()), corr.report.flipped_triangles);
  const Eigen::Matrix3d marker_rotation = dtx::marker_similarity(horse, camel, markers).rotation;
  struct Config {
    const char* name;
    dtx::Orientation orientation;
    bool markers;
  };
  for (const Config& c : {Config{"auto (markers)", dtx::Orientation::Auto, true},
                          Config{"identity (paper-literal)", dtx::Orientation::Identity, true},
                          Config{"fitted to centroids (before)", dtx::Orientation::Fitted, false},
                          Config{"fitted to markers", dtx::Orientation::Fitted, true}}) {
    dtx::TransferOptions opt;
    opt.orientation = c.orientation;
    if (c.markers) opt.measured_rotation = marker_rotation;
    const dtx::DeformationTransfer dt(horse, camel, corr.pairs, opt, &quiet);
    int folds = 0;
    for (const Points& p : dt.solve(poses)) folds = std::max(folds, dtx::flipped_triangles(camel, p));
    const dtx::OrientationChoice& o = dt.stats().orientation;
    std::printf("  %-30s measured %.2f deg (%.2f from an axis rotation) -> %s, %.2f deg; camel folds max %d "
                "(horse poses %d)\n",
                c.name, o.measured_degrees, o.snap_degrees, dtx::orientation_name(o.used), o.used_degrees, folds,
                source_folds);
  }
  return 0;
}
