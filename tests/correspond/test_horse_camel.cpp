// The paper's case: horse -> camel with Sumner's 107 markers.
#include <set>

#include <catch2/catch.hpp>

#include "dtx/correspond.h"
#include "dtx/markers.h"
#include "dtx/prepare.h"
#include "dtx/read.h"

using namespace dtx;

TEST_CASE("horse -> camel: fitted source on the camel, every camel triangle matched", "[correspond][sumner]") {
  const std::string dir = std::string(DTX_TEST_DATA) + "/sumner/";
  Diagnostics diag;
  const WeldedMesh horse = weld(read_mesh(dir + "horse-reference.obj", diag));
  const WeldedMesh camel = weld(read_mesh(dir + "camel-reference.obj", diag));
  const auto markers = resolve_markers(read_markers(dir + "horse-camel.cons"), horse, camel);
  REQUIRE(markers.size() == 107);
  const CorrespondResult r = correspond(horse.mesh, camel.mesh, markers, {}, &diag);
  INFO("mean " << r.report.mean_distance << " max " << r.report.max_distance << " pairs " << r.report.pairs
               << " fallback " << r.report.target_fallback << " flipped " << r.report.flipped_triangles);
  CHECK(r.report.mean_distance <= 0.005);
  for (const Marker& m : markers) CHECK((r.fitted.row(m.source) - camel.mesh.V.row(m.target)).norm() == 0);
  std::vector<char> matched(camel.mesh.F.rows(), 0);
  for (const auto& p : r.pairs) {
    REQUIRE(p.source >= 0);
    REQUIRE(p.source < horse.mesh.F.rows());
    REQUIRE(p.target >= 0);
    REQUIRE(p.target < camel.mesh.F.rows());
    matched[p.target] = 1;
  }
  CHECK(std::count(matched.begin(), matched.end(), 0) == 0);
  CHECK(r.report.pairs == static_cast<long>(r.pairs.size()));
  CHECK(r.report.flipped_triangles < horse.mesh.F.rows() / 20);
}
