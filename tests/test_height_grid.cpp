// The height grid's mass transfers: heights follow masses, densities mix by mass, and no
// transfer creates or destroys mass; the grid's kept total (an exact sum) against the full sum.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "soil/detail/HeightGrid.h"
#include "tests/TestSupport.h"

using soil::GridSpec;
using soil::HeightGrid;

namespace {
using soilbox::test::flatGrid;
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

// Oracle: exact arithmetic. Sums whose exact value is known, with rounding cases a running
// double sum gets wrong.
TEST(ExactSum, IsTheExactSumRoundedOnce) {
  soil::ExactSum s;
  EXPECT_EQ(s.value(), 0.0);
  s.add(1e100);
  s.add(1.0);
  s.add(-1e100);
  EXPECT_EQ(s.value(), 1.0);  // a double sum gives 0
  s.subtract(1.0);
  EXPECT_EQ(s.value(), 0.0);
  // Ten times double(0.1) is 1 + 5.55e-17 exactly: nearest double 1 (a running sum: 0.9999...).
  soil::ExactSum tenth;
  for (int k = 0; k < 10; ++k) tenth.add(0.1);
  EXPECT_EQ(tenth.value(), 1.0);
  // 2^53 + 1 is a tie: to even (2^53); with anything more below it rounds up.
  soil::ExactSum tie;
  tie.add(9007199254740992.0);
  tie.add(1.0);
  EXPECT_EQ(tie.value(), 9007199254740992.0);
  tie.add(std::ldexp(1.0, -900));
  EXPECT_EQ(tie.value(), 9007199254740994.0);
  // Subnormals are held exactly, and the extremes of the range do not overflow.
  soil::ExactSum tiny;
  const double least = std::ldexp(1.0, -1074);
  for (int k = 0; k < 3; ++k) tiny.add(least);
  EXPECT_EQ(tiny.value(), 3 * least);
  tiny.add(std::numeric_limits<double>::max());
  tiny.subtract(std::numeric_limits<double>::max());
  EXPECT_EQ(tiny.value(), 3 * least);
  // Negative totals, and non-finite values reported until taken back.
  soil::ExactSum neg;
  neg.add(-2.5);
  neg.add(std::ldexp(1.0, -60));
  EXPECT_EQ(neg.value(), -2.5 + std::ldexp(1.0, -60));
  neg.add(std::numeric_limits<double>::quiet_NaN());
  EXPECT_TRUE(std::isnan(neg.value()));
  neg.subtract(std::numeric_limits<double>::quiet_NaN());
  EXPECT_EQ(neg.value(), -2.5 + std::ldexp(1.0, -60));
}

// Oracle: the full compensated sum over the cells. The grid's O(1) total, kept up by every
// transfer, must equal it over a long random sequence of transfers, and the total must not depend
// on the order in which the same cells reached the same masses.
TEST(HeightGrid, KeptTotalEqualsTheFullSumOverLongRandomSequences) {
  const int nx = 37, ny = 23;
  std::vector<double> z(nx * ny), bed(nx * ny, -0.5);
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (double& v : z) v = 2.0 * u(rng) - 0.5;  // some columns start empty (below bedrock)
  HeightGrid g(GridSpec{nx, ny, 0.1, 0.0, 0.0}, z, bed, 1800.0);
  const auto fullSum = [&g] {  // Neumaier over the cells
    double sum = 0.0, comp = 0.0;
    for (int j = 0; j < g.ny(); ++j)
      for (int i = 0; i < g.nx(); ++i) {
        const double m = g.mass(i, j), t = sum + m;
        comp += std::fabs(sum) >= std::fabs(m) ? (sum - t) + m : (m - t) + sum;
        sum = t;
      }
    return sum + comp;
  };
  double worst = 0.0;
  for (int op = 0; op < 200000; ++op) {
    const int i = static_cast<int>(u(rng) * nx), j = static_cast<int>(u(rng) * ny);
    // Magnitudes from 1e-12 kg to 100 kg: avalanche crumbs beside whole cuts.
    const double kg = std::pow(10.0, -12.0 + 14.0 * u(rng));
    switch (op % 5) {
      case 0:
        g.addMass(i, j, kg, 1000.0 + 1000.0 * u(rng));
        break;
      case 1:
        g.removeMass(i, j, kg);
        break;
      case 2:
        g.squeezeOut(i, j, kg);
        break;
      case 3:
        g.removeAbove(i, j, g.height(i, j) - 0.01 * u(rng));
        break;
      default:
        g.compact(i, j, g.density(i, j) * (1.0 + 0.01 * u(rng)));
        break;
    }
    if (op % 97 == 0) {
      const double full = fullSum();
      worst = std::max(worst, std::fabs(g.totalMass() - full) / full);
      ASSERT_LE(std::fabs(g.totalMass() - full), 1e-12 * full) << "after " << op << " transfers";
    }
  }
  std::printf("kept total against the full sum: worst relative difference %.3e\n", worst);
  // The same masses reached along another path give the same bits.
  HeightGrid h(GridSpec{nx, ny, 0.1, 0.0, 0.0}, std::vector<double>(nx * ny, -0.5), bed, 1800.0);
  for (int j = ny - 1; j >= 0; --j)
    for (int i = nx - 1; i >= 0; --i) h.addMass(i, j, g.mass(i, j), 1800.0);
  EXPECT_EQ(h.totalMass(), g.totalMass());
}
