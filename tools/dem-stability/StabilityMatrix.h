#pragma once
// The DEM stability matrix (docs/dem.md, stability envelope): one cell is a block of 64
// spheres (r = 0.05 m, 1800 kg/m^3) dropped in a box bin on a flat grid, optionally with a heavy
// sphere dropped on it (mass ratio) or a sphere fired down into it (impact speed). A cell passes
// when no value goes non-finite, the total energy (kinetic + gravity + Hertz) never exceeds its
// initial value, no centre passes through the grid or a wall, and the particle mass stays
// bit-exact. Shared by tests/test_dem_stability.cpp (a few cells) and tools/dem-stability (all).
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "soil/detail/HeightGrid.h"
#include "soil/detail/dem/DemWorld.h"
#include "soil/detail/dem/ParticleBlocks.h"

namespace soilbox::demstability {

struct Cell {
  double h = 1.0 / 60.0;     ///< s
  double young = 70e6;       ///< Pa
  double mu = 0.91;          ///< -
  double muR = 0.3;          ///< -
  int iterations = 10;       ///< -
  double massRatio = 0.0;    ///< -, heavy sphere mass / particle mass; 0: none
  double impactSpeed = 0.0;  ///< m/s, sphere fired down into the block; 0: none
  double duration = 1.0;     ///< s
  double damping = 2.0;      ///< -, SPOOK d (DemSettings' default)
};

struct CellResult {
  bool finite = true, noEnergyGain = true, contained = true, massExact = true;
  double worstOverlap = 0.0;  ///< -, max overlap / diameter over the run
  double energyGain = 0.0;    ///< -, (max E - E0) / |E0|, <= 0 when it never grows
  bool pass() const { return finite && noEnergyGain && contained && massExact; }
};

inline CellResult runCell(const Cell& c) {
  constexpr double r = 0.05, half = 0.35;
  soil::GridSpec spec;
  spec.nx = spec.ny = 10;
  spec.x0 = spec.y0 = -0.5;
  const std::vector<double> surface(100, 0.0), bedrock(100, -1.0);
  const soil::HeightGrid grid(spec, surface, bedrock, 1800.0);
  soil::DemSettings s;
  s.particle.youngModulus = s.boundary.youngModulus = c.young;
  s.friction = c.mu;
  s.rollingResistance = c.muR;
  s.iterations = c.iterations;
  s.damping = c.damping;
  soil::DemWorld world(s);
  world.addWall(soil::Wall::box(Eigen::Vector3d(0.0, 0.0, 2.0), Eigen::Vector3d(half, half, 2.0), true));
  soil::SplitMix64 rng(42);
  auto u = [&rng] { return rng.uniform(-1.0, 1.0); };
  for (int k = 0; k < 4; ++k)
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 4; ++i) {
        const double jx = 1e-3 * u();  // one draw per statement: argument order is unspecified
        const double jy = 1e-3 * u();
        world.addParticleOfDensity(
            Eigen::Vector3d(-0.16 + 0.105 * i + jx, -0.16 + 0.105 * j + jy, 0.06 + 0.105 * k), r);
      }
  if (c.massRatio > 0.0) {
    const double m = c.massRatio * world.state().mass[0];
    world.addParticle(Eigen::Vector3d(0.0, 0.0, 0.7), 0.1, m);
  }
  if (c.impactSpeed > 0.0) {
    const int i = world.addParticleOfDensity(Eigen::Vector3d(0.03, 0.02, 0.6), r);
    world.setVelocity(i, Eigen::Vector3d(0.0, 0.0, -c.impactSpeed));
  }
  auto energy = [&] { return world.kineticEnergy() + world.potentialEnergy() + world.elasticEnergy(&grid); };
  const double e0 = energy(), m0 = world.totalMass();
  double eMax = e0;
  CellResult res;
  const int steps = static_cast<int>(std::ceil(c.duration / c.h));
  for (int k = 0; k < steps; ++k) {
    const soil::DemStepStats st = world.step(c.h, &grid);
    res.worstOverlap = std::max(res.worstOverlap, st.maxOverlapRatio);
    const double e = energy();
    if (!std::isfinite(e) || !std::isfinite(st.residual)) {
      res.finite = false;
      break;
    }
    eMax = std::max(eMax, e);
    for (const auto& p : world.state().position)
      if (!(p.z() > 0.0 && std::abs(p.x()) < half && std::abs(p.y()) < half)) res.contained = false;
  }
  res.energyGain = (eMax - e0) / std::abs(e0);
  res.noEnergyGain = eMax <= e0;
  res.massExact = world.totalMass() == m0;
  return res;
}

inline std::string describe(const Cell& c) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "h=%-8.4g E=%-7.0e mu=%-4.2f mu_r=%-3.1f it=%-3d mass=%-6.0e v=%-4.0f d=%g",
                c.h, c.young, c.mu, c.muR, c.iterations, c.massRatio, c.impactSpeed, c.damping);
  return buf;
}

}  // namespace soilbox::demstability
