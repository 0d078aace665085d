#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "dtx/error.h"
#include "dtx/read.h"
#include "read/expect_error.h"

namespace fs = std::filesystem;
using dtx_test::require_throws_with;

namespace {

std::string data(const std::string& rel) { return std::string(DTX_TEST_DATA) + "/" + rel; }

std::string write_temp(const std::string& name, const std::string& text) {
  fs::path dir = fs::path(DTX_BINARY_DIR) / "test_read_tmp";
  fs::create_directories(dir);
  fs::path p = dir / name;
  std::ofstream(p, std::ios::binary) << text;
  return p.string();
}

}  // namespace

TEST_CASE("read_mesh: Sumner horse and camel with exact counts, file order", "[read][static]") {
  dtx::Diagnostics diag;
  dtx::TriMesh horse = dtx::read_mesh(data("sumner/horse-reference.obj"), diag);
  CHECK(horse.V.rows() == 8431);
  CHECK(horse.F.rows() == 16843);
  CHECK(horse.F.minCoeff() == 0);
  CHECK(horse.F.maxCoeff() == 8430);
  dtx::TriMesh camel = dtx::read_mesh(data("sumner/camel-reference.obj"), diag);
  CHECK(camel.V.rows() == 21887);
  CHECK(camel.F.rows() == 43814);
  CHECK(diag.warnings().empty());

  // First `v` line and first `f` line of the file, read independently.
  std::ifstream in(data("sumner/horse-reference.obj"));
  std::string tag, line;
  double x = 0, y = 0, z = 0;
  bool got_v = false, got_f = false;
  int a = 0, b = 0, c = 0;
  while (std::getline(in, line) && !(got_v && got_f)) {
    std::istringstream ls(line);
    ls >> tag;
    if (tag == "v" && !got_v) {
      ls >> x >> y >> z;
      got_v = true;
    } else if (tag == "f" && !got_f) {
      std::string s1, s2, s3;
      ls >> s1 >> s2 >> s3;
      a = std::stoi(s1) - 1, b = std::stoi(s2) - 1, c = std::stoi(s3) - 1;
      got_f = true;
    }
  }
  REQUIRE(got_v);
  REQUIRE(got_f);
  CHECK(horse.V(0, 0) == Approx(x).epsilon(1e-6));
  CHECK(horse.V(0, 1) == Approx(y).epsilon(1e-6));
  CHECK(horse.V(0, 2) == Approx(z).epsilon(1e-6));
  CHECK(horse.F(0, 0) == a);
  CHECK(horse.F(0, 1) == b);
  CHECK(horse.F(0, 2) == c);
}

TEST_CASE("read_mesh: horse poses share the reference connectivity", "[read][static]") {
  dtx::Diagnostics diag;
  dtx::TriMesh ref = dtx::read_mesh(data("sumner/horse-reference.obj"), diag);
  for (int i = 1; i <= 10; ++i) {
    char name[64];
    std::snprintf(name, sizeof name, "sumner/horse-poses/horse-%02d.obj", i);
    dtx::TriMesh pose = dtx::read_mesh(data(name), diag);
    REQUIRE(pose.V.rows() == ref.V.rows());
    REQUIRE(pose.F.rows() == ref.F.rows());
    CHECK((pose.F.array() == ref.F.array()).all());
  }
}

TEST_CASE("read_mesh: non-manifold faces keep vertices as stored", "[read][static]") {
  // Three triangles sharing one edge (non-manifold), one quad, a duplicate face.
  std::string obj =
      "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nv 2 0 0\nv 2 1 0\n"
      "f 1 2 3\nf 2 1 4\nf 1 2 5\nf 2 6 7 3\nf 1 2 3\n";
  dtx::Diagnostics diag;
  dtx::TriMesh m = dtx::read_mesh(write_temp("nonmanifold.obj", obj), diag);
  REQUIRE(m.V.rows() == 7);
  REQUIRE(m.F.rows() == 6);
  CHECK(m.F.row(1) == Eigen::RowVector3i(1, 0, 3));
  CHECK(m.F.row(3) == Eigen::RowVector3i(1, 5, 6));  // quad fan
  CHECK(m.F.row(4) == Eigen::RowVector3i(1, 6, 2));
  CHECK(m.V(5, 0) == 2.0);

  // v/vt/vn forms, negative (relative) indices, CRLF line ends.
  std::string obj2 = "v 0 0 0\r\nv 1 0 0\r\nvt 0 0\r\nvn 0 0 1\r\nv 0 1 0\r\nf 1/1/1 2/1/1 3/1/1\r\nf -3//1 -1//1 -2//1\r\n";
  m = dtx::read_mesh(write_temp("forms.obj", obj2), diag);
  REQUIRE(m.F.rows() == 2);
  CHECK(m.F.row(0) == Eigen::RowVector3i(0, 1, 2));
  CHECK(m.F.row(1) == Eigen::RowVector3i(0, 2, 1));
}

TEST_CASE("read_mesh: OFF, PLY and STL", "[read][static]") {
  dtx::Diagnostics diag;
  std::string off = "OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n3 0 2 3\n";
  dtx::TriMesh m = dtx::read_mesh(write_temp("quad.off", off), diag);
  CHECK(m.V.rows() == 4);
  CHECK(m.F.rows() == 3);
  CHECK(m.V(2, 0) == 1.0);
  CHECK(m.F.row(0) == Eigen::RowVector3i(0, 1, 2));
  CHECK(m.F.row(1) == Eigen::RowVector3i(0, 2, 3));
  // Counts on the keyword line, comments, colours after the coordinates (COFF).
  m = dtx::read_mesh(write_temp("coff.off", "COFF 3 1 0\n# a comment\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n"
                                            "0 1 0 0 0 255 255\n3 2 1 0\n"),
                     diag);
  CHECK(m.V.rows() == 3);
  CHECK(m.F.row(0) == Eigen::RowVector3i(2, 1, 0));

  std::string ply =
      "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";
  m = dtx::read_mesh(write_temp("quad.ply", ply), diag);
  CHECK(m.V.rows() == 4);
  CHECK(m.F.rows() == 2);
  CHECK(m.V(3, 1) == 1.0);

  std::string stl =
      "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
      "facet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
  m = dtx::read_mesh(write_temp("two.stl", stl), diag);
  CHECK(m.F.rows() == 2);
  CHECK(m.V.rows() >= 4);

  dtx::Asset a = dtx::read_asset(write_temp("quad2.off", off), diag);
  REQUIRE(a.nodes.size() == 1);
  REQUIRE(a.meshes.size() == 1);
  REQUIRE(a.meshes[0].primitives.size() == 1);
  CHECK(a.roots == std::vector<int>{0});
  CHECK(a.nodes[0].mesh == 0);
  CHECK(a.format == "off");
  CHECK(a.document == nullptr);
  CHECK(a.meshes[0].primitives[0].triangles.rows() == 3);
}

TEST_CASE("read_mesh: malformed static meshes are refused", "[read][static][malformed]") {
  dtx::Diagnostics diag;
  require_throws_with<dtx::InputError>([&] { dtx::read_mesh(data("sumner/no-such-file.obj"), diag); },
                                       "no-such-file.obj: file not found");
  require_throws_with<dtx::InputError>(
      [&] { dtx::read_mesh(write_temp("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n"), diag); },
      "no triangles");
  require_throws_with<dtx::InputError>(
      [&] { dtx::read_mesh(write_temp("oob.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n"), diag); },
      "line 5: face references vertex 9 but only 3 vertices");
  require_throws_with<dtx::InputError>(
      [&] { dtx::read_mesh(write_temp("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"), diag); },
      "line 2: vertex 1 has a non-finite coordinate");
  require_throws_with<dtx::InputError>(
      [&] { dtx::read_mesh(write_temp("inf.off", "OFF\n3 1 0\n0 0 0\ninf 0 0\n0 1 0\n3 0 1 2\n"), diag); },
      "vertex 1 has a non-finite coordinate");
  require_throws_with<dtx::InputError>(
      [&] { dtx::read_mesh(write_temp("bad.obj", "v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n"), diag); },
      "line 2: vertex 1 has a malformed coordinate");
  require_throws_with<dtx::InputError>(
      [&] { dtx::read_mesh(write_temp("garbage.ply", "this is not a ply file\n"), diag); }, "garbage.ply");
  // OpenMesh's PLY parser would loop forever on this header (unknown keyword).
  require_throws_with<dtx::InputError>(
      [&] {
        dtx::read_mesh(write_temp("badheader.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                                   "propert_header\n0 0 0\n"),
                       diag);
      },
      "badheader.ply: malformed PLY header, line 5: unknown keyword 'propert_header'");
  require_throws_with<dtx::InputError>(
      [&] { dtx::read_mesh(write_temp("noend.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"), diag); },
      "no end_header");
  require_throws_with<dtx::UnsupportedError>([&] { dtx::read_mesh(write_temp("x.fbx", "abc"), diag); },
                                             "use read_asset for glTF, FBX and COLLADA");
  require_throws_with<dtx::UnsupportedError>([&] { dtx::read_mesh(write_temp("x.3ds", "abc"), diag); },
                                             "unsupported file type");
  dtx::ReadOptions small;
  small.max_elements = 2;
  require_throws_with<dtx::InputError>(
      [&] { dtx::read_mesh(write_temp("tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"), diag, small); },
      "vertex count exceeds the limit of 2");
  require_throws_with<dtx::InputError>(
      [&] { dtx::read_mesh(write_temp("tri.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"), diag, small); },
      "3 vertices / 1 faces exceed the limit of 2");
  // Headers promising more than the file holds (OpenMesh would loop on a failed stream).
  require_throws_with<dtx::InputError>(
      [&] { dtx::read_mesh(write_temp("huge.off", "OFF\n44444444444444444 2 0\n0 0 0\n"), diag); },
      "44444444444444444 vertices / 2 faces exceed the limit");
  require_throws_with<dtx::InputError>(
      [&] { dtx::read_mesh(write_temp("short.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n"), diag); },
      "short.off: file ends after 1 of 2 faces");
  require_throws_with<dtx::InputError>(
      [&] { dtx::read_mesh(write_temp("badface.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n"), diag); },
      "line 6: face 0 references vertex 5 (3 vertices)");
  require_throws_with<dtx::UnsupportedError>(
      [&] { dtx::read_mesh(write_temp("four.off", "4OFF\n1 0 0\n0 0 0 1\n"), diag); }, "OFF variant '4OFF'");
  require_throws_with<dtx::InputError>(
      [&] {
        dtx::read_mesh(write_temp("short.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                               "property float y\nproperty float z\nend_header\n0 0 0\n"),
                       diag);
      },
      "short.ply: PLY header promises 3 element lines, the file has 1");
  require_throws_with<dtx::InputError>(
      [&] {
        dtx::read_mesh(write_temp("short_bin.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 1000\n"
                                                   "property float x\nproperty float y\nproperty float z\nend_header\n"),
                       diag);
      },
      "promises at least 12000 bytes of data, the file has 0");
  require_throws_with<dtx::InputError>(
      [&] { dtx::read_mesh(write_temp("neg.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n"), diag); },
      "line 4: face references vertex -4 but only 3 vertices");
}
