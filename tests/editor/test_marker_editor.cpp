// The marker editor's server without a browser (src/editor/marker_editor.cpp):
// token and Host checks, the page and its files, the JSON/binary API (meshes,
// fit, save, done). The browser test is tests/js/markers_editor.mjs.

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <thread>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "common/run_command.h"
#include "correspond/fixtures.h"
#include "dtx/editor.h"
#include "dtx/error.h"
#include "dtx/markers.h"

#include <httplib.h>  // after Eigen: its <resolv.h> defines a `_res` macro

namespace fs = std::filesystem;
using dtx::test::icosphere;
using dtx::test::identity_weld;
using Catch::Matchers::Contains;

namespace {

// An ellipsoid source and a larger, moved sphere target: the fit is easy.
struct Fixture {
  dtx::WeldedMesh source, target;
  fs::path dir;
  std::string out;
  Fixture(const std::string& name) {
    dtx::TriMesh s = icosphere(2), t = icosphere(3);
    s.V.col(0) *= 1.5;
    t.V *= 2.0;
    t.V.col(0) *= 1.5;
    t.V.rowwise() += Eigen::RowVector3d(10, 0, 0);
    source = identity_weld(s);
    target = identity_weld(t);
    dir = dtx::test::fresh_dir("editor-" + name);
    out = (dir / "markers.json").string();
  }
  // Pairs of extreme vertices along +-x, +y, +z (the same body points on both).
  std::vector<dtx::EditorPair> pairs() const {
    std::vector<dtx::EditorPair> p;
    const Eigen::Vector3d dirs[] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    for (const auto& d : dirs) {
      Eigen::Index s = 0, t = 0;
      (source.mesh.V * d).maxCoeff(&s);
      (target.mesh.V * d).maxCoeff(&t);
      p.push_back({static_cast<int>(s), static_cast<int>(t), ""});
    }
    return p;
  }
};

std::string body(const std::vector<dtx::EditorPair>& pairs) {
  nlohmann::json j;
  j["pairs"] = nlohmann::json::array();
  for (const auto& p : pairs) j["pairs"].push_back({{"source", p.source}, {"target", p.target}});
  return j.dump();
}

// A client of the editor with its token header set.
struct Client {
  httplib::Client http;
  std::string token;
  Client(const dtx::MarkerEditor& e) : http("127.0.0.1", e.port()), token(e.token()) {
    http.set_read_timeout(120, 0);
  }
  httplib::Headers auth() const { return {{"X-Dtx-Token", token}}; }
  httplib::Result get(const std::string& path) { return http.Get(path.c_str(), auth()); }
  httplib::Result post(const std::string& path, const std::string& b) {
    return http.Post(path.c_str(), auth(), b, "application/json");
  }
};

}  // namespace

TEST_CASE("random_token gives fresh 128-bit hex tokens", "[editor]") {
  const std::string a = dtx::random_token(), b = dtx::random_token();
  CHECK(a.size() == 32);
  CHECK(a.find_first_not_of("0123456789abcdef") == std::string::npos);
  CHECK(a != b);
}

TEST_CASE("symmetry_plane finds the mirror axis through the bbox centre", "[editor]") {
  dtx::TriMesh m = icosphere(3);
  // symmetric under x -> -x only: y bent by x^2, z sheared by y
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
    m.V(i, 1) += 0.3 * m.V(i, 0) * m.V(i, 0);
    m.V(i, 2) += 0.4 * m.V(i, 1);
  }
  m.V.col(0).array() += 5.0;
  const dtx::SymmetryPlane p = dtx::symmetry_plane(m);
  CHECK(p.axis == 0);
  CHECK(p.offset == Approx(5.0).margin(1e-9));
  CHECK(p.score < 1e-9);
  CHECK_THROWS_AS(dtx::symmetry_plane(dtx::TriMesh{}), dtx::CorrespondenceError);
}

TEST_CASE("editor_pairs and pairs_to_markers round-trip through position markers", "[editor]") {
  const Fixture f("pairs");
  dtx::MarkerFile file = dtx::parse_markers(
      R"({"markers": [{"name": "a", "source": 3, "target": [20.0, 0.0, 0.0]}, {"source": 5, "target": 7}]})", "m.json");
  const auto pairs = dtx::editor_pairs(file, f.source, f.target);
  REQUIRE(pairs.size() == 2);
  CHECK(pairs[0].source == 3);
  CHECK(pairs[0].name == "a");
  CHECK((f.target.mesh.V.row(pairs[0].target) - Eigen::RowVector3d(13, 0, 0)).norm() < 1e-9);
  CHECK(pairs[1].target == 7);
  const dtx::MarkerFile back = dtx::pairs_to_markers(pairs, f.source, f.target, "x.json");
  REQUIRE(back.markers.size() == 2);
  CHECK(back.markers[1].source.vertex == -1);
  CHECK(back.markers[1].source.position.isApprox(f.source.mesh.V.row(5).transpose()));
  const auto again = dtx::editor_pairs(back, f.source, f.target);
  CHECK(again[0].source == pairs[0].source);
  CHECK(again[1].target == pairs[1].target);
  CHECK_THROWS_WITH(dtx::pairs_to_markers({{0, 99999, ""}}, f.source, f.target, "x.json"),
                    Contains("x.json") && Contains("target vertex 99999 is out of range"));
  file.markers[1].source.vertex = 100000;
  CHECK_THROWS_AS(dtx::editor_pairs(file, f.source, f.target), dtx::CorrespondenceError);
}

TEST_CASE("every request needs the token and the server's own Host", "[editor]") {
  const Fixture f("token");
  dtx::MarkerEditor editor(f.source, f.target, {}, {"s.obj", "t.obj", f.out, 0});
  editor.start();
  CHECK(editor.port() > 0);
  CHECK(editor.url() == "http://127.0.0.1:" + std::to_string(editor.port()) + "/?token=" + editor.token());
  httplib::Client http("127.0.0.1", editor.port());
  const std::string port = std::to_string(editor.port());

  for (const std::string path : {"/", "/editor.js", "/three.module.js", "/api/session", "/api/mesh/source"}) {
    INFO(path);
    auto none = http.Get(path.c_str());
    REQUIRE(none);
    CHECK(none->status == 403);
    CHECK(none->body.find("function") == std::string::npos);
    auto wrong = http.Get((path + "?token=" + std::string(editor.token().size(), '0')).c_str());
    CHECK(wrong->status == 403);
    auto query = http.Get((path + "?token=" + editor.token()).c_str());
    CHECK(query->status == 200);
    auto header = http.Get(path.c_str(), {{"X-Dtx-Token", editor.token()}});
    CHECK(header->status == 200);
  }
  CHECK(http.Post("/api/done", "", "application/json")->status == 403);
  CHECK(!editor.done());

  // DNS rebinding: the right token under a foreign name is still refused.
  const httplib::Headers token{{"X-Dtx-Token", editor.token()}};
  for (const std::string host : std::vector<std::string>{"evil.example:" + port, "127.0.0.1", "127.0.0.1:1", "localhost.evil:" + port}) {
    INFO(host);
    httplib::Headers h = token;
    h.emplace("Host", host);
    CHECK(http.Get("/api/session", h)->status == 403);
  }
  httplib::Headers local = token;
  local.emplace("Host", "localhost:" + port);
  CHECK(http.Get("/api/session", local)->status == 200);
  // A page of another origin cannot post even with the token.
  httplib::Headers foreign = token;
  foreign.emplace("Origin", "http://evil.example");
  CHECK(http.Post("/api/save", foreign, body(f.pairs()), "application/json")->status == 403);
  CHECK(!fs::exists(f.out));
  editor.stop();
  editor.wait();
  CHECK(!editor.done());
}

TEST_CASE("the page, three.js from the binary and the meshes", "[editor]") {
  const Fixture f("page");
  dtx::MarkerEditor editor(f.source, f.target, f.pairs(), {"s.obj", "t.obj", f.out, 0});
  editor.start();
  Client c(editor);

  auto page = c.get("/");
  REQUIRE(page->status == 200);
  CHECK_THAT(page->get_header_value("Content-Type"), Contains("text/html"));
  CHECK_THAT(page->body, Contains("importmap") && Contains("/three.core.js?token=" + editor.token()));
  CHECK(page->body.find("__DTX_TOKEN__") == std::string::npos);
  CHECK(page->body.find("http") == std::string::npos);  // no CDN, nothing from elsewhere
  auto three = c.get("/three.module.js");
  CHECK_THAT(three->get_header_value("Content-Type"), Contains("application/javascript"));
  // served as it is even to a client that accepts compression (httplib's
  // Brotli took seconds on three.core.js)
  httplib::Headers br = c.auth();
  br.emplace("Accept-Encoding", "gzip, deflate, br");
  auto core = c.http.Get("/three.core.js", br);
  CHECK(!core->has_header("Content-Encoding"));
  CHECK_THAT(three->body, Contains("./three.core.js"));
  CHECK_THAT(c.get("/three.core.js")->body, Contains("REVISION = '187'"));
  CHECK_THAT(c.get("/OrbitControls.js")->body, Contains("class OrbitControls"));
  CHECK_THAT(c.get("/editor.js")->body, Contains("dtxEditor"));
  CHECK_THAT(c.get("/three-LICENSE.txt")->body, Contains("MIT"));
  CHECK(c.get("/nothing-here")->status == 404);

  const auto session = nlohmann::json::parse(c.get("/api/session")->body);
  CHECK(session["source"]["vertices"] == f.source.mesh.V.rows());
  CHECK(session["target"]["triangles"] == f.target.mesh.F.rows());
  CHECK(session["output"] == f.out);
  CHECK(session["markers"].size() == 4);
  CHECK(session["markers"][2]["source"] == f.pairs()[2].source);
  const auto& plane = session["target"]["symmetry"];  // the moved sphere: any axis, through its centre
  CHECK(plane["score"].get<double>() < 1e-9);
  CHECK(plane["offset"].get<double>() == Approx(plane["axis"] == 0 ? 10.0 : 0.0).margin(1e-9));

  for (const auto* side : {&f.source, &f.target}) {
    const std::string name = side == &f.source ? "source" : "target";
    auto mesh = c.get("/api/mesh/" + name);
    REQUIRE(mesh->status == 200);
    const std::string& b = mesh->body;
    const auto nv = side->mesh.V.rows(), nf = side->mesh.F.rows();
    REQUIRE(b.size() == 8 + 12 * static_cast<std::size_t>(nv + nf));
    std::uint32_t head[2];
    std::memcpy(head, b.data(), 8);
    CHECK(head[0] == nv);
    CHECK(head[1] == nf);
    float v[3];
    std::memcpy(v, b.data() + 8 + 12 * (nv - 1), 12);
    CHECK(v[2] == Approx(side->mesh.V(nv - 1, 2)));
    std::uint32_t t[3];
    std::memcpy(t, b.data() + 8 + 12 * nv, 12);
    CHECK(static_cast<int>(t[1]) == side->mesh.F(0, 1));
  }
  CHECK(c.get("/api/fit/result")->status == 404);
}

TEST_CASE("fit reports the figures and the fitted source, a failed fit is an answer", "[editor]") {
  const Fixture f("fit");
  dtx::MarkerEditor editor(f.source, f.target, {}, {"s.obj", "t.obj", f.out, 0});
  editor.start();
  Client c(editor);

  auto bad = c.post("/api/fit", body({f.pairs()[0], f.pairs()[1]}));
  REQUIRE(bad);
  CHECK(bad->status == 422);
  const auto b = nlohmann::json::parse(bad->body);
  CHECK(b["ok"] == false);
  CHECK_THAT(b["error"].get<std::string>(), Contains("distinct markers"));
  CHECK(c.post("/api/fit", "{\"pairs\": [1, 2]}")->status == 400);
  CHECK(c.post("/api/fit", "not json")->status == 400);
  CHECK(c.post("/api/fit", body({{0, 1 << 30, ""}, {1, 2, ""}, {2, 3, ""}}))->status == 422);

  auto good = c.post("/api/fit", body(f.pairs()));
  REQUIRE(good->status == 200);
  const auto j = nlohmann::json::parse(good->body);
  CHECK(j["ok"] == true);
  CHECK(j["fit"]["mean_distance"].get<double>() < 0.01);
  CHECK(j["fit"]["flipped_triangles"] == 0);
  CHECK(j["fit"]["pairs"].get<long>() > f.target.mesh.F.rows());
  CHECK(j["check"]["distinct"] == 4);
  CHECK(j["check"]["entries"].size() == 4);
  CHECK(j["check"]["flagged"] == 0);

  auto result = c.get("/api/fit/result");
  REQUIRE(result->status == 200);
  const auto nv = static_cast<std::size_t>(f.source.mesh.V.rows());
  REQUIRE(result->body.size() == 16 * nv);
  std::vector<float> data(4 * nv);
  std::memcpy(data.data(), result->body.data(), result->body.size());
  // the fitted source lies on the target (x around 10) and its distances are small
  double mean_x = 0;
  for (std::size_t i = 0; i < nv; ++i) mean_x += data[3 * i] / static_cast<double>(nv);
  CHECK(mean_x == Approx(10.0).margin(0.1));
  CHECK(*std::max_element(data.begin() + 3 * nv, data.end()) < 0.05);
  CHECK(*std::min_element(data.begin() + 3 * nv, data.end()) >= 0);
  // the same pair twice is flagged by the check, and the fit still runs
  auto dup = f.pairs();
  dup.push_back(dup[0]);
  const auto d = nlohmann::json::parse(c.post("/api/fit", body(dup))->body);
  CHECK(d["check"]["duplicates"] == 1);
  CHECK(d["check"]["entries"][4]["duplicate_of"] == 0);
}

TEST_CASE("save writes position markers atomically, an unusable set writes nothing", "[editor]") {
  const Fixture f("save");
  dtx::MarkerEditor editor(f.source, f.target, {}, {"s.obj", "t.obj", f.out, 0});
  editor.start();
  Client c(editor);

  auto collinear = c.post("/api/save", body({f.pairs()[0], f.pairs()[1]}));
  CHECK(collinear->status == 422);
  CHECK_THAT(nlohmann::json::parse(collinear->body)["error"].get<std::string>(), Contains(f.out));
  CHECK(!fs::exists(f.out));

  auto ok = c.post("/api/save", body(f.pairs()));
  REQUIRE(ok->status == 200);
  CHECK(nlohmann::json::parse(ok->body)["markers"] == 4);
  CHECK(editor.saves() == 1);
  const std::string first = dtx::test::slurp(f.out);
  const auto j = nlohmann::json::parse(first);
  CHECK(j["format"] == "dtx-markers");
  const dtx::MarkerFile m = dtx::read_markers(f.out);
  REQUIRE(m.markers.size() == 4);
  for (std::size_t i = 0; i < 4; ++i) {
    CHECK(m.markers[i].source.vertex == -1);
    CHECK(m.markers[i].source.position.isApprox(f.source.mesh.V.row(f.pairs()[i].source).transpose()));
    CHECK(m.markers[i].target.position.isApprox(f.target.mesh.V.row(f.pairs()[i].target).transpose()));
  }
  const auto resolved = dtx::resolve_markers(m, f.source, f.target);
  CHECK(resolved[3].target == f.pairs()[3].target);

  // a refused save leaves the saved file as it was, and no temporary beside it
  CHECK(c.post("/api/save", body({f.pairs()[0]}))->status == 422);
  CHECK(dtx::test::slurp(f.out) == first);
  int files = 0;
  for (const auto& e : fs::directory_iterator(f.dir)) files += e.is_regular_file();
  CHECK(files == 1);
  CHECK(editor.saves() == 1);
}

TEST_CASE("done from the page ends wait(), so does stop()", "[editor]") {
  const Fixture f("done");
  {
    dtx::MarkerEditor editor(f.source, f.target, {}, {"s.obj", "t.obj", f.out, 0});
    editor.start();
    Client c(editor);
    auto r = c.post("/api/done", "");
    REQUIRE(r->status == 200);
    editor.wait();
    CHECK(editor.done());
    httplib::Client again("127.0.0.1", editor.port());
    again.set_connection_timeout(1, 0);
    CHECK(!again.Get("/api/session", c.auth()));  // nobody listens any more
  }
  {
    dtx::MarkerEditor editor(f.source, f.target, {}, {"s.obj", "t.obj", f.out, 0});
    editor.start();
    std::thread stopper([&] { editor.stop(); });
    editor.wait();
    stopper.join();
    CHECK(!editor.done());
  }
  // a fixed port that is taken is a usage error
  dtx::MarkerEditor first(f.source, f.target, {}, {"s.obj", "t.obj", f.out, 0});
  first.start();
  dtx::MarkerEditor second(f.source, f.target, {}, {"s.obj", "t.obj", f.out, first.port()});
  CHECK_THROWS_WITH(second.start(), Contains("--port " + std::to_string(first.port())));
}
