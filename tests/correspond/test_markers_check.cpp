// dtx markers check (library side) and the YAML / .cons / JSON marker formats.
#include <algorithm>

#include <catch2/catch.hpp>

#include "dtx/error.h"
#include "dtx/markers.h"
#include "dtx/prepare.h"
#include "dtx/read.h"
#include "fixtures.h"

using namespace dtx;
using Catch::Matchers::Contains;

namespace {

struct HorseCamel {
  WeldedMesh horse, camel;
  MarkerFile markers;
};

const HorseCamel& horse_camel() {
  static const HorseCamel hc = [] {
    const std::string dir = std::string(DTX_TEST_DATA) + "/sumner/";
    Diagnostics diag;
    HorseCamel h;
    h.horse = weld(read_mesh(dir + "horse-reference.obj", diag));
    h.camel = weld(read_mesh(dir + "camel-reference.obj", diag));
    h.markers = read_markers(dir + "horse-camel.cons");
    return h;
  }();
  return hc;
}

// The camel's original vertex nearest to p (the .cons indices are original ones).
int nearest_original(const HorseCamel& hc, const Eigen::Vector3d& p) {
  Eigen::Index w = 0;
  (hc.camel.mesh.V.rowwise() - p.transpose()).rowwise().squaredNorm().minCoeff(&w);
  return hc.camel.to_original[w];
}

// The camel target of marker i moved to the mirror image across the body's
// symmetry plane (x = 0: both meshes are symmetric in x, y up, z nose to tail).
MarkerFile swapped(const HorseCamel& hc, std::size_t i) {
  MarkerFile f = hc.markers;
  Eigen::Vector3d p = hc.camel.mesh.V.row(hc.camel.to_welded[f.markers[i].target.vertex]).transpose();
  p.x() = -p.x();
  f.markers[i].target.vertex = nearest_original(hc, p);
  return f;
}

}  // namespace

TEST_CASE("markers check: Sumner's 107 horse -> camel markers are not flagged", "[correspond][markers][sumner]") {
  const HorseCamel& hc = horse_camel();
  const MarkerCheck c = check_markers(hc.markers, hc.horse, hc.camel);
  REQUIRE(c.entries.size() == 107);
  CHECK(c.distinct == 107);
  INFO("median " << c.median_residual << " max " << c.max_residual << " rms " << c.rms_residual << " scale " << c.scale);
  CHECK(c.flagged() == 0);
  CHECK(c.outliers == 0);
  CHECK(c.duplicates + c.conflicts + c.shared_targets + c.near_duplicates == 0);
  CHECK(c.scale == Approx(1.07).epsilon(0.02));  // docs/correspondence.md
  CHECK(c.outlier_limit == Approx(4.5 * c.median_residual));
  for (const MarkerCheckEntry& e : c.entries) {
    CHECK(e.source_position == hc.horse.mesh.V.row(e.source_vertex).transpose());
    CHECK(e.target_position == hc.camel.mesh.V.row(e.target_vertex).transpose());
    CHECK(e.residual <= c.max_residual);
  }
}

TEST_CASE("markers check: a horse -> camel marker moved to the other side of the body is flagged",
          "[correspond][markers][sumner]") {
  const HorseCamel& hc = horse_camel();
  // The marker farthest from the symmetry plane on the camel.
  std::size_t far = 0;
  double far_x = 0;
  for (std::size_t i = 0; i < hc.markers.markers.size(); ++i) {
    const double x = std::abs(hc.camel.mesh.V(hc.camel.to_welded[hc.markers.markers[i].target.vertex], 0));
    if (x > far_x) far_x = x, far = i;
  }
  const MarkerCheck c = check_markers(swapped(hc, far), hc.horse, hc.camel);
  INFO("marker " << far << " |x| " << far_x << " residual " << c.entries[far].residual << " limit " << c.outlier_limit);
  CHECK(c.entries[far].outlier);
  CHECK(c.outliers == 1);
  CHECK(c.flagged() == 1);
}

TEST_CASE("markers check: duplicates, conflicts, shared targets and near-duplicates", "[correspond][markers]") {
  const HorseCamel& hc = horse_camel();
  MarkerFile f = hc.markers;
  const MarkerSpec first = f.markers[0];
  f.markers.push_back(first);  // 107: exact duplicate of 0
  MarkerSpec conflict = first;
  conflict.target.vertex = f.markers[1].target.vertex;
  f.markers.push_back(conflict);  // 108: source of 0, another target
  MarkerSpec shared = f.markers[2];
  shared.source.vertex = f.markers[3].source.vertex;  // 109: would conflict with 3 ...
  shared.source.vertex = -1;
  // ... so use a position a hair away from marker 2's source vertex on the horse instead:
  const int w2 = hc.horse.to_welded[f.markers[2].source.vertex];
  Eigen::Index other = 0;
  Eigen::VectorXd d = (hc.horse.mesh.V.rowwise() - hc.horse.mesh.V.row(w2)).rowwise().squaredNorm();
  d[w2] = std::numeric_limits<double>::infinity();
  d.minCoeff(&other);  // the horse vertex nearest marker 2's: a near-duplicate sharing marker 2's target
  shared.source.position = hc.horse.mesh.V.row(other).transpose();
  f.markers.push_back(shared);
  // The horse's vertices are about 0.008 of its diagonal apart, more than the
  // default near fraction (0.005); Sumner's closest two markers are 0.0157
  // apart on both meshes, so 0.012 still leaves them alone.
  MarkerCheckOptions opt;
  opt.near_fraction = 0.012;
  const MarkerCheck c = check_markers(f, hc.horse, hc.camel, opt);
  REQUIRE(c.entries.size() == 110);
  CHECK(c.distinct == 108);
  CHECK(c.entries[107].duplicate_of == 0);
  CHECK(c.entries[108].conflict_with == 0);
  CHECK(c.entries[109].shares_target_with == 2);
  CHECK(c.entries[109].near_duplicate_of == 2);
  CHECK(c.duplicates == 1);
  CHECK(c.conflicts == 1);
  CHECK(c.shared_targets == 1);
  CHECK(c.near_duplicates == 1);
  CHECK(c.flagged() == 3);
  for (int i = 0; i < 107; ++i) CHECK_FALSE(c.entries[i].flagged());
  // the fit markers are what resolve_markers would keep (first of each source vertex)
  CHECK(c.fit_markers.size() == 108);
}

TEST_CASE("markers check: too few markers and out-of-range indices are refused naming the file", "[correspond][markers]") {
  const HorseCamel& hc = horse_camel();
  MarkerFile f;
  f.path = "few.cons";
  f.markers.assign(hc.markers.markers.begin(), hc.markers.markers.begin() + 2);
  CHECK_THROWS_AS(check_markers(f, hc.horse, hc.camel), CorrespondenceError);
  CHECK_THROWS_WITH(check_markers(f, hc.horse, hc.camel), Contains("few.cons") && Contains("2 distinct"));
  f.markers = hc.markers.markers;
  f.markers[5].target.vertex = 1 << 30;
  CHECK_THROWS_WITH(check_markers(f, hc.horse, hc.camel), Contains("few.cons: marker 5") && Contains("out of range"));
}

TEST_CASE("parse_markers: the YAML lists of public implementations", "[correspond][markers]") {
  const MarkerFile f = parse_markers("# from a public implementation\n---\nmarkers:\n  - \"750:3386\"\n  - '524:3737'  # ok\n\n"
                                     "  - \"1409:3060\"\n",
                                     "m.yaml");
  REQUIRE(f.markers.size() == 3);
  CHECK(f.markers[0].source.vertex == 750);
  CHECK(f.markers[0].target.vertex == 3386);
  CHECK(f.markers[1].source.vertex == 524);
  CHECK(f.markers[2].target.vertex == 3060);
  // detected by content too
  CHECK(parse_markers("markers:\n- \"1:2\"\n", "m.txt").markers.size() == 1);
  CHECK(parse_markers("markers:\r\n  - \"1:2\"\r\n", "m.yml").markers[0].target.vertex == 2);
  // anything else is refused, naming the file and line
  CHECK_THROWS_WITH(parse_markers("markers:\n  - 1:2\n", "m.yaml"), Contains("m.yaml:2") && Contains("base-60"));
  CHECK_THROWS_WITH(parse_markers("markers: [\"1:2\"]\n", "m.yaml"), Contains("m.yaml:1") && Contains("markers:"));
  CHECK_THROWS_WITH(parse_markers("markers:\n  - \"1:2\"\nother: 3\n", "m.yaml"), Contains("m.yaml:3"));
  CHECK_THROWS_WITH(parse_markers("markers:\n  - \"1:2\"\n    - \"3:4\"\n", "m.yaml"), Contains("m.yaml:3") && Contains("indented"));
  CHECK_THROWS_WITH(parse_markers("markers:\n  - \"1:-2\"\n", "m.yaml"), Contains("m.yaml:2"));
  CHECK_THROWS_WITH(parse_markers("markers:\n  - \"1:2:3\"\n", "m.yaml"), Contains("m.yaml:2") && Contains("SRC:TGT"));
  CHECK_THROWS_WITH(parse_markers("markers:\n  - \"1 :2\"\n", "m.yaml"), Contains("m.yaml:2"));
  CHECK_THROWS_WITH(parse_markers("markers:\n  - \"99999999999:2\"\n", "m.yaml"), Contains("not a valid index"));
  CHECK_THROWS_WITH(parse_markers("markers:\n\t- \"1:2\"\n", "m.yaml"), Contains("tab"));
  CHECK_THROWS_WITH(parse_markers("# nothing\n", "m.yaml"), Contains("m.yaml") && Contains("no \"markers:\""));
  CHECK_THROWS_AS(parse_markers("markers:\n  - \"1\"\n", "m.yaml"), InputError);
}

TEST_CASE("format_cons and format_markers_json round-trip", "[correspond][markers]") {
  const MarkerFile y = parse_markers("markers:\n  - \"750:3386\"\n  - \"524:3737\"\n  - \"1409:3060\"\n", "m.yaml");
  const std::string cons = format_cons(y, "m.yaml");
  CHECK(cons == "3\n750, 3386\n524, 3737\n1409, 3060\n");
  const MarkerFile c = parse_markers(cons, "m.cons");
  const MarkerFile j = parse_markers(format_markers_json(c), "m.json");
  REQUIRE(j.markers.size() == 3);
  for (std::size_t i = 0; i < 3; ++i) {
    CHECK(j.markers[i].source.vertex == y.markers[i].source.vertex);
    CHECK(j.markers[i].target.vertex == y.markers[i].target.vertex);
  }
  const MarkerFile p = parse_markers(R"({"markers": [{"name": "nose", "source": [0.5, -1, 0.25], "target": 7}]})", "p.json");
  const MarkerFile q = parse_markers(format_markers_json(p), "q.json");
  CHECK(q.markers[0].name == "nose");
  CHECK(q.markers[0].source.position == Eigen::Vector3d(0.5, -1, 0.25));
  CHECK(q.markers[0].target.vertex == 7);
  CHECK_THROWS_WITH(format_cons(p, "p.json"), Contains("p.json: marker 0 ('nose')") && Contains("vertex indices only"));
}
