// The height grid's mass transfers: heights follow masses, densities mix by mass, and no
// transfer creates or destroys mass.
#include <gtest/gtest.h>

#include "soil/HeightGrid.h"

using soil::GridSpec;
using soil::HeightGrid;

namespace {
HeightGrid flatGrid(int nx, int ny, double z, double bed, double rho) {
  GridSpec s{nx, ny, 0.1, 0.0, 0.0};
  return HeightGrid(s, std::vector<double>(nx * ny, z), std::vector<double>(nx * ny, bed), rho);
}
}  // namespace

TEST(HeightGrid, MassFollowsDepthAndDensity) {
  HeightGrid g = flatGrid(4, 3, 1.0, 0.0, 1800.0);
  EXPECT_DOUBLE_EQ(g.mass(1, 1), 1.0 * 1800.0 * 0.01);
  EXPECT_NEAR(g.totalMass(), 12 * 18.0, 1e-12);
  EXPECT_NEAR(g.totalVolume(), 12 * 0.01, 1e-15);
}

TEST(HeightGrid, TransfersConserveMassAndMixDensity) {
  HeightGrid g = flatGrid(4, 3, 1.0, 0.0, 2000.0);
  const double m0 = g.totalMass();
  const double cut = g.removeAbove(0, 0, 0.5);
  EXPECT_NEAR(cut, 0.5 * 2000.0 * 0.01, 1e-12);
  EXPECT_NEAR(g.height(0, 0), 0.5, 1e-12);
  g.addMass(1, 0, cut, 1000.0);  // loose soil on dense soil: volumes add
  const double volume = 1.0 * 0.01 + cut / 1000.0;
  EXPECT_NEAR(g.density(1, 0), (20.0 + cut) / volume, 1e-9);
  EXPECT_NEAR(g.height(1, 0), volume / 0.01, 1e-12);
  EXPECT_NEAR(g.totalMass(), m0, 1e-12);
  g.compact(1, 0, 2100.0);
  EXPECT_NEAR(g.totalMass(), m0, 1e-12);
  EXPECT_NEAR(g.height(1, 0), (20.0 + cut) / 2100.0 / 0.01, 1e-12);
  // Compaction opens a gap between the Bekker reference and the surface; transfers do not.
  EXPECT_GT(g.bekkerReference(1, 0) - g.height(1, 0), 0.0);
  EXPECT_NEAR(g.bekkerReference(0, 0), g.height(0, 0), 1e-12);
}

TEST(HeightGrid, NothingIsCutBelowBedrock) {
  HeightGrid g = flatGrid(2, 2, 1.0, 0.8, 1800.0);
  const double cut = g.removeAbove(0, 0, -5.0);
  EXPECT_NEAR(cut, 0.2 * 1800.0 * 0.01, 1e-12);
  EXPECT_DOUBLE_EQ(g.height(0, 0), 0.8);
  EXPECT_DOUBLE_EQ(g.removeMass(0, 0, 1.0), 0.0);
}

TEST(HeightGrid, BilinearSurfaceAndNormal) {
  GridSpec s{3, 3, 1.0, 0.0, 0.0};
  std::vector<double> z(9), bed(9, -1.0);
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 3; ++i) z[j * 3 + i] = 0.5 * i;  // slope 0.5 along x
  HeightGrid g(s, z, bed, 1800.0);
  EXPECT_NEAR(g.surfaceHeightAt(1.0, 1.5), 0.25, 1e-12);
  const Eigen::Vector3d n = g.surfaceNormalAt(1.5, 1.5);
  EXPECT_NEAR(n.x(), -0.5 / std::sqrt(1.25), 1e-12);
  EXPECT_NEAR(n.z(), 1.0 / std::sqrt(1.25), 1e-12);
}

TEST(HeightGrid, HashSeesEveryTransfer) {
  HeightGrid a = flatGrid(3, 3, 1.0, 0.0, 1800.0);
  HeightGrid b = flatGrid(3, 3, 1.0, 0.0, 1800.0);
  EXPECT_EQ(a.hash(), b.hash());
  b.addMass(2, 2, 1e-9, 1800.0);
  EXPECT_NE(a.hash(), b.hash());
}
