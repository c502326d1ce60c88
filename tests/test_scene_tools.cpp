// Scene tools ([[tools]], soil bins without a vehicle): the keyframed path, the loader's checks,
// and a plate pushed through the bin feeling the soil as the blade does: Coulomb's passive earth
// pressure plus the berm's friction at two cut depths, with the ledger exact.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "soil/detail/Constants.h"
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

std::string binScene(double edgeDepth, double speed) {
  const double centreZ = 0.6 - edgeDepth;  // the plate is 1.2 m tall, its frame at its centre
  return "name = \"bin\"\n[simulation]\nduration = 3.0\n[terrain]\nsize_x = 10.0\nsize_y = 5.0\n"
         "origin_x = -2.0\norigin_y = -2.5\nsoil_depth = 1.0\n[soil.bekker]\ncohesion = 0.0\n"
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

// Oracle: the earthmoving equation for an upright plate in cohesionless soil is Coulomb's passive
// earth pressure P = 1/2 gamma d^2 K_p w, inclined at delta to the face normal; the berm adds
// tan(phi) M g (as tests/test_excavation.cpp checks for the excavator alone). A scene tool must
// feel exactly that through the whole step, at both depths and speeds, and move no mass off the books.
TEST(SceneTools, PlateInABinFeelsPassivePressurePlusBermFriction) {
  for (const double depth : {0.15, 0.30})
    for (const double speed : {0.3, 1.0}) {
      SCOPED_TRACE("depth " + std::to_string(depth) + " speed " + std::to_string(speed));
      const SceneConfig scene = parseScene(binScene(depth, speed), "bin.toml");
      Simulation sim(scene, Replay{});
      for (int k = 0; k < 120; ++k) {
        sim.step();
        ASSERT_LE(std::fabs(sim.lastStep().massDrift), 1e-9);
      }
      const soil::SoilSettings& s = scene.soil;
      const double phi = soil::degToRad(s.bekker.frictionAngleDeg);
      const double delta = soil::degToRad(s.excavation.toolFrictionAngleDeg);
      const double root = std::sqrt(std::sin(phi + delta) * std::sin(phi) / std::cos(delta));
      const double kp = std::cos(phi) * std::cos(phi) / (std::cos(delta) * (1.0 - root) * (1.0 - root));
      const double p = 0.5 * s.material.looseDensity * soil::kGravity * depth * depth * kp * 2.0;
      const double berm = std::tan(phi) * sim.lastStep().excavation.bermMass * soil::kGravity;
      const soil::ToolLoad& load = sim.lastStep().toolLoads.at(0);
      EXPECT_NEAR(-load.force.x(), p * std::cos(delta) + berm, 1e-6 * p);
      EXPECT_NEAR(load.force.z(), p * std::sin(delta), 1e-6 * p);
      EXPECT_NEAR(load.force.y(), 0.0, 1e-9 * p);
      EXPECT_GT(sim.lastStep().excavation.bermMass, 0.0);
    }
}

TEST(SceneTools, CommittedBinSceneLoads) {
  const SceneConfig s = loadScene(std::string(SOILBOX_SOURCE_DIR) + "/assets/scenes/bin-plate.toml");
  EXPECT_FALSE(s.dozer.has_value());
  ASSERT_EQ(s.tools.size(), 1u);
  EXPECT_EQ(s.tools[0].name, "plate");
  EXPECT_EQ(s.tools[0].boxes.size(), 1u);
  EXPECT_EQ(s.tools[0].keyframes.size(), 2u);
}
