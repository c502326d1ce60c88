// Scene tools ([[tools]], soil bins without a vehicle): the keyframed path, the loader's checks,
// and a plate pushed through the bin feeling the soil as the blade does: the passive earth pressure
// plus the berm's friction at two cut depths, with the ledger exact.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "soil/detail/Constants.h"
#include "soil/detail/Excavation.h"
#include "src/InputError.h"
#include "src/Replay.h"
#include "src/SceneLoader.h"
#include "src/Simulation.h"

using namespace soilbox;

namespace {

SceneTool plateWithKeys() {
  SceneTool t;
  t.name = "plate";
  t.boxes.push_back(SceneToolBox{});
  t.keyframes = {{0.0, {0.0, 0.0, 1.0}, 0.0}, {2.0, {2.0, 0.0, 1.0}, 10.0}, {4.0, {2.0, 0.0, 0.0}, 10.0}};
  return t;
}

// soilKeys: extra lines for [soil.bekker] (then any further soil tables).
std::string binScene(double edgeDepth, double speed, const std::string& soilKeys = "") {
  const double centreZ = 0.6 - edgeDepth;  // the plate is 1.2 m tall, its frame at its centre
  return "name = \"bin\"\n[simulation]\nduration = 3.0\n[terrain]\nsize_x = 10.0\nsize_y = 5.0\n"
         "origin_x = -2.0\norigin_y = -2.5\nsoil_depth = 1.0\n[soil.bekker]\ncohesion = 0.0\n" +
         soilKeys +
         "[vehicle]\nenabled = false\n[[tools]]\nname = \"plate\"\n[[tools.box]]\nsize = [0.05, 2.0, 1.2]\n"
         "[[tools.keyframe]]\nt = 0.0\nposition = [0.0, 0.0, " +
         std::to_string(centreZ) + "]\n[[tools.keyframe]]\nt = 10.0\nposition = [" +
         std::to_string(10.0 * speed) + ", 0.0, " + std::to_string(centreZ) + "]\n";
}

}  // namespace

// Oracle: linear interpolation of position and pitch between keyframes, held outside them.
TEST(SceneTools, PathIsLinearBetweenKeyframesAndHeldOutside) {
  const SceneTool t = plateWithKeys();
  const SceneToolState before = sceneToolState(t, -1.0);
  EXPECT_EQ(before.frame.translation(), Eigen::Vector3d(0.0, 0.0, 1.0));
  EXPECT_EQ(before.velocity, Eigen::Vector3d::Zero());
  const SceneToolState mid = sceneToolState(t, 1.0);
  EXPECT_NEAR((mid.frame.translation() - Eigen::Vector3d(1.0, 0.0, 1.0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((mid.velocity - Eigen::Vector3d(1.0, 0.0, 0.0)).norm(), 0.0, 1e-12);
  // 5 deg of pitch at 5 deg/s about y: the face (+x) turns downwards.
  EXPECT_NEAR(mid.angularVelocity.y(), soil::degToRad(5.0), 1e-12);
  EXPECT_NEAR((mid.frame.linear() * Eigen::Vector3d::UnitX()).z(), -std::sin(soil::degToRad(5.0)), 1e-12);
  EXPECT_NEAR(mid.travel, 1.0, 1e-12);
  const SceneToolState down = sceneToolState(t, 3.0);
  EXPECT_NEAR((down.velocity - Eigen::Vector3d(0.0, 0.0, -0.5)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(down.angularVelocity.norm(), 0.0, 1e-12);
  EXPECT_NEAR(down.travel, 2.5, 1e-12);
  const SceneToolState after = sceneToolState(t, 9.0);
  EXPECT_EQ(after.frame.translation(), Eigen::Vector3d(2.0, 0.0, 0.0));
  EXPECT_EQ(after.velocity, Eigen::Vector3d::Zero());
  EXPECT_NEAR(after.travel, 3.0, 1e-12);
}

TEST(SceneTools, LoaderRefusesBadTools) {
  const std::string ok = binScene(0.15, 1.0);
  EXPECT_NO_THROW(parseScene(ok, "bin.toml"));
  const struct {
    std::string text;
    std::string expect;
  } cases[] = {
      {"[[tools]]\n[[tools.box]]\nsize = [1, 1, 1]\n[[tools.keyframe]]\nt = 0\nposition = [0, 0, 0]\n",
       "'name'"},
      {"[[tools]]\nname = \"a b\"\n", "letters, digits"},
      {"[[tools]]\nname = \"a\"\n[[tools.keyframe]]\nt = 0\nposition = [0, 0, 0]\n", "[[tools.box]]"},
      {"[[tools]]\nname = \"a\"\n[[tools.box]]\nsize = [1, 1, 1]\n", "[[tools.keyframe]]"},
      {"[[tools]]\nname = \"a\"\n[[tools.box]]\nsize = [1, 1, 1]\n[[tools.keyframe]]\nt = 1\nposition = [0, "
       "0, 0]\n"
       "[[tools.keyframe]]\nt = 1\nposition = [1, 0, 0]\n",
       "increasing"},
      {"[[tools]]\nname = \"a\"\n[[tools.box]]\nsize = [1, 0, 1]\n[[tools.keyframe]]\nt = 0\nposition = [0, "
       "0, 0]\n",
       "positive"},
      {"[[tools]]\nname = \"a\"\n[[tools.box]]\nsize = [1, 1, 1]\n[[tools.keyframe]]\nt = 0\nposition = [0, "
       "0, 0]\n"
       "[[tools]]\nname = \"a\"\n[[tools.box]]\nsize = [1, 1, 1]\n[[tools.keyframe]]\nt = 0\nposition = [0, "
       "0, 0]\n",
       "no other tool"},
      {"[[tools]]\nname = \"a\"\nspeed = 3\n[[tools.box]]\nsize = [1, 1, 1]\n[[tools.keyframe]]\nt = 0\n"
       "position = [0, 0, 0]\n",
       "speed"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.text);
    try {
      parseScene(c.text, "tools.toml");
      ADD_FAILURE() << "accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(c.expect), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("tools.toml:"), std::string::npos) << e.what();
    }
  }
}

namespace {

// Pushes the plate 120 steps with the ledger exact and checks the last step's load against the
// passive load of the scene's mechanisms (tests/test_excavation.cpp checks those factors against
// Coulomb's and Rankine's closed forms and Caquot and Kerisel's table) plus the berm's tan(phi) M g.
// Returns K_p = 2 N_gamma.
double plateKp(const SceneConfig& scene, double depth) {
  Simulation sim(scene, Replay{});
  for (int k = 0; k < 120; ++k) {
    sim.step();
    EXPECT_LE(std::fabs(sim.lastStep().massDrift), 1e-9);
  }
  const soil::SoilSettings& s = scene.soil;
  const double phi = soil::degToRad(s.bekker.frictionAngleDeg);
  const double delta = soil::degToRad(s.excavation.toolFrictionAngleDeg);
  const soil::EarthmovingFactors f =
      soil::earthmovingFactors(soil::kPi / 2.0, phi, delta, 1.0, 0.0, 0.0, s.excavation.passiveFailure);
  const double p = s.material.looseDensity * soil::kGravity * depth * depth * f.nGamma * 2.0;
  const double berm = std::tan(phi) * sim.lastStep().excavation.bermMass * soil::kGravity;
  const soil::ToolLoad& load = sim.lastStep().toolLoads.at(0);
  EXPECT_NEAR(-load.force.x(), p * std::cos(delta) + berm, 1e-6 * p);
  EXPECT_NEAR(load.force.z(), p * std::sin(delta), 1e-6 * p);
  EXPECT_NEAR(load.force.y(), 0.0, 1e-9 * p);
  EXPECT_GT(sim.lastStep().excavation.bermMass, 0.0);
  return 2.0 * f.nGamma;
}

double coulombKp(double phi, double delta) {
  const double root = std::sqrt(std::sin(phi + delta) * std::sin(phi) / std::cos(delta));
  return std::cos(phi) * std::cos(phi) / (std::cos(delta) * (1.0 - root) * (1.0 - root));
}

const std::string kLeast = "[soil.excavation]\npassive_failure = \"least\"\n";

}  // namespace

// Oracle: an upright plate in cohesionless soil feels the passive earth pressure
// P = 1/2 gamma d^2 K_p w, inclined at delta to the face normal, plus the berm's tan(phi) M g, through
// the whole step, at both depths and speeds, moving no mass off the books. By default (the planar
// wedge) K_p is Coulomb's (as tests/test_excavation.cpp checks for the excavator alone).
TEST(SceneTools, PlateInABinFeelsPassivePressurePlusBermFriction) {
  for (const double depth : {0.15, 0.30})
    for (const double speed : {0.3, 1.0}) {
      SCOPED_TRACE("depth " + std::to_string(depth) + " speed " + std::to_string(speed));
      const SceneConfig scene = parseScene(binScene(depth, speed), "bin.toml");
      ASSERT_EQ(scene.soil.excavation.passiveFailure, soil::PassiveFailure::Planar);
      const double kp = coulombKp(soil::degToRad(scene.soil.bekker.frictionAngleDeg),
                                  soil::degToRad(scene.soil.excavation.toolFrictionAngleDeg));
      EXPECT_NEAR(plateKp(scene, depth), kp, 1e-6 * kp);
    }
}

// The same with passive_failure = "least": with wall friction K_p is the log spiral's, bracketed by
// two closed forms for a vertical wall and level ground:
// Lancellotta's (2002, Geotechnique 52(8)) lower-bound stress field,
//   K_p = cos d / (1 - sin phi) (cos d + sqrt(sin^2 phi - sin^2 d)) exp(2 theta tan phi),
//   2 theta = asin(sin d / sin phi) + d,
// and Coulomb's planar wedge above it (an upper bound the spiral lowers); on a row of Caquot and
// Kerisel's table (phi 30, delta 15 deg: 4.5, to two figures) it must match that.
TEST(SceneTools, PlateInABinFeelsTheLogSpiralsPassivePressureWithLeast) {
  for (const double depth : {0.15, 0.30})
    for (const double speed : {0.3, 1.0}) {
      SCOPED_TRACE("depth " + std::to_string(depth) + " speed " + std::to_string(speed));
      const SceneConfig scene = parseScene(binScene(depth, speed, kLeast), "bin.toml");
      const double kp = plateKp(scene, depth);
      const double phi = soil::degToRad(scene.soil.bekker.frictionAngleDeg);
      const double delta = soil::degToRad(scene.soil.excavation.toolFrictionAngleDeg);
      ASSERT_GT(delta, 0.0);
      const double coulomb = coulombKp(phi, delta);
      const double twoTheta = std::asin(std::sin(delta) / std::sin(phi)) + delta;
      const double lancellotta =
          std::cos(delta) / (1.0 - std::sin(phi)) *
          (std::cos(delta) + std::sqrt(std::pow(std::sin(phi), 2) - std::pow(std::sin(delta), 2))) *
          std::exp(twoTheta * std::tan(phi));
      EXPECT_GT(kp, lancellotta);
      EXPECT_LT(kp, coulomb);
      std::printf("[figures] phi %.0f, delta %.0f deg: K_p %.2f (Lancellotta %.2f, Coulomb %.2f)\n",
                  scene.soil.bekker.frictionAngleDeg, scene.soil.excavation.toolFrictionAngleDeg, kp,
                  lancellotta, coulomb);
    }
  const double depth = 0.30;
  const SceneConfig table = parseScene(
      binScene(
          depth, 1.0,
          "friction_angle_deg = 30.0\n[soil.excavation]\ntool_friction_angle_deg = 15.0\npassive_failure = "
          "\"least\"\n"),
      "bin.toml");
  const double kp = plateKp(table, depth);
  EXPECT_LE(std::fabs(kp / 4.5 - 1.0), 0.10);
  std::printf("[figures] phi 30, delta 15 deg: K_p %.2f against Caquot-Kerisel 4.5\n", kp);
}

TEST(SceneTools, CommittedBinSceneLoads) {
  const SceneConfig s = loadScene(std::string(SOILBOX_SOURCE_DIR) + "/assets/scenes/bin-plate.toml");
  EXPECT_FALSE(s.dozer.has_value());
  ASSERT_EQ(s.tools.size(), 1u);
  EXPECT_EQ(s.tools[0].name, "plate");
  EXPECT_EQ(s.tools[0].boxes.size(), 1u);
  EXPECT_EQ(s.tools[0].keyframes.size(), 2u);
}
