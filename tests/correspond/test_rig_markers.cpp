// joint_key and rig_markers (docs/markers.md, "Markers from rigs").
#include <catch2/catch.hpp>

#include "dtx/error.h"
#include "dtx/markers.h"
#include "fixtures.h"

using namespace dtx;
using Catch::Matchers::Contains;

TEST_CASE("joint_key: rig prefixes, case, separators and sides", "[correspond][rig]") {
  CHECK(joint_key("mixamorig:LeftUpLeg") == "upleg.l");
  CHECK(joint_key("Bip01 L UpLeg") == "upleg.l");
  CHECK(joint_key("up_leg_L") == "upleg.l");
  CHECK(joint_key("Armature|RightHand") == "hand.r");
  CHECK(joint_key("hand.R") == "hand.r");
  CHECK(joint_key("Hips") == joint_key("mixamorig_hips"));
  CHECK(joint_key("Spine1") == "spine1");
  CHECK(joint_key("Spine1") != joint_key("Spine2"));
  CHECK(joint_key("LeftArm") != joint_key("RightArm"));
  CHECK(joint_key("") == "");
  CHECK(joint_key("mixamorig:") == "");
}

namespace {
// A rig on a welded sphere: joint k dominates the vertices nearest to its position.
Rig sphere_rig(const WeldedMesh& w, const std::vector<std::string>& names, const std::vector<Eigen::Vector3d>& at) {
  Rig r;
  r.joints = names;
  r.positions = at;
  r.weights = Eigen::MatrixXd::Zero(w.mesh.V.rows(), Eigen::Index(names.size()));
  for (Eigen::Index v = 0; v < w.mesh.V.rows(); ++v) {
    int best = 0;
    for (int k = 1; k < int(at.size()); ++k)
      if ((w.mesh.V.row(v).transpose() - at[k]).norm() < (w.mesh.V.row(v).transpose() - at[best]).norm()) best = k;
    r.weights(v, best) = 1;
  }
  return r;
}
}  // namespace

TEST_CASE("rig_markers: pairs by name, key and map, markers on the dominated vertex nearest each joint", "[correspond][rig]") {
  const WeldedMesh w = weld(test::icosphere(2));
  const std::vector<Eigen::Vector3d> at = {{0.5, 0, 0}, {-0.5, 0, 0}, {0, 0.5, 0}, {0, -0.5, 0}, {0, 0, 0.5}};
  const Rig src = sphere_rig(w, {"Hips", "LeftArm", "RightArm", "Foo", "Tail"}, at);
  const Rig tgt = sphere_rig(w, {"mixamorig:Hips", "arm_L", "arm_R", "Bar", "Head"}, at);
  const RigMarkers r = rig_markers(src, w, tgt, w);
  CHECK(r.pairs.size() == 3);
  CHECK(r.unmatched_source == std::vector<std::string>{"Foo", "Tail"});
  CHECK(r.unmatched_target == std::vector<std::string>{"Bar", "Head"});
  for (const MarkerSpec& m : r.markers.markers) CHECK((m.source.position - m.target.position).norm() < 1e-12);
  // Each marker lies on the sphere nearest its joint: (1, 0, 0) for "Hips".
  CHECK((r.markers.markers[0].source.position - Eigen::Vector3d(1, 0, 0)).norm() < 1e-9);

  const RigMarkers mapped = rig_markers(src, w, tgt, w, {{"Foo", "Bar"}});
  CHECK(mapped.pairs.size() == 4);
  CHECK(mapped.markers.markers.back().name == "Foo -> Bar");

  // Fewer than 3 pairs: refused, naming what did not pair.
  const Rig other = sphere_rig(w, {"a", "b", "Hips", "c", "d"}, at);
  CHECK_THROWS_WITH(rig_markers(src, w, other, w), Contains("1 joint pairs") && Contains("LeftArm") && Contains("--joint-map"));
}
