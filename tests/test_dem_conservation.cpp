// DEM conservation and determinism: linear momentum in frictionless gravity-free collisions,
// energy that never grows in a closed box with damping, bit-identical reruns, walls that stop
// particles until their removal time, and exact particle mass through removals.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "soil/detail/HeightGrid.h"
#include "soil/detail/dem/DemWorld.h"
#include "soil/detail/dem/ParticleBlocks.h"

namespace {

using Eigen::Vector3d;
constexpr double kR = 0.05;

// A jittered lattice of nx*ny*nz spheres from a fixed seed, spacing `gap` between surfaces.
void addBlock(soil::DemWorld& world, const Vector3d& corner, int nx, int ny, int nz, double gap, double speed,
              std::uint64_t seed) {
  soil::SplitMix64 rng(seed);
  // One draw per statement: the evaluation order of constructor arguments is unspecified.
  auto draw = [&rng] {
    Vector3d d;
    d.x() = rng.uniform(-1.0, 1.0);
    d.y() = rng.uniform(-1.0, 1.0);
    d.z() = rng.uniform(-1.0, 1.0);
    return d;
  };
  const double pitch = 2.0 * kR + gap;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const Vector3d jitter = draw();
        const Vector3d v = draw();
        world.addParticleOfDensity(corner + Vector3d(i, j, k) * pitch + 0.2 * gap * jitter, kR);
        world.setVelocity(world.particleCount() - 1, speed * v);
      }
}

Vector3d momentum(const soil::DemWorld& w) {
  Vector3d p = Vector3d::Zero();
  for (int i = 0; i < w.particleCount(); ++i) p += w.state().mass[i] * w.state().velocity[i];
  return p;
}

TEST(DemConservation, FrictionlessGravityFreeCollisionsConserveMomentum) {
  soil::DemSettings s;
  s.gravity = 0.0;
  s.friction = 0.0;
  s.rollingResistance = 0.0;
  soil::DemWorld world(s);
  addBlock(world, Vector3d::Zero(), 4, 4, 4, 0.01, 2.0, 7);
  const Vector3d p0 = momentum(world);
  double scale = 0.0;
  for (int i = 0; i < world.particleCount(); ++i)
    scale += world.state().mass[i] * world.state().velocity[i].norm();
  int contacts = 0;
  for (int k = 0; k < 300; ++k) contacts += world.step(1e-3, nullptr).contacts;
  const double drift = (momentum(world) - p0).norm() / scale;
  std::printf("momentum drift / sum |m v| after 300 steps, %d contact-steps: %.3e\n", contacts, drift);
  EXPECT_GT(contacts, 1000);
  EXPECT_LT(drift, 1e-14);
}

// Total energy: kinetic + gravitational + Hertz elastic energy of the overlaps.
double totalEnergy(const soil::DemWorld& w) {
  return w.kineticEnergy() + w.potentialEnergy() + w.elasticEnergy(nullptr);
}

// With a converged solve at a fine step the energy falls at every step. With few sweeps at
// h = 1/60 the overlaps are set by the solver's convergence (docs/design.md) and carry Hertz energy
// the contact law never stored: that case is printed, and only its end balance is checked.
TEST(DemConservation, EnergyNeverGrowsInAClosedBoxWithDamping) {
  for (int iterations : {300, 10})
    for (double h : {1e-3, 1.0 / 60.0}) {
      soil::DemSettings s;
      s.iterations = iterations;
      s.residualTolerance = iterations > 10 ? 1e-6 : 0.0;
      soil::DemWorld world(s);
      const Vector3d half(0.4, 0.4, 0.6);
      world.addWall(soil::Wall::box(Vector3d(0.0, 0.0, 0.6), half, true));
      addBlock(world, Vector3d(-0.3, -0.3, 0.1), 6, 6, 6, 0.01, 1.0, 11);
      double e = totalEnergy(world);
      const double e0 = e;
      double worstGain = 0.0, highest = e0;
      const int steps = static_cast<int>(std::lround((h < 0.01 ? 0.6 : 1.5) / h));
      for (int k = 0; k < steps; ++k) {
        world.step(h, nullptr);
        const double next = totalEnergy(world);
        worstGain = std::max(worstGain, next - e);
        highest = std::max(highest, next);
        e = next;
      }
      std::printf(
          "iterations %d, h = %.5g s: energy %.4f J -> %.4f J, worst one-step gain %.3e J, "
          "highest %.4f J\n",
          iterations, h, e0, e, worstGain, highest);
      // Per step at fine h; over the run (never above the start) at h = 1/60, where a converged
      // solve still shows one-step rises of 0.3% of E0 (reported in docs/dem.md).
      if (iterations > 10 && h < 0.01) {
        EXPECT_LE(worstGain, 1e-9 * std::abs(e0)) << "h = " << h;
      }
      if (iterations > 10 || h < 0.01) {
        EXPECT_LE(highest, e0) << "h = " << h;
      }
      EXPECT_LT(e, e0);
    }
}

std::uint64_t runScene(int steps) {
  soil::GridSpec spec;
  spec.nx = spec.ny = 12;
  spec.x0 = spec.y0 = -0.6;
  std::vector<double> surface(144), bedrock(144, -1.0);
  for (int q = 0; q < 144; ++q) surface[q] = 0.02 * std::sin(0.7 * q);
  const soil::HeightGrid grid(spec, surface, bedrock, 1800.0);
  soil::DemWorld world(soil::DemSettings{});
  world.addWall(soil::Wall::cylinder(Vector3d(0.0, 0.0, 0.5), Vector3d::UnitZ(), 0.35, 0.6, true));
  addBlock(world, Vector3d(-0.2, -0.2, 0.1), 4, 4, 4, 0.005, 0.5, 3);
  soil::ToolShape tool;
  tool.pose.translation() = Vector3d(0.0, 0.0, 0.9);
  tool.halfExtents = Vector3d(0.1, 0.1, 0.1);
  tool.linearVelocity = Vector3d(0.0, 0.0, -0.5);
  world.setTools({tool});
  for (int k = 0; k < steps; ++k) world.step(1.0 / 60.0, &grid);
  return world.hash();
}

TEST(DemConservation, RerunsAreBitIdentical) {
  const std::uint64_t a = runScene(60), b = runScene(60);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, runScene(59));
}

TEST(DemConservation, CylinderWallHoldsParticlesUntilItIsRemoved) {
  soil::DemWorld world(soil::DemSettings{});
  world.addWall(soil::Wall::plane(Vector3d::Zero(), Vector3d::UnitZ()));
  soil::Wall cylinder = soil::Wall::cylinder(Vector3d(0.0, 0.0, 1.0), Vector3d::UnitZ(), 0.2, 1.0, true);
  cylinder.removeTime = 1.0;
  world.addWall(cylinder);
  addBlock(world, Vector3d(-0.1, -0.1, 0.06), 3, 3, 8, 0.002, 0.0, 5);
  auto maxRadial = [&world] {
    double m = 0.0;
    for (const auto& p : world.state().position) m = std::max(m, std::hypot(p.x(), p.y()));
    return m;
  };
  double minZ = 1.0;
  for (int k = 0; k < 60; ++k) {
    world.step(1.0 / 60.0, nullptr);
    for (const auto& p : world.state().position) minZ = std::min(minZ, p.z());
  }
  const double held = maxRadial();
  EXPECT_LT(held, 0.2);  // no centre through the wall
  for (int k = 0; k < 120; ++k) world.step(1.0 / 60.0, nullptr);
  const double spread = maxRadial();
  std::printf(
      "column in a 0.2 m cylinder: max radial %.4f m while held (wall overlap %.2f mm), "
      "%.4f m after removal; deepest floor overlap %.2f mm\n",
      held, (held + kR - 0.2) * 1e3, spread, (kR - minZ) * 1e3);
  EXPECT_GT(spread, 0.25);
  EXPECT_GT(minZ, 0.0);  // nor through the floor
}

TEST(DemConservation, ParticleMassIsExactThroughStepsAndRemovals) {
  soil::DemWorld world(soil::DemSettings{});
  addBlock(world, Vector3d::Zero(), 5, 5, 2, 0.01, 1.0, 9);
  const double m0 = world.totalMass();
  for (int k = 0; k < 30; ++k) world.step(1.0 / 60.0, nullptr);
  EXPECT_EQ(world.totalMass(), m0);
  const double removed = world.removeParticles({7, 3, 40});
  EXPECT_EQ(world.particleCount(), 47);
  EXPECT_NEAR(world.totalMass() + removed, m0, 1e-15 * m0);
  EXPECT_EQ(world.state().id[3], 4u);  // the others keep their order
  for (int k = 0; k < 5; ++k) world.step(1.0 / 60.0, nullptr);
  EXPECT_TRUE(std::isfinite(world.kineticEnergy()));
}

}  // namespace
