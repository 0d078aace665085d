#include <catch2/catch.hpp>

#include <filesystem>

#include "dtx/atomic_file.h"
#include "dtx/error.h"
#include "dtx/hash.h"
#include "dtx/mesh.h"

namespace fs = std::filesystem;

TEST_CASE("bbox diagonal and normals of a unit right triangle") {
  dtx::TriMesh m;
  m.V.resize(3, 3);
  m.V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  m.F.resize(1, 3);
  m.F << 0, 1, 2;
  CHECK(dtx::bbox_diagonal(m.V) == Approx(std::sqrt(2.0)));
  CHECK(dtx::face_normals(m).row(0).isApprox(Eigen::RowVector3d(0, 0, 1)));
  CHECK(dtx::vertex_normals(m).row(2).isApprox(Eigen::RowVector3d(0, 0, 1)));
  CHECK(dtx::face_centroids(m).row(0).isApprox(Eigen::RowVector3d(1.0 / 3, 1.0 / 3, 0)));
}

TEST_CASE("mesh hash changes with any coordinate bit") {
  dtx::TriMesh m;
  m.V = Eigen::MatrixX3d::Random(5, 3);
  m.F.resize(1, 3);
  m.F << 0, 1, 2;
  const std::string h = dtx::hash_mesh(m);
  CHECK(h.size() == 32);
  CHECK(dtx::hash_mesh(m) == h);
  m.V(4, 2) = std::nextafter(m.V(4, 2), 2.0);
  CHECK(dtx::hash_mesh(m) != h);
}

TEST_CASE("atomic write leaves nothing behind on failure and replaces on success") {
  const fs::path dir = fs::temp_directory_path() / "dtx_core_atomic";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string path = (dir / "out.bin").string();
  dtx::write_file_atomic(path, "hello");
  CHECK(dtx::read_file(path) == "hello");
  {
    dtx::AtomicFile f(path);
    std::FILE* fp = std::fopen(f.temp_path().c_str(), "wb");
    std::fputs("partial", fp);
    std::fclose(fp);
    // destroyed without commit: the temporary vanishes, the old file stays
  }
  CHECK(dtx::read_file(path) == "hello");
  int entries = 0;
  for ([[maybe_unused]] auto& e : fs::directory_iterator(dir)) ++entries;
  CHECK(entries == 1);
  CHECK_THROWS_AS(dtx::write_file_atomic((dir / "no/such/dir/x").string(), "x"), dtx::WriteError);
  CHECK_THROWS_AS(dtx::read_file((dir / "missing").string()), dtx::InputError);
  fs::remove_all(dir);
}
