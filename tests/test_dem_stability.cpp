// The short DEM stability matrix: a few cells of tools/dem-stability at the extremes (coarse and
// fine steps, soft material, no friction, a 1e3 mass ratio, a 20 m/s impact). Pass means
// finite, no energy gain over the start, nothing through the grid or the bin, mass bit-exact.
#include <gtest/gtest.h>

#include "tools/dem-stability/StabilityMatrix.h"

namespace {

using soilbox::demstability::Cell;

void expectStable(const Cell& c) {
  const auto r = soilbox::demstability::runCell(c);
  std::printf("%s: %s, worst overlap/d %.4f, energy excursion %.3e\n",
              soilbox::demstability::describe(c).c_str(), r.pass() ? "pass" : "FAIL", r.worstOverlap,
              r.energyGain);
  EXPECT_TRUE(r.finite);
  EXPECT_TRUE(r.noEnergyGain);
  EXPECT_TRUE(r.contained);
  EXPECT_TRUE(r.massExact);
}

// The cells are inside the envelope docs/dem.md states: tools/dem-stability prints the rest.
TEST(DemStability, DefaultStepConvergedSolve) {
  Cell c;
  c.iterations = 200;
  expectStable(c);
}

TEST(DemStability, CoarseStepSoftMaterial) {
  Cell c;
  c.h = 0.05;
  c.young = 1e5;
  expectStable(c);
}

TEST(DemStability, FineStepSoftFrictionless) {
  Cell c;
  c.h = 1e-3;
  c.young = 1e5;
  c.mu = 0.0;
  c.muR = 0.0;
  c.duration = 0.5;
  expectStable(c);
}

TEST(DemStability, HeavySphereOnThePileMassRatio1e3) {
  Cell c;
  c.h = 1e-3;
  c.massRatio = 1e3;
  c.duration = 0.5;
  expectStable(c);
}

TEST(DemStability, ImpactAt20MetresPerSecond) {
  Cell c;
  c.h = 1e-3;
  c.impactSpeed = 20.0;
  c.duration = 0.5;
  expectStable(c);
}

}  // namespace
