// dtx retarget without markers where the rest meshes overlap (docs/markers.md,
// "No markers: meshes that overlap"): ground truth on a decimated horse, a
// remeshed CesiumMan, a refusal for horse -> camel, and the batch manifest.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <map>

#include "common/run_command.h"
#include "dtx/atomic_file.h"
#include "dtx/correspond.h"
#include "dtx/read.h"
#include "dtx/transfer.h"

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using dtx::test::dtx_exe;
using dtx::test::quote;
using dtx::test::run;
using nlohmann::json;

namespace {
const std::string kData = DTX_TEST_DATA;
const std::string kSumner = kData + "/sumner/";

// Mean distance between matching rows, over `unit`.
double mean_distance(const dtx::Points& a, const dtx::Points& b, double unit) {
  return (a - b).rowwise().norm().mean() / unit;
}
}  // namespace

TEST_CASE("markerless: horse onto its decimated copy matches ground truth and identity markers", "[cli][sumner][overlap]") {
  const fs::path dir = dtx::test::fresh_dir("markerless-horse");
  const std::string out = (dir / "q.glb").string(), rep = (dir / "report.json").string();
  const auto r = run(dtx_exe() + " -q retarget " + quote(kSumner + "horse-reference.obj") + " " +
                     quote(kSumner + "horse-quarter.obj") + " --source-frames" + dtx::test::horse_pose_args() +
                     " -o " + quote(out) + " --frames-obj " + quote((dir / "frames").string()) + " --report " +
                     quote(rep));
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto v = dtx::test::validate_gltf(out);
  INFO(v.out);
  CHECK(v.code == 0);
  const json j = json::parse(dtx::read_file(rep));
  CHECK(j["choices"]["markers"] == "none: the rest meshes overlap");
  CHECK(j["counts"]["markers"] == 0);
  CHECK(j["counts"]["overlap_bbox_iou"].get<double>() > 0.99);
  CHECK(j["counts"]["overlap_surface_distance"].get<double>() < 0.001);
  CHECK(j["counts"]["fit_mean_distance"].get<double>() < 0.001);

  // Ground truth: every vertex of the decimated horse is a horse vertex.
  dtx::Diagnostics quiet([](const std::string&) {}, {});
  const dtx::TriMesh horse = dtx::read_mesh(kSumner + "horse-reference.obj", quiet);
  const dtx::TriMesh quarter = dtx::read_mesh(kSumner + "horse-quarter.obj", quiet);
  std::map<std::array<double, 3>, int> at;
  for (Eigen::Index i = 0; i < horse.V.rows(); ++i) at[{horse.V(i, 0), horse.V(i, 1), horse.V(i, 2)}] = int(i);
  std::vector<int> original;
  for (Eigen::Index i = 0; i < quarter.V.rows(); ++i) {
    const auto it = at.find({quarter.V(i, 0), quarter.V(i, 1), quarter.V(i, 2)});
    REQUIRE(it != at.end());
    original.push_back(it->second);
  }
  // The same transfer from 40 markers of the vertex identity, spread over the body.
  std::vector<dtx::Marker> markers;
  for (int k = 0; k < 40; ++k) {
    const int t = int(k * (quarter.V.rows() - 1) / 39);
    markers.push_back({original[t], t});
  }
  const dtx::CorrespondResult mc = dtx::correspond(horse, quarter, markers, {}, &quiet);
  dtx::TransferOptions to;
  to.measured_rotation = dtx::marker_similarity(horse, quarter, markers).rotation;
  const dtx::DeformationTransfer dt(horse, quarter, mc.pairs, to, &quiet);

  const double unit = dtx::bbox_diagonal(horse.V);
  double vs_markers = 0, vs_truth = 0, markers_vs_truth = 0;
  for (int i = 1; i <= 10; ++i) {
    char name[64];
    std::snprintf(name, sizeof name, "horse-poses/horse-%02d.obj", i);
    const dtx::Points pose = dtx::read_mesh(kSumner + name, quiet).V;
    std::snprintf(name, sizeof name, "frames/frame_%04d.obj", i - 1);
    const dtx::Points got = dtx::read_mesh((dir / name).string(), quiet).V;
    const dtx::Points with_markers = dt.solve(std::vector<dtx::Points>{pose}).front();
    dtx::Points truth(quarter.V.rows(), 3);
    for (Eigen::Index k = 0; k < truth.rows(); ++k) truth.row(k) = pose.row(original[k]);
    vs_markers += mean_distance(got, with_markers, unit) / 10;
    vs_truth += mean_distance(got, truth, unit) / 10;
    markers_vs_truth += mean_distance(with_markers, truth, unit) / 10;
  }
  // bench_overlap (docs/markers.md): 0.005 % from the markers' frames; both
  // 0.38 % from the truth, the decimation's own cost.
  CHECK(vs_markers < 0.002);
  CHECK(vs_truth < markers_vs_truth + 0.0005);
  CHECK(vs_truth < 0.005);
}

TEST_CASE("markerless: CesiumMan onto a remesh of itself, --markers auto", "[cli][overlap]") {
  const fs::path dir = dtx::test::fresh_dir("markerless-cesium");
  const std::string out = (dir / "remesh.glb").string(), rep = (dir / "report.json").string();
  const auto r = run(dtx_exe() + " -q retarget " + quote(kData + "/gltf/CesiumMan/CesiumMan.glb") + " " +
                     quote(kData + "/gltf/CesiumMan/cesiumman-remesh.obj") + " --markers auto -o " + quote(out) +
                     " --report " + quote(rep) + " --fitted " + quote((dir / "fitted.obj").string()));
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(dtx::test::validate_gltf(out).code == 0);
  CHECK(fs::exists(dir / "fitted.obj"));
  const json j = json::parse(dtx::read_file(rep));
  CHECK(j["choices"]["markers"] == "none: the rest meshes overlap");
  CHECK(j["counts"]["overlap_bbox_iou"].get<double>() > 0.95);
  CHECK(j["counts"]["overlap_surface_distance"].get<double>() < 0.0025);
  CHECK(j["counts"]["fit_mean_distance"].get<double>() < 0.001);
  CHECK(j["counts"]["frames"].get<int>() > 10);
}

TEST_CASE("markerless: horse -> camel is refused, saying what was measured and what to do", "[cli][sumner][overlap]") {
  const fs::path dir = dtx::test::fresh_dir("markerless-camel");
  const std::string out = (dir / "o.glb").string();
  for (const std::string markers : {"", " --markers auto"}) {
    const auto r = run(dtx_exe() + " retarget " + quote(kSumner + "horse-reference.obj") + " " +
                       quote(kSumner + "camel-reference.obj") + " --source-frames " +
                       quote(kSumner + "horse-poses/horse-01.obj") + markers + " -o " + quote(out));
    CHECK(r.code == 5);
    CHECK_THAT(r.err, Contains("do not overlap") && Contains("IoU") && Contains("--markers") &&
                          Contains("dtx markers auto") && Contains("dtx markers edit") && Contains("docs/markers.md"));
    CHECK(!fs::exists(out));
  }
}

TEST_CASE("markerless: batch manifest \"markers\": \"auto\"", "[batch][overlap]") {
  const fs::path dir = dtx::test::fresh_dir("markerless-batch");
  const std::string manifest = (dir / "jobs.json").string();
  json m;
  m["jobs"] = json::array({json{{"name", "remesh"},
                                {"source", kData + "/gltf/CesiumMan/CesiumMan.glb"},
                                {"target", kData + "/gltf/CesiumMan/cesiumman-remesh.obj"},
                                {"output", (dir / "out" / "remesh.glb").string()},
                                {"markers", "auto"}}});
  dtx::write_file_atomic(manifest, m.dump());
  const std::string rep = (dir / "batch.json").string();
  const auto r = run(dtx_exe() + " -q batch " + quote(manifest) + " --output-root " + quote(dir.string()) +
                     " --report " + quote(rep));
  INFO(r.err);
  REQUIRE(r.code == 0);
  const json j = json::parse(dtx::read_file(rep));
  REQUIRE(j["jobs"].size() == 1);
  CHECK(j["jobs"][0]["status"] == "ok");
  CHECK(j["jobs"][0]["counts"]["markers"] == 0);
  CHECK(fs::exists(dir / "out" / "remesh.glb"));
}
