#include <catch2/catch.hpp>

#include "dtx/error.h"
#include "dtx/markers.h"
#include "dtx/read.h"
#include "fixtures.h"

using namespace dtx;
using Catch::Matchers::Contains;

namespace {

WeldedMesh sphere() { return test::identity_weld(test::icosphere(1)); }

}  // namespace

TEST_CASE("parse_markers: JSON with indices, positions and names", "[correspond][markers]") {
  const MarkerFile f = parse_markers(R"({"format": "dtx-markers", "version": 1, "markers": [
      {"name": "nose", "source": 3, "target": [0.5, -1, 2e-3]},
      {"source": [1, 2, 3], "target": 7}]})",
                                     "m.json");
  REQUIRE(f.markers.size() == 2);
  CHECK(f.path == "m.json");
  CHECK(f.markers[0].name == "nose");
  CHECK(f.markers[0].source.vertex == 3);
  CHECK(f.markers[0].target.vertex == -1);
  CHECK(f.markers[0].target.position.isApprox(Eigen::Vector3d(0.5, -1, 2e-3)));
  CHECK(f.markers[1].source.vertex == -1);
  CHECK(f.markers[1].target.vertex == 7);
}

TEST_CASE("parse_markers: .cons format", "[correspond][markers]") {
  const MarkerFile f = parse_markers("3\n1, 2\n 4,5 \r\n6 7\n", "a.cons");
  REQUIRE(f.markers.size() == 3);
  CHECK(f.markers[1].source.vertex == 4);
  CHECK(f.markers[1].target.vertex == 5);
  CHECK(f.markers[2].target.vertex == 7);
  CHECK_THROWS_WITH(parse_markers("4\n1, 2\n", "a.cons"), Contains("a.cons") && Contains("announces 4"));
  CHECK_THROWS_WITH(parse_markers("2\n1, x\n3, 4\n", "a.cons"), Contains("a.cons:2"));
  CHECK_THROWS_WITH(parse_markers("1\n1, 2, 3\n", "a.cons"), Contains("SRC, TGT"));
  CHECK_THROWS_AS(parse_markers("", "a.cons"), InputError);
}

TEST_CASE("parse_markers: malformed JSON and wrong types are InputError naming the file", "[correspond][markers]") {
  CHECK_THROWS_AS(parse_markers("{\"markers\": [", "bad.json"), InputError);
  CHECK_THROWS_WITH(parse_markers("{\"markers\": [", "bad.json"), Contains("bad.json") && Contains("malformed JSON"));
  CHECK_THROWS_WITH(parse_markers(R"({"markers": [{"source": 1}]})", "m.json"),
                    Contains("m.json") && Contains("markers[0]") && Contains("target"));
  CHECK_THROWS_WITH(parse_markers(R"({"markers": [{"source": -1, "target": 2}]})", "m.json"), Contains("markers[0].source"));
  CHECK_THROWS_WITH(parse_markers(R"({"markers": [{"source": [1, 2], "target": 2}]})", "m.json"), Contains("3 numbers"));
  CHECK_THROWS_WITH(parse_markers(R"({"markers": [{"source": "a", "target": 2}]})", "m.json"), Contains("vertex index"));
  CHECK_THROWS_WITH(parse_markers(R"({"markers": [{"sorce": 1, "source": 1, "target": 2}]})", "m.json"),
                    Contains("unknown key \"sorce\""));
  CHECK_THROWS_WITH(parse_markers(R"({"version": 2, "markers": []})", "m.json"), Contains("version"));
  CHECK_THROWS_WITH(parse_markers(R"([1, 2])", "m.json"), Contains("top level"));
}

TEST_CASE("resolve_markers: indices through the weld map, positions snapped", "[correspond][markers]") {
  const WeldedMesh s = sphere();
  WeldedMesh t = sphere();
  // Pretend the target file had every vertex duplicated: original 2i and 2i+1 -> welded i.
  t.to_welded.clear();
  for (int i = 0; i < t.mesh.V.rows(); ++i) {
    t.to_welded.push_back(i);
    t.to_welded.push_back(i);
  }
  MarkerFile f;
  f.path = "m.json";
  f.markers.push_back({"a", {0, {}}, {1, {}}});  // original 1 -> welded 0
  f.markers.push_back({"b", {5, {}}, {21, {}}});
  MarkerSpec c;
  c.source.position = s.mesh.V.row(9).transpose() * 1.01;  // near vertex 9
  c.target.vertex = 8;
  f.markers.push_back(c);
  f.markers.push_back({"a again", {0, {}}, {0, {}}});  // same pair (original 0 -> welded 0): merged
  const auto r = resolve_markers(f, s, t);
  REQUIRE(r.size() == 3);
  CHECK(r[0] == Marker{0, 0});
  CHECK(r[1] == Marker{5, 10});
  CHECK(r[2] == Marker{9, 4});
  CHECK(hash_markers(r) == hash_markers({r[2], r[0], r[1]}));
  CHECK(hash_markers(r) != hash_markers({r[0], r[1], {9, 5}}));
}

TEST_CASE("resolve_markers refuses each bad case with a CorrespondenceError naming the file", "[correspond][markers]") {
  const WeldedMesh s = sphere(), t = sphere();
  const int n = static_cast<int>(s.mesh.V.rows());
  auto file = [](std::vector<std::pair<int, int>> pairs) {
    MarkerFile f;
    f.path = "m.cons";
    for (auto [a, b] : pairs) f.markers.push_back({"", {a, {}}, {b, {}}});
    return f;
  };
  SECTION("source index out of range") {
    CHECK_THROWS_WITH(resolve_markers(file({{0, 0}, {1, 1}, {n, 2}}), s, t),
                      Contains("m.cons") && Contains("marker 2") && Contains("source vertex") && Contains("out of range"));
  }
  SECTION("target index out of range") {
    CHECK_THROWS_AS(resolve_markers(file({{0, 0}, {1, 1}, {2, n + 5}}), s, t), CorrespondenceError);
  }
  SECTION("one source vertex, two targets") {
    CHECK_THROWS_WITH(resolve_markers(file({{0, 0}, {1, 1}, {2, 2}, {1, 3}}), s, t),
                      Contains("m.cons") && Contains("already paired"));
  }
  SECTION("fewer than 3") {
    CHECK_THROWS_WITH(resolve_markers(file({{0, 0}, {1, 1}}), s, t), Contains("m.cons") && Contains("at least 3"));
    CHECK_THROWS_WITH(resolve_markers(file({{0, 0}, {1, 1}, {1, 1}}), s, t), Contains("at least 3"));
  }
  SECTION("collinear") {
    WeldedMesh line = sphere();
    line.mesh.V.row(0) << 0, 0, 0;
    line.mesh.V.row(1) << 1, 0, 0;
    line.mesh.V.row(2) << 2, 0, 0;
    CHECK_THROWS_WITH(resolve_markers(file({{0, 0}, {1, 1}, {2, 2}}), line, t), Contains("source vertices are collinear"));
    CHECK_THROWS_WITH(resolve_markers(file({{0, 0}, {1, 1}, {2, 2}}), t, line), Contains("target vertices are collinear"));
  }
  CHECK_THROWS_AS(resolve_markers(file({{0, 0}}), s, t), CorrespondenceError);
}

TEST_CASE("read_markers: the horse-camel .cons file", "[correspond][markers]") {
  const std::string dir = std::string(DTX_TEST_DATA) + "/sumner/";
  const MarkerFile f = read_markers(dir + "horse-camel.cons");
  REQUIRE(f.markers.size() == 107);
  CHECK(f.markers[0].source.vertex == 750);
  CHECK(f.markers[0].target.vertex == 3386);
  Diagnostics diag;
  const WeldedMesh h = weld(read_mesh(dir + "horse-reference.obj", diag));
  const WeldedMesh c = weld(read_mesh(dir + "camel-reference.obj", diag));
  CHECK(resolve_markers(f, h, c).size() == 107);
  CHECK_THROWS_WITH(read_markers(dir + "no-such.cons"), Contains("no-such.cons"));
}

TEST_CASE("resolve_pins: any count, one source may drive several targets, a target only one source", "[correspond][markers]") {
  dtx::WeldedMesh w;
  w.mesh.V = Eigen::MatrixX3d::Random(10, 3);
  w.mesh.F.resize(1, 3);
  w.mesh.F << 0, 1, 2;
  CHECK(dtx::resolve_pins(dtx::parse_markers("1\n3, 4\n", "p.cons"), w, w) == std::vector<dtx::Marker>{{3, 4}});
  CHECK(dtx::resolve_pins(dtx::parse_markers("2\n3, 4\n3, 5\n", "p.cons"), w, w).size() == 2);
  CHECK_THROWS_WITH(dtx::resolve_pins(dtx::parse_markers("2\n3, 4\n2, 4\n", "p.cons"), w, w),
                    Catch::Matchers::Contains("p.cons") && Catch::Matchers::Contains("already pinned"));
  CHECK_THROWS_AS(dtx::resolve_pins(dtx::parse_markers("1\n30, 4\n", "p.cons"), w, w), dtx::CorrespondenceError);
}

TEST_CASE("parse_markers: a number too large for a double is an InputError, not a crash (found by fuzzing)",
          "[correspond][markers]") {
  CHECK_THROWS_AS(dtx::parse_markers(R"({"markers": [{"source": [1.5e1911, 0, 0], "target": 1}]})", "big.json"),
                  dtx::InputError);
}
