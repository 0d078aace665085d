// COLLADA through the CLI (tests/data/collada, hand-written): `dtx inspect`
// shows the declared units and axis, `dtx convert` gives validator-clean GLBs,
// three.js plays the converted skin as hand-computed skinning, and a .dae is a
// retarget TARGET (same topology as the .dae source: no markers).
#include <cmath>

#include <Eigen/Geometry>

#include "common/cli_test.h"
#include "dtx/mesh.h"
#include "write/js_tools.h"

namespace {

std::string dae(const std::string& name) { return kData + "/collada/" + name; }

// skin_two_joints_cm_zup.dae's motion (its header comment), in metres, +Y up:
// sum_j w_j * J_j(t) * IBM_j * BSM * v, (x, y, z) cm Z up -> (x, z, -y) / 100
dtx::Points skin_analytic(double t) {
  using A = Eigen::Affine3d;
  auto tr = [](double x, double y, double z) { return A(Eigen::Translation3d(x, y, z)); };
  auto rz = [](double deg) { return A(Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitZ())); };
  const double angle = t <= 1 ? 90 * t : 90 + (30 - 90) * (t - 1);
  const A J0 = tr(0, 25 * t, 0), J1 = J0 * tr(100, 0, 0) * rz(angle);
  const A S0 = J0 * tr(0, 0, 5), S1 = J1 * tr(-100, 0, 0) * tr(0, 0, 5);
  const double w1[9] = {0, 0, 0, 0.5, 0.3, 0.75, 1, 1, 0.8};
  dtx::Points P(9, 3);
  int i = 0;
  for (double x : {0.0, 100.0, 200.0})
    for (const Eigen::Vector2d& yz : {Eigen::Vector2d(-10, 0), Eigen::Vector2d(10, 0), Eigen::Vector2d(0, 20)}) {
      const Eigen::Vector3d v(x, yz.x(), yz.y());
      const Eigen::Vector3d p = (1 - w1[i]) * (S0 * v) + w1[i] * (S1 * v);
      P.row(i++) = Eigen::RowVector3d(p.x(), p.z(), -p.y()) / 100;
    }
  return P;
}

// Max distance from each point of X to its nearest point of Y.
double one_sided(const dtx::Points& X, const dtx::Points& Y) {
  double worst = 0;
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    double best = INFINITY;
    for (Eigen::Index j = 0; j < Y.rows(); ++j) best = std::min(best, (X.row(i) - Y.row(j)).norm());
    worst = std::max(worst, best);
  }
  return worst;
}

}  // namespace

TEST_CASE("inspect: COLLADA shows the declared unit and up axis, the skin and the clip", "[cli][collada]") {
  const auto r = run(dtx_exe() + " inspect " + quote(dae("skin_two_joints_cm_zup.dae")));
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(r.out.find("declared: 1 unit = 0.01 m, up +Z, front -Y (read as metres, +Y up)") != std::string::npos);
  CHECK(r.out.find("skinned") != std::string::npos);
  CHECK(r.out.find("2 joints") != std::string::npos);
  CHECK(r.out.find(": 2 s,") != std::string::npos);
  const auto j = run(dtx_exe() + " inspect --json " + quote(dae("node_anim_cm_zup.dae")));
  REQUIRE(j.code == 0);
  const nlohmann::json js = nlohmann::json::parse(j.out);
  CHECK(js["format"] == "dae");
  CHECK(js["declaredUnitMetres"].get<double>() == Approx(0.01));
  CHECK(js["declaredUpAxis"] == "+Z");
  CHECK(js["declaredFrontAxis"] == "-Y");
  CHECK(js["animations"].size() == 1);
}

TEST_CASE("convert: COLLADA node animation and skin give validator-clean GLBs", "[cli][collada]") {
  const fs::path dir = dtx::test::fresh_dir("convert-dae");
  for (const char* f : {"node_anim_cm_zup.dae", "skin_two_joints_cm_zup.dae"}) {
    const std::string out = (dir / (std::string(f) + ".glb")).string();
    const auto r = run(dtx_exe() + " -q convert " + quote(dae(f)) + " -o " + quote(out) + " --fps 8");
    INFO(f << ": " << r.err);
    REQUIRE(r.code == 0);
    dtx::test::require_valid(out);
  }
}

TEST_CASE("convert: three.js plays the converted COLLADA skin as hand-computed skinning", "[cli][collada]") {
  const fs::path dir = dtx::test::fresh_dir("convert-dae-play");
  const std::string out = (dir / "skin.glb").string();
  const auto r = run(dtx_exe() + " -q convert " + quote(dae("skin_two_joints_cm_zup.dae")) + " -o " + quote(out) +
                     " --fps 4");
  INFO(r.err);
  REQUIRE(r.code == 0);
  const std::vector<double> times = {0.5, 1, 1.25, 2};  // frames of the 4 fps sampling
  const nlohmann::json played = dtx::test::morph_check(out, 0, times);
  REQUIRE(played["frames"].size() == times.size());
  for (std::size_t k = 0; k < times.size(); ++k) {
    const nlohmann::json& flat = played["frames"][k];
    dtx::Points P(Eigen::Index(flat.size() / 3), 3);
    for (Eigen::Index i = 0; i < P.rows(); ++i)
      for (int c = 0; c < 3; ++c) P(i, c) = flat[std::size_t(3 * i + c)].get<double>();
    const dtx::Points want = skin_analytic(times[k]);
    INFO("t = " << times[k]);
    // the GLB stores positions and morph deltas as float32
    const double tol = 1e-5 * dtx::bbox_diagonal(want);
    CHECK(one_sided(P, want) <= tol);
    CHECK(one_sided(want, P) <= tol);
  }
}

TEST_CASE("retarget: a COLLADA skin onto a static COLLADA target of the same topology", "[cli][collada]") {
  const fs::path dir = dtx::test::fresh_dir("retarget-dae");
  const std::string out = (dir / "onto.glb").string();
  const auto r = run(dtx_exe() + " -q retarget " + quote(dae("skin_two_joints_cm_zup.dae")) + " " +
                     quote(dae("bar_static_cm_zup.dae")) + " -o " + quote(out) + " --fps 8");
  INFO(r.err);
  REQUIRE(r.code == 0);
  dtx::test::require_valid(out);
}
