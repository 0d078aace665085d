// Correspondence without markers where the meshes overlap (issue 10, item 1).
// Prints figures; not a test. Usage: build/bench/bench_overlap [--write DIR]
//
// For each pair it prints the overlap figures (bounding-box IoU, mean / p90 /
// max distance of each mesh's vertices to the other's surface, fractions of
// the target's diagonal), the markerless fit (phase 2 from the identity: mean
// and max fitted distance, flipped triangles) and the error of the transferred
// frames against ground truth: each target vertex follows the point of the
// source rest surface it lies on (closest point, barycentric), posed. For a
// decimated copy that is the original vertex, exactly. Decimated copies also
// get the transfer from 40 markers of the vertex identity, and the difference
// between the two.
//
// Pairs: the horse onto its decimated copies (1/2, 1/4) and a remesh (1/2,
// remesh(): split, decimated, one Taubin step); the horse onto copies of horse/2 moved, rotated and
// scaled, to find where the markerless fit breaks; horse -> camel (must not
// pass); CesiumMan onto its decimated copy and a remesh.
//
// --write DIR writes DIR/horse-quarter.obj (horse/4, the test's target) and
// DIR/cesiumman-remesh.obj.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "correspond/triangle_search.h"
#include "decimate.h"
#include "shared_data.h"
#include "dtx/correspond.h"
#include "dtx/prepare.h"
#include "dtx/read.h"
#include "dtx/sample.h"
#include "dtx/transfer.h"

namespace {

using dtx::Points;
using dtx::TriMesh;

struct Source {
  std::string name;
  TriMesh rest;
  std::vector<Points> frames;
};

// Each target vertex as barycentric coordinates on a source rest triangle.
struct Embedding {
  std::vector<int> triangle;
  std::vector<Eigen::Vector3d> bary;
};

Embedding embed(const TriMesh& source, const Points& target_in_source_frame) {
  const dtx::detail::SurfaceLocator loc(source);
  Embedding e;
  for (Eigen::Index v = 0; v < target_in_source_frame.rows(); ++v) {
    const auto hit = loc.closest(target_in_source_frame.row(v).transpose());
    const Eigen::Vector3d a = source.V.row(source.F(hit.triangle, 0)), b = source.V.row(source.F(hit.triangle, 1)),
                          c = source.V.row(source.F(hit.triangle, 2));
    const Eigen::Vector3d v0 = b - a, v1 = c - a, v2 = hit.point - a;
    const double d00 = v0.dot(v0), d01 = v0.dot(v1), d11 = v1.dot(v1), d20 = v2.dot(v0), d21 = v2.dot(v1);
    const double den = d00 * d11 - d01 * d01;
    const double y = (d11 * d20 - d01 * d21) / den, z = (d00 * d21 - d01 * d20) / den;
    e.triangle.push_back(hit.triangle);
    e.bary.emplace_back(1 - y - z, y, z);
  }
  return e;
}

Points follow(const TriMesh& source, const Points& posed, const Embedding& e) {
  Points out(static_cast<Eigen::Index>(e.triangle.size()), 3);
  for (std::size_t i = 0; i < e.triangle.size(); ++i) {
    const int f = e.triangle[i];
    out.row(static_cast<Eigen::Index>(i)) = e.bary[i][0] * posed.row(source.F(f, 0)) +
                                            e.bary[i][1] * posed.row(source.F(f, 1)) +
                                            e.bary[i][2] * posed.row(source.F(f, 2));
  }
  return out;
}

struct Similarity {
  double scale = 1;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::RowVector3d t = Eigen::RowVector3d::Zero();
  Eigen::RowVector3d centre = Eigen::RowVector3d::Zero();  // scale and rotate about this point
  Points apply(const Points& P) const { return (((P.rowwise() - centre) * scale) * R.transpose()).rowwise() + (centre + t); }
  Points undo(const Points& X) const { return (((X.rowwise() - (centre + t)) * R) / scale).rowwise() + centre; }
};

using dtx_bench::spread;

struct Errors {
  double mean = 0, worst = 0;
};

// Mean and worst vertex distance between two frame lists, over `unit`.
Errors compare(const std::vector<Points>& a, const std::vector<Points>& b, double unit) {
  Errors e;
  long n = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    for (Eigen::Index v = 0; v < a[i].rows(); ++v, ++n) {
      const double d = (a[i].row(v) - b[i].row(v)).norm() / unit;
      e.mean += d;
      e.worst = std::max(e.worst, d);
    }
  if (n) e.mean /= double(n);
  return e;
}

void run_case(const Source& src, const std::string& name, const TriMesh& target_base, const Similarity& sim,
              const std::vector<int>& original, dtx::Diagnostics& quiet) {
  const TriMesh target{sim.apply(target_base.V), target_base.F};
  const dtx::Overlap o = dtx::measure_overlap(src.rest, target);
  std::printf("| %s -> %s | %ld | %.3f | %.5f / %.5f / %.4f | %.5f / %.5f / %.4f | %s |", src.name.c_str(), name.c_str(),
              long(target.V.rows()), o.bbox_iou, o.source_to_target.mean, o.source_to_target.p90,
              o.source_to_target.max, o.target_to_source.mean, o.target_to_source.p90, o.target_to_source.max,
              o.overlaps ? "yes" : "no");
  const dtx::CorrespondResult corr = dtx::correspond(src.rest, target, {}, {}, &quiet);
  std::printf(" %.5f / %.4f | %d | %.2f s |", corr.report.mean_distance, corr.report.max_distance,
              corr.report.flipped_triangles, corr.report.total_seconds);
  // Ground truth in the target's frame: the source surface point each target
  // vertex lies on (before the similarity), posed, then moved by the similarity.
  const double unit = dtx::bbox_diagonal(target.V);
  const Embedding e = embed(src.rest, target_base.V);
  std::vector<Points> truth;
  for (const Points& p : src.frames) truth.push_back(sim.apply(follow(src.rest, p, e)));
  dtx::TransferOptions opt;
  opt.measured_rotation = Eigen::Matrix3d::Identity();
  const dtx::DeformationTransfer dt(src.rest, target, corr.pairs, opt, &quiet);
  const std::vector<Points> out = dt.solve(src.frames);
  const Errors err = compare(out, truth, unit);
  std::printf(" %.3f %% / %.3f %% |", 100 * err.mean, 100 * err.worst);
  if (!original.empty() && original.front() >= 0) {
    std::vector<dtx::Marker> markers;
    for (int v : spread(target.V, 40)) markers.push_back({original[v], v});
    const dtx::CorrespondResult mc = dtx::correspond(src.rest, target, markers, {}, &quiet);
    dtx::TransferOptions mo;
    mo.measured_rotation = dtx::marker_similarity(src.rest, target, markers).rotation;
    const dtx::DeformationTransfer mdt(src.rest, target, mc.pairs, mo, &quiet);
    const std::vector<Points> mout = mdt.solve(src.frames);
    const Errors me = compare(mout, truth, unit), diff = compare(out, mout, unit);
    std::printf(" %.3f %% / %.3f %% | %.3f %% / %.3f %% |\n", 100 * me.mean, 100 * me.worst, 100 * diff.mean,
                100 * diff.worst);
  } else {
    std::printf(" | |\n");
  }
  std::fflush(stdout);
}

void write_obj(const std::string& path, const TriMesh& m, const char* comment) {
  std::ofstream f(path);
  f << "# " << comment << "\n";
  char line[128];
  for (Eigen::Index v = 0; v < m.V.rows(); ++v) {
    std::snprintf(line, sizeof line, "v %.17g %.17g %.17g\n", m.V(v, 0), m.V(v, 1), m.V(v, 2));
    f << line;
  }
  for (Eigen::Index t = 0; t < m.F.rows(); ++t) f << "f " << m.F(t, 0) + 1 << ' ' << m.F(t, 1) + 1 << ' ' << m.F(t, 2) + 1 << '\n';
}

Source cesium_man(const std::string& path, dtx::Diagnostics& quiet) {
  const dtx::Asset a = dtx::read_asset(path, quiet);
  const dtx::SceneMesh scene = dtx::scene_mesh(a);
  const dtx::WeldedMesh w = dtx::weld(scene.mesh);
  Source s{"CesiumMan", w.mesh, {}};
  for (const dtx::Clip& c : dtx::sample_animations(a, scene, {0}, {}, quiet))
    for (const Points& p : c.frames) s.frames.push_back(dtx::weld_positions(w, p));
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  std::string write_dir;
  if (argc > 2 && std::strcmp(argv[1], "--write") == 0) write_dir = argv[2];
  if (!dtx_bench::have_shared_data("bench_overlap", {"sumner/horse-reference.obj", "sumner/camel-reference.obj",
                                                     "gltf/CesiumMan/CesiumMan.glb"}))
    return 0;
  dtx::Diagnostics quiet([](const std::string&) {}, {});
  Source horse{"horse", dtx::read_mesh(dtx_bench::shared_data("sumner/horse-reference.obj"), quiet), {}};
  for (int i = 1; i <= 10; ++i) {
    char name[64];
    std::snprintf(name, sizeof name, "sumner/horse-poses/horse-%02d.obj", i);
    horse.frames.push_back(dtx::read_mesh(dtx_bench::shared_data(name), quiet).V);
  }
  const long hv = long(horse.rest.V.rows());
  const dtx_bench::Decimated half = dtx_bench::decimate(horse.rest, int(hv / 2)),
                             quarter = dtx_bench::decimate(horse.rest, int(hv / 4)),
                             remeshed = dtx_bench::remesh(horse.rest, int(hv / 2));
  const Source cesium = cesium_man(dtx_bench::shared_data("gltf/CesiumMan/CesiumMan.glb"), quiet);
  const long cv = long(cesium.rest.V.rows());
  const dtx_bench::Decimated c_half = dtx_bench::decimate(cesium.rest, int(cv / 2)),
                             c_remesh = dtx_bench::remesh(cesium.rest, int(cv / 2));
  if (!write_dir.empty()) {
    write_obj(write_dir + "/horse-quarter.obj", quarter.mesh,
              "Sumner's horse-reference.obj decimated to 1/4 (bench_overlap --write: OpenMesh quadric decimater)");
    write_obj(write_dir + "/cesiumman-remesh.obj", c_remesh.mesh,
              "CesiumMan's rest mesh (world frame) decimated to 1/2, remesh(): split, decimated, one Taubin step (bench_overlap --write)");
    std::printf("wrote %s/horse-quarter.obj, %s/cesiumman-remesh.obj\n", write_dir.c_str(), write_dir.c_str());
  }

  std::printf("| pair | target V | bbox IoU | source->target mean / p90 / max | target->source mean / p90 / max | "
              "overlaps | fit mean / max | fit flipped | correspond | markerless error mean / worst | "
              "40 markers error mean / worst | markerless - markers mean / worst |\n");
  std::printf("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
  run_case(horse, "horse/2", half.mesh, {}, half.original, quiet);
  run_case(horse, "horse/4", quarter.mesh, {}, quarter.original, quiet);
  run_case(horse, "horse remesh", remeshed.mesh, {}, remeshed.original, quiet);
  const double hd = dtx::bbox_diagonal(horse.rest.V);
  const Eigen::RowVector3d centre = 0.5 * (horse.rest.V.colwise().minCoeff() + horse.rest.V.colwise().maxCoeff());
  for (double shift : {0.01, 0.02, 0.05, 0.1}) {
    Similarity s;
    s.t = Eigen::RowVector3d(shift * hd, 0, 0);
    char name[64];
    std::snprintf(name, sizeof name, "horse/2 moved %.0f %%", 100 * shift);
    run_case(horse, name, half.mesh, s, half.original, quiet);
  }
  for (double deg : {5.0, 10.0, 20.0, 45.0}) {
    Similarity s;
    s.centre = centre;
    s.R = Eigen::AngleAxisd(deg * std::numbers::pi / 180, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
    char name[64];
    std::snprintf(name, sizeof name, "horse/2 rotated %.0f deg", deg);
    run_case(horse, name, half.mesh, s, half.original, quiet);
  }
  for (double scale : {0.9, 0.95, 1.05, 1.2}) {
    Similarity s;
    s.centre = centre;
    s.scale = scale;
    char name[64];
    std::snprintf(name, sizeof name, "horse/2 scaled %.2f", scale);
    run_case(horse, name, half.mesh, s, half.original, quiet);
  }
  const TriMesh camel = dtx::read_mesh(dtx_bench::shared_data("sumner/camel-reference.obj"), quiet);
  run_case(horse, "camel", camel, {}, {}, quiet);
  run_case(cesium, "CesiumMan/2", c_half.mesh, {}, c_half.original, quiet);
  run_case(cesium, "CesiumMan remesh", c_remesh.mesh, {}, c_remesh.original, quiet);
  return 0;
}
