// Initial particle blocks (soil/detail/dem/ParticleBlocks.h): no two spheres overlap, every sphere lies
// inside its region, lattice counts match the closed-form site count, the HCP lattice has the
// HCP neighbour structure, a random loose packing's solid fraction lies below the random
// sequential addition limit, and a seed gives the same centres every time (the generator's
// output is checked against splitmix64's published first value).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "soil/detail/dem/ParticleBlocks.h"

namespace {

using Eigen::Vector3d;
using soil::BlockRegion;
using soil::Lattice;
constexpr double kR = 0.05;

// Smallest centre distance over all pairs (brute force: the oracle for the generators' grids).
double minDistance(const std::vector<Vector3d>& x) {
  double best = INFINITY;
  for (std::size_t i = 0; i < x.size(); ++i)
    for (std::size_t j = i + 1; j < x.size(); ++j) best = std::min(best, (x[i] - x[j]).norm());
  return best;
}

void expectValid(const std::vector<Vector3d>& x, const BlockRegion& region, double r) {
  ASSERT_FALSE(x.empty());
  for (const Vector3d& c : x) EXPECT_TRUE(region.containsSphere(c, r)) << c.transpose();
  // Jittered neighbours may touch exactly; round-off may put them 1 ulp inside.
  EXPECT_GE(minDistance(x), 2.0 * r * (1.0 - 1e-12));
}

double solidFraction(std::size_t count, const BlockRegion& region, double r) {
  return count * 4.0 / 3.0 * M_PI * r * r * r / region.volume();
}

TEST(DemBlocks, SplitMix64MatchesItsReferenceOutput) {
  // First output for seed 0 of the reference implementation (Vigna, splitmix64.c).
  soil::SplitMix64 rng(0);
  EXPECT_EQ(rng.next(), 0xE220A8397B1DCDAFull);
  soil::SplitMix64 u(7);
  for (int k = 0; k < 1000; ++k) {
    const double x = u.uniform();
    EXPECT_GE(x, 0.0);
    EXPECT_LT(x, 1.0);
  }
}

TEST(DemBlocks, SimpleCubicCountIsExactAndJitterKeepsSpheresApart) {
  const double jitter = 0.2, s = 2.0 * kR * (1.0 + jitter);
  const BlockRegion box = BlockRegion::box(Vector3d(-0.25, 0.1, 0.0), Vector3d(0.25, 0.47, 0.61));
  const auto x = soil::latticeBlock(box, kR, Lattice::SimpleCubic, jitter, 11);
  // Sites at lower + s/2 + i s with their s/2 sphere inside: floor(L / s) per axis.
  const int expected = static_cast<int>(std::floor(0.5 / s) * std::floor(0.37 / s) * std::floor(0.61 / s));
  EXPECT_EQ(static_cast<int>(x.size()), expected);
  expectValid(x, box, kR);
  std::printf("simple cubic, jitter %.1f: %zu spheres (4 x 3 x 5), solid fraction %.4f\n", jitter, x.size(),
              solidFraction(x.size(), box, kR));
}

TEST(DemBlocks, HexagonalClosePackingHasTwelveNeighboursAndTheExactCount) {
  const BlockRegion box = BlockRegion::box(Vector3d(0.0, 0.0, 0.0), Vector3d(0.83, 0.71, 0.57));
  const auto x = soil::latticeBlock(box, kR, Lattice::HexagonalClosePacked, 0.0, 1);
  expectValid(x, box, kR);
  // Closed-form count: layer parity kp and row parity jp set the offsets (ABAB stacking).
  const double s = 2.0 * kR, rowPitch = s * std::sqrt(3.0) / 2.0, layerPitch = s * std::sqrt(2.0 / 3.0);
  const int layers = static_cast<int>(std::floor((0.57 - s) / layerPitch)) + 1;
  int expected = 0;
  for (int k = 0; k < layers; ++k) {
    const double yShift = (k % 2) * s * std::sqrt(3.0) / 6.0;
    const int rows = static_cast<int>(std::floor((0.71 - s - yShift) / rowPitch)) + 1;
    for (int j = 0; j < rows; ++j) {
      const double xShift = 0.5 * s * ((j % 2) + (k % 2));
      expected += static_cast<int>(std::floor((0.83 - s - xShift) / s)) + 1;
    }
  }
  EXPECT_EQ(static_cast<int>(x.size()), expected);
  // Every sphere touches its neighbours exactly (spacing 2 r); one well inside the block has the
  // 12 of close packing, none has more.
  EXPECT_NEAR(minDistance(x), s, 1e-12);
  int interior = 0;
  for (const Vector3d& c : x) {
    int touching = 0;
    for (const Vector3d& d : x)
      if (&c != &d && (c - d).norm() < s * (1.0 + 1e-9)) ++touching;
    EXPECT_LE(touching, 12);
    if ((c.array() > 1.5 * s).all() && (c.array() < Eigen::Array3d(0.83, 0.71, 0.57) - 1.5 * s).all()) {
      ++interior;
      EXPECT_EQ(touching, 12) << c.transpose();
    }
  }
  EXPECT_GT(interior, 10);
  std::printf(
      "HCP: %zu spheres (%d interior with 12 contacts), solid fraction %.4f "
      "(bulk limit pi/sqrt(18) = 0.7405)\n",
      x.size(), interior, solidFraction(x.size(), box, kR));
}

TEST(DemBlocks, CylinderLatticeStaysInsideTheCylinder) {
  const BlockRegion cyl = BlockRegion::cylinder(Vector3d(0.3, -0.2, 0.05), 0.32, 0.5);
  for (Lattice l : {Lattice::SimpleCubic, Lattice::HexagonalClosePacked}) {
    const auto x = soil::latticeBlock(cyl, kR, l, 0.1, 5);
    expectValid(x, cyl, kR);
    const double phi = solidFraction(x.size(), cyl, kR);
    std::printf("cylinder, %s, jitter 0.1: %zu spheres, solid fraction %.4f\n",
                l == Lattice::SimpleCubic ? "simple cubic" : "HCP", x.size(), phi);
    // Below the lattice's bulk fraction at spacing 2.2 r: pi/6 / 1.1^3, pi/sqrt(18) / 1.1^3.
    const double bulk = (l == Lattice::SimpleCubic ? M_PI / 6.0 : M_PI / std::sqrt(18.0)) / 1.331;
    EXPECT_LT(phi, bulk);
    EXPECT_GT(phi, 0.5 * bulk);
  }
}

TEST(DemBlocks, RandomLoosePackingIsBelowTheSequentialAdditionLimit) {
  const BlockRegion box = BlockRegion::box(Vector3d(0.0, 0.0, 0.0), Vector3d(0.8, 0.8, 0.5));
  const BlockRegion cyl = BlockRegion::cylinder(Vector3d(0.0, 0.0, 0.0), 0.45, 0.6);
  for (const BlockRegion& region : {box, cyl}) {
    const auto x = soil::randomLoosePacking(region, kR, 2024);
    expectValid(x, region, kR);
    const double phi = solidFraction(x.size(), region, kR);
    std::printf("random loose packing (%s): %zu spheres, solid fraction %.4f\n",
                region.shape == BlockRegion::Shape::Box ? "box" : "cylinder", x.size(), phi);
    // RSA saturates at 0.384 in bulk (Torquato et al. 2006); the walls' excluded shell of
    // thickness r lowers it. The lower bound is the stated range of a near-saturated packing.
    EXPECT_LT(phi, 0.384);
    EXPECT_GT(phi, 0.25);
  }
  const auto capped = soil::randomLoosePacking(box, kR, 2024, 100);
  EXPECT_EQ(capped.size(), 100u);
}

TEST(DemBlocks, SameSeedSamePositions) {
  const BlockRegion box = BlockRegion::box(Vector3d(0.0, 0.0, 0.0), Vector3d(0.6, 0.6, 0.4));
  const auto a = soil::randomLoosePacking(box, kR, 99);
  const auto b = soil::randomLoosePacking(box, kR, 99);
  const auto c = soil::randomLoosePacking(box, kR, 100);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i], b[i]);
  EXPECT_NE(a.front(), c.front());
  const auto la = soil::latticeBlock(box, kR, Lattice::HexagonalClosePacked, 0.3, 4);
  const auto lb = soil::latticeBlock(box, kR, Lattice::HexagonalClosePacked, 0.3, 4);
  const auto lc = soil::latticeBlock(box, kR, Lattice::HexagonalClosePacked, 0.3, 5);
  ASSERT_EQ(la.size(), lb.size());
  for (std::size_t i = 0; i < la.size(); ++i) EXPECT_EQ(la[i], lb[i]);
  EXPECT_NE(la.front(), lc.front());
}

TEST(DemBlocks, BadArgumentsAreRefused) {
  const BlockRegion box = BlockRegion::box(Vector3d::Zero(), Vector3d::Ones());
  EXPECT_THROW(soil::latticeBlock(box, 0.0, Lattice::SimpleCubic, 0.0, 1), std::invalid_argument);
  EXPECT_THROW(soil::latticeBlock(box, kR, Lattice::SimpleCubic, 1.0, 1), std::invalid_argument);
  EXPECT_THROW(soil::randomLoosePacking(box, -1.0, 1), std::invalid_argument);
}

}  // namespace
