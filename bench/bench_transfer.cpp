// Deformation transfer engine benchmark (a program, not a test).
//
//   bench_transfer [LEVEL...] [--frames N] [--threads N] [--blas-threads N]
//                  [--solve-blas-threads N] [--block N]
//
// Target: the camel (DTX_SHARED_DATA/sumner/camel-reference.obj) Loop-
// subdivided LEVEL times (default levels: 0 2), self-transfer with the
// identity correspondence and synthetic frames (smooth bends and twists plus
// a rigid motion). Prints system build, factorization, and per-frame solve
// times for one call with 10 frames and one with N frames (default 100),
// plus peak RSS. Peak RSS only grows: run one level per process to read each
// level's own peak.

#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <OpenMesh/Tools/Subdivider/Uniform/LoopT.hh>

#include "dtx/error.h"
#include "dtx/read.h"
#include "dtx/transfer.h"
#include "shared_data.h"

namespace {

struct DoubleTraits : OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;
  using Normal = OpenMesh::Vec3d;
};
using OMesh = OpenMesh::TriMesh_ArrayKernelT<DoubleTraits>;

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double cpu_seconds() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return double(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) + 1e-6 * double(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
}

double peak_rss_gib() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return double(ru.ru_maxrss) / (1024.0 * 1024.0);  // ru_maxrss is in KiB on Linux
}

dtx::TriMesh loop_subdivide(const dtx::TriMesh& in, int levels) {
  if (levels == 0) return in;
  OMesh m;
  omerr().disable();  // add_face reports each refused non-manifold triangle; counted below instead
  std::vector<OMesh::VertexHandle> vh;
  vh.reserve(in.V.rows());
  for (Eigen::Index i = 0; i < in.V.rows(); ++i) vh.push_back(m.add_vertex({in.V(i, 0), in.V(i, 1), in.V(i, 2)}));
  long refused = 0;
  for (Eigen::Index f = 0; f < in.F.rows(); ++f)
    if (!m.add_face(vh[in.F(f, 0)], vh[in.F(f, 1)], vh[in.F(f, 2)]).is_valid()) ++refused;
  if (refused) std::printf("  (OpenMesh refused %ld non-manifold triangles before subdividing)\n", refused);
  OpenMesh::Subdivider::Uniform::LoopT<OMesh, double> loop;
  loop.attach(m);
  loop(static_cast<size_t>(levels));
  loop.detach();
  dtx::TriMesh out;
  out.V.resize(static_cast<Eigen::Index>(m.n_vertices()), 3);
  for (auto v : m.vertices()) {
    const auto& p = m.point(v);
    out.V.row(v.idx()) << p[0], p[1], p[2];
  }
  out.F.resize(static_cast<Eigen::Index>(m.n_faces()), 3);
  for (auto f : m.faces()) {
    int k = 0;
    for (auto v : m.fv_range(f)) out.F(f.idx(), k++) = v.idx();
  }
  return out;
}

// Frame i: bend about the long axis and twist, amplitudes varying with i,
// then a rigid rotation about z and a translation.
dtx::Points synthetic_frame(const dtx::Points& V, int i) {
  const Eigen::RowVector3d lo = V.colwise().minCoeff(), hi = V.colwise().maxCoeff();
  const Eigen::RowVector3d c = (lo + hi) / 2, ext = hi - lo;
  const double bend = 0.6 * std::sin(0.37 * i + 0.2), twist = 0.5 * std::cos(0.23 * i), yaw = 0.05 * i;
  dtx::Points X(V.rows(), 3);
  for (Eigen::Index k = 0; k < V.rows(); ++k) {
    const Eigen::RowVector3d p = (V.row(k) - c).cwiseQuotient(ext);  // about [-0.5, 0.5]^3
    const double a = bend * p[0], b = twist * p[0];
    const double y = std::cos(b) * p[1] - std::sin(b) * p[2], z = std::sin(b) * p[1] + std::cos(b) * p[2];
    const double x1 = std::cos(a) * p[0] - std::sin(a) * y, y1 = std::sin(a) * p[0] + std::cos(a) * y;
    const Eigen::RowVector3d q = Eigen::RowVector3d(x1, y1, z).cwiseProduct(ext);
    X.row(k) << std::cos(yaw) * q[0] - std::sin(yaw) * q[1] + c[0] + 0.01 * i * ext[0],
        std::sin(yaw) * q[0] + std::cos(yaw) * q[1] + c[1], q[2] + c[2];
  }
  return X;
}

void run_level(const dtx::TriMesh& camel, int level, int frames, const dtx::TransferOptions& options) {
  double t0 = now();
  const dtx::TriMesh mesh = loop_subdivide(camel, level);
  const double t_sub = now() - t0;
  std::printf("\n== camel, Loop level %d: %ld vertices, %ld triangles (subdivision %.2f s)\n", level,
              long(mesh.V.rows()), long(mesh.F.rows()), t_sub);

  t0 = now();
  const double c0 = cpu_seconds();
  const dtx::DeformationTransfer dt(mesh, mesh, dtx::identity_correspondence(mesh, mesh), options);
  const double t_ctor = now() - t0;
  const dtx::TransferStats& s = dt.stats();
  std::printf("  unknowns %d, matrix nonzeros %ld, factor nonzeros %ld (%.1f per row)\n", s.unknowns,
              s.matrix_nonzeros, s.factor_nonzeros, double(s.factor_nonzeros) / std::max(1, s.unknowns));
  std::printf("  system build     %8.3f s\n", s.build_seconds);
  std::printf("  factorization    %8.3f s\n", s.factor_seconds);
  std::printf("  constructor      %8.3f s (total; %.3f s CPU over all threads)\n", t_ctor, cpu_seconds() - c0);
  std::printf("  peak RSS after factorization %.2f GiB\n", peak_rss_gib());

  for (int n : {10, frames}) {
    std::vector<dtx::Points> in;
    in.reserve(n);
    for (int i = 0; i < n; ++i) in.push_back(synthetic_frame(mesh.V, i));
    const dtx::TransferStats before = dt.stats();
    t0 = now();
    const double c1 = cpu_seconds();
    const auto out = dt.solve(in);
    const double t = now() - t0, cpu = cpu_seconds() - c1;
    double worst = 0;
    for (int i = 0; i < n; ++i) worst = std::max(worst, (out[i] - in[i]).rowwise().norm().maxCoeff());
    std::printf("  solve %4d frames %8.3f s = %8.2f ms/frame (worst self-transfer error %.1e of bbox diagonal)\n",
                n, t, 1e3 * t / n, worst / dtx::bbox_diagonal(mesh.V));
    std::printf("      per frame: rhs %.2f ms, back-substitution %.2f ms, anchoring/output %.2f ms; CPU %.2f ms\n",
                1e3 * (s.rhs_seconds - before.rhs_seconds) / n, 1e3 * (s.backsub_seconds - before.backsub_seconds) / n,
                1e3 * (s.finish_seconds - before.finish_seconds) / n, 1e3 * cpu / n);
  }
  {
    // Streaming: the same output buffers reused call after call.
    std::vector<dtx::Points> in, out;
    for (int i = 0; i < 10; ++i) in.push_back(synthetic_frame(mesh.V, i));
    dt.solve(in, out);
    const int calls = std::max(1, frames / 10);
    t0 = now();
    const double c1 = cpu_seconds();
    for (int r = 0; r < calls; ++r) dt.solve(in, out);
    const double t = now() - t0, cpu = cpu_seconds() - c1;
    std::printf("  solve %d x 10 frames into reused outputs: %8.2f ms/frame, CPU %.2f ms/frame\n", calls,
                1e3 * t / (10.0 * calls), 1e3 * cpu / (10.0 * calls));
  }
  std::printf("  peak RSS %.2f GiB\n", peak_rss_gib());
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> levels;
  int frames = 100;
  dtx::TransferOptions options;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--frames" && i + 1 < argc) frames = std::atoi(argv[++i]);
    else if (a == "--threads" && i + 1 < argc) options.threads = std::atoi(argv[++i]);
    else if (a == "--blas-threads" && i + 1 < argc) options.blas_threads = std::atoi(argv[++i]);
    else if (a == "--solve-blas-threads" && i + 1 < argc) options.solve_blas_threads = std::atoi(argv[++i]);
    else if (a == "--block" && i + 1 < argc) options.block_frames = std::atoi(argv[++i]);
    else levels.push_back(std::atoi(a.c_str()));
  }
  if (levels.empty()) levels = {0, 2};
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  if (!dtx_bench::have_shared_data("bench_transfer", {"sumner/camel-reference.obj"})) return 0;
  try {
    dtx::Diagnostics diag;
    const double t0 = now();
    const dtx::TriMesh camel = dtx::read_mesh(dtx_bench::shared_data("sumner/camel-reference.obj"), diag);
    std::printf("camel-reference.obj read in %.3f s; block_frames %d, threads %d (0 = all), blas_threads %d, "
                "solve_blas_threads %d (0 = OpenBLAS default)\n",
                now() - t0, options.block_frames, options.threads, options.blas_threads, options.solve_blas_threads);
    for (int level : levels) run_level(camel, level, frames, options);
  } catch (const dtx::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
