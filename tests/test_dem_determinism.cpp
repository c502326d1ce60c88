// DEM determinism with a golden hash (after box2d's test/test_determinism.c): a fixed scene of a
// few hundred spheres dropped into a bin on a bumpy grid, one bin wall removed mid-run, and a
// box tool moving through the particles, stepped a fixed number of steps; the final
// DemWorld::hash() (the whole state, warm-start impulses included) must equal kGoldenHash.
//
// Why the value is what it is: it digests the bits of every position, velocity, angular
// velocity, the clock, the walls' state and the cached impulses after kSteps steps, so any
// change to the contact law, the solver's order, the broadphase margins, the particle blocks or
// their seed changes it, as does a different floating-point evaluation (the build uses
// -ffp-contract=off and SSE2 doubles; libm's sqrt is exact, pow is glibc's). When a change is
// meant to alter the physics, refresh it: run this test, check the other DEM tests still pass,
// and paste the "final hash" it prints into kGoldenHash with a line in the commit saying why.
#include <gtest/gtest.h>

#include <cinttypes>
#include <cmath>
#include <cstdio>

#include "soil/detail/HeightGrid.h"
#include "soil/detail/dem/DemWorld.h"
#include "soil/detail/dem/ParticleBlocks.h"

namespace {

using Eigen::Vector3d;
constexpr double kR = 0.05;
constexpr double kH = 1.0 / 60.0;
constexpr int kSteps = 150;
constexpr std::uint64_t kGoldenHash = 0x46926c382dcb7175ull;

struct Scene {
  soil::HeightGrid grid;
  soil::DemWorld world;
};

soil::HeightGrid bumpyGrid() {
  soil::GridSpec spec;
  spec.nx = spec.ny = 16;
  spec.x0 = spec.y0 = -0.8;
  std::vector<double> surface(256), bedrock(256, -1.0);
  for (int q = 0; q < 256; ++q) surface[q] = 0.015 * std::sin(0.9 * q);
  return soil::HeightGrid(spec, surface, bedrock, 1800.0);
}

// The tool sweeps in from +x at 0.6 m/s after the bin's +x wall is removed at 0.75 s.
soil::ToolShape toolAt(int step) {
  soil::ToolShape tool;
  tool.halfExtents = Vector3d(0.05, 0.3, 0.15);
  tool.linearVelocity = Vector3d(-0.6, 0.0, 0.0);
  tool.pose.translation() = Vector3d(0.75 + tool.linearVelocity.x() * step * kH, 0.0, 0.17);
  return tool;
}

// The settings the golden was made with, spelled out so that a change of the defaults does not
// move it (the default rolling resistance has since become 0.25).
soil::DemSettings goldenSettings() {
  soil::DemSettings d;
  d.rollingResistance = 0.1;
  return d;
}

Scene makeScene() {
  Scene s{bumpyGrid(), soil::DemWorld(goldenSettings())};
  const double half = 0.3;
  s.world.addWall(soil::Wall::plane(Vector3d(-half, 0.0, 0.0), Vector3d::UnitX()));
  s.world.addWall(soil::Wall::plane(Vector3d(0.0, -half, 0.0), Vector3d::UnitY()));
  s.world.addWall(soil::Wall::plane(Vector3d(0.0, half, 0.0), -Vector3d::UnitY()));
  soil::Wall door = soil::Wall::plane(Vector3d(half, 0.0, 0.0), -Vector3d::UnitX());
  door.removeTime = 0.75;
  s.world.addWall(door);
  const auto block =
      soil::latticeBlock(soil::BlockRegion::box(Vector3d(-half, -half, 0.05), Vector3d(half, half, 1.2)), kR,
                         soil::Lattice::HexagonalClosePacked, 0.1, 17);
  for (const Vector3d& x : block) s.world.addParticleOfDensity(x, kR);
  return s;
}

void run(Scene& s, int from, int to) {
  for (int k = from; k < to; ++k) {
    s.world.setTools({toolAt(k)});
    s.world.step(kH, &s.grid);
  }
}

TEST(DemDeterminism, FinalHashEqualsTheGoldenValue) {
  Scene a = makeScene();
  std::printf("scene: %d particles, %d steps of %.5f s\n", a.world.particleCount(), kSteps, kH);
  EXPECT_GT(a.world.particleCount(), 200);
  run(a, 0, kSteps);
  const std::uint64_t hash = a.world.hash();
  std::printf("final hash 0x%016" PRIx64 "\n", hash);
  Scene b = makeScene();
  run(b, 0, kSteps);
  EXPECT_EQ(hash, b.world.hash());
  EXPECT_EQ(hash, kGoldenHash);
  // The door opened and the tool pushed particles out of the bin: the scene exercised them.
  double maxX = -INFINITY;
  for (const Vector3d& x : a.world.state().position) maxX = std::max(maxX, x.x());
  EXPECT_GT(maxX, 0.3 + kR);
}

// state() holds everything the future depends on: a world restored to a mid-run state ends
// where the uninterrupted run ends.
TEST(DemDeterminism, RestoredStateContinuesBitIdentically) {
  Scene a = makeScene();
  run(a, 0, kSteps / 2);
  const soil::DemState saved = a.world.state();
  run(a, kSteps / 2, kSteps);
  Scene b = makeScene();
  b.world.restoreState(saved);
  run(b, kSteps / 2, kSteps);
  EXPECT_EQ(a.world.hash(), b.world.hash());
  Scene c = makeScene();
  run(c, 0, kSteps - 1);
  EXPECT_NE(a.world.hash(), c.world.hash());
}

}  // namespace
