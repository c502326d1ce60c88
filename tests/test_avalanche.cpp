// The avalanche: a tall column relaxes to the angle of repose and no steeper, a pile at the repose
// angle stays, a bedrock step stays, the result does not depend on where (which corner, which
// orientation) a pile stands, and the active region follows the moving cells and empties.
//
// Tolerance on the settled slope: the avalanche stops moving a link once its slope exceeds
// tan(repose) by less than kAvalancheSettleSlope (and moves no soil layer thinner than that times
// the link length), so a settled grid's steepest soil slope is at most tan(repose) +
// kAvalancheSettleSlope, plus rounding of the slope itself (1e-12 is far above it).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "soil/detail/Avalanche.h"
#include "tests/TestSupport.h"

using soil::Avalanche;
using soil::CellRect;
using soil::GridSpec;
using soil::HeightGrid;
using soil::MassLedger;
using soil::SoilSettings;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kMaxSteps = 100000;

double tanRepose(const SoilSettings& s) { return std::tan(s.material.reposeAngleDeg * kPi / 180.0); }

CellRect all(const HeightGrid& g) { return {0, 0, g.nx() - 1, g.ny() - 1}; }

// Relaxes until nothing moves; returns the number of steps that moved something.
int settle(Avalanche& av, HeightGrid& g, MassLedger& ledger, int* peakActive = nullptr) {
  int steps = 0;
  while (steps < kMaxSteps) {
    if (peakActive) *peakActive = std::max(*peakActive, av.activeCells());
    if (av.relax(g, ledger) == 0) break;
    ++steps;
  }
  return steps;
}

// Steepest 8-neighbour slope from a cell that has soil above its neighbour's surface (a bedrock
// face is allowed to be steeper: only soil moves).
double steepestSoilSlope(const HeightGrid& g) {
  double worst = 0.0;
  for (int j = 0; j < g.ny(); ++j) {
    for (int i = 0; i < g.nx(); ++i) {
      for (int dj = -1; dj <= 1; ++dj) {
        for (int di = -1; di <= 1; ++di) {
          if ((di == 0 && dj == 0) || !g.inside(i + di, j + dj)) continue;
          const double len = g.dx() * std::sqrt(double(di * di + dj * dj));
          const double hn = g.height(i + di, j + dj);
          const double soilAbove = g.height(i, j) - std::max(hn, g.bedrock(i, j));
          if (soilAbove <= soil::kAvalancheSettleSlope * len) continue;
          worst = std::max(worst, (g.height(i, j) - hn) / len);
        }
      }
    }
  }
  return worst;
}

HeightGrid flatGrid(int nx, int ny, double dx, double z, double rho) {
  return soilbox::test::flatGrid(nx, ny, z, 0.0, rho, dx);
}

}  // namespace

TEST(Avalanche, IsolatedPairRelaxesTheConfiguredShareOfTheExcess) {
  const SoilSettings s;
  GridSpec spec{2, 1, 0.1, 0.0, 0.0};
  HeightGrid g(spec, {1.0, 0.5}, {0.0, 0.0}, s.material.looseDensity);
  MassLedger ledger;
  Avalanche av(s);
  av.activate(g, all(g));
  const double excess0 = g.height(0, 0) - g.height(1, 0) - tanRepose(s) * 0.1;
  EXPECT_EQ(av.relax(g, ledger), 2);
  const double excess1 = g.height(0, 0) - g.height(1, 0) - tanRepose(s) * 0.1;
  EXPECT_NEAR(excess1, (1.0 - s.avalancheFraction) * excess0, 1e-12);
}

TEST(Avalanche, TallColumnRelaxesToTheReposeAngle) {
  const SoilSettings s;
  HeightGrid g = flatGrid(61, 61, 0.05, 0.1, s.material.looseDensity);
  g.addMass(30, 30, 5.0 * s.material.looseDensity * g.cellArea(), s.material.looseDensity);
  const double m0 = g.totalMass();
  MassLedger ledger;
  Avalanche av(s);
  int peak = 0;
  const int steps = settle(av, g, ledger, &peak);
  EXPECT_LT(steps, kMaxSteps);
  const double slope = steepestSoilSlope(g);
  EXPECT_LE(slope, tanRepose(s) + soil::kAvalancheSettleSlope + 1e-12);
  const double drift = std::fabs(g.totalMass() - m0) / m0;
  EXPECT_LE(drift, 1e-13);
  EXPECT_EQ(av.activeCells(), 0);
  EXPECT_EQ(av.relax(g, ledger), 0);  // settled stays settled
  // The column became a cone at the repose angle: V = pi r^2 H / 3 with H = r tan(repose) gives
  // H = (3 V tan^2 / pi)^(1/3). On the grid the cone's radius is known to half a cell, so its
  // height to tan(repose) dx / 2.
  const double volume = 5.0 * g.cellArea();
  const double cone = std::cbrt(3.0 * volume * tanRepose(s) * tanRepose(s) / kPi);
  const double height = g.height(30, 30) - 0.1;
  EXPECT_NEAR(height, cone, 0.5 * tanRepose(s) * g.dx());
  std::printf(
      "[figures] column: %d steps, peak active %d cells, steepest slope %.6f vs tan %.6f, "
      "cone height %.4f m vs %.4f m analytic, drift %.2e\n",
      steps, peak, slope, tanRepose(s), height, cone, drift);
}

TEST(Avalanche, PileAtTheReposeAngleDoesNotMove) {
  const SoilSettings s;
  const int n = 41;
  const double dx = 0.1, t = tanRepose(s);
  GridSpec spec{n, n, dx, 0.0, 0.0};
  std::vector<double> z(n * n), bed(n * n, 0.0);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const double r = dx * std::hypot(i - 20.0, j - 20.0);
      z[j * n + i] = std::max(0.2, 1.4 - t * r);  // a cone exactly at the repose slope
    }
  }
  HeightGrid g(spec, z, bed, s.material.looseDensity);
  const std::uint64_t before = g.hash();
  MassLedger ledger;
  Avalanche av(s);
  av.activate(g, all(g));
  EXPECT_EQ(av.activeCells(), n * n);
  EXPECT_EQ(av.relax(g, ledger), 0);
  EXPECT_EQ(g.hash(), before);
  EXPECT_EQ(av.activeCells(), 0);
  // The same cone 20% steeper is not at rest (the test above can fail).
  for (double& v : z) v = 0.2 + 1.2 * (v - 0.2);
  HeightGrid steep(spec, z, bed, s.material.looseDensity);
  av.activate(steep, all(steep));
  EXPECT_GT(av.relax(steep, ledger), 0);
}

TEST(Avalanche, BedrockStepSteeperThanTheAngleStays) {
  const SoilSettings s;
  const int nx = 40, ny = 6;
  GridSpec spec{nx, ny, 0.1, 0.0, 0.0};
  std::vector<double> z(nx * ny), bed(nx * ny);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      bed[j * nx + i] = i < 20 ? 0.0 : 1.0;   // a 1 m bedrock cliff between i = 19 and 20
      z[j * nx + i] = bed[j * nx + i] + 0.3;  // 0.3 m of soil on both levels
    }
  }
  HeightGrid g(spec, z, bed, s.material.looseDensity);
  const double m0 = g.totalMass();
  MassLedger ledger;
  Avalanche av(s);
  av.activate(g, all(g));
  const int steps = settle(av, g, ledger);
  EXPECT_LT(steps, kMaxSteps);
  double lowest = 1e9, step = 1e9, rim = 0.0;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) lowest = std::min(lowest, g.height(i, j) - g.bedrock(i, j));
    step = std::min(step, g.height(20, j) - g.height(19, j));
    rim = std::max(rim, g.height(20, j) - 1.0);
  }
  EXPECT_GE(lowest, 0.0);
  // The soil on the rim ran off (what is left is under the settle layer), the cliff still stands
  // far steeper than the repose slope, and all soil slopes are at most the repose slope.
  EXPECT_LE(rim, soil::kAvalancheSettleSlope * 0.1);
  EXPECT_GT(step, 2.0 * tanRepose(s) * 0.1);
  EXPECT_LE(steepestSoilSlope(g), tanRepose(s) + soil::kAvalancheSettleSlope + 1e-12);
  const double drift = std::fabs(g.totalMass() - m0) / m0;
  EXPECT_LE(drift, 1e-13);
  std::printf(
      "[figures] bedrock step: %d steps, surface step left %.3f m (tan*dx = %.3f m), "
      "soil left on the rim %.2e m, drift %.2e\n",
      steps, step, tanRepose(s) * 0.1, rim, drift);
  // A bare cliff (no soil on top) does not move at all.
  for (int k = 0; k < nx * ny; ++k) z[k] = k % nx < 20 ? 0.3 : 1.0;
  HeightGrid bare(spec, z, bed, s.material.looseDensity);
  av.activate(bare, all(bare));
  EXPECT_EQ(av.relax(bare, ledger), 0);
}

TEST(Avalanche, ResultDoesNotDependOnCornerOrOrientation) {
  // An irregular pile against the walls of the (0, 0) corner, and its images in the other three
  // corners and transposed; after settling, mirrored heights must agree.
  const SoilSettings s;
  const int n = 24;
  GridSpec spec{n, n, 0.1, 0.0, 0.0};
  auto pile = [&](int i, int j) {
    if (i > 7 || j > 5) return 0.2;
    return 0.7 + 0.13 * i + 0.07 * j + 0.3 * ((i * 7 + j * 3) % 5) / 5.0;
  };
  // map(i, j) -> the cell of the original pile that lands at (i, j) in each image.
  const std::vector<std::pair<int, int> (*)(int, int, int)> images = {
      [](int i, int j, int) { return std::make_pair(i, j); },
      [](int i, int j, int m) { return std::make_pair(m - 1 - i, j); },
      [](int i, int j, int m) { return std::make_pair(i, m - 1 - j); },
      [](int i, int j, int m) { return std::make_pair(m - 1 - i, m - 1 - j); },
      [](int i, int j, int) { return std::make_pair(j, i); },
  };
  std::vector<HeightGrid> grids;
  std::vector<int> steps;
  for (auto image : images) {
    std::vector<double> z(n * n), bed(n * n, 0.0);
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const auto [pi, pj] = image(i, j, n);
        z[j * n + i] = pile(pi, pj);
      }
    grids.emplace_back(spec, z, bed, s.material.looseDensity);
    MassLedger ledger;
    Avalanche av(s);
    av.activate(grids.back(), all(grids.back()));
    steps.push_back(settle(av, grids.back(), ledger));
  }
  double worst = 0.0;
  for (std::size_t k = 1; k < grids.size(); ++k) {
    EXPECT_EQ(steps[k], steps[0]);
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const auto [pi, pj] = images[k](i, j, n);
        worst = std::max(worst, std::fabs(grids[k].height(i, j) - grids[0].height(pi, pj)));
      }
  }
  EXPECT_LE(worst, 1e-12);
  std::printf(
      "[figures] corner pile: %d steps in every image, largest mirrored height "
      "difference %.3e m\n",
      steps[0], worst);
}

TEST(Avalanche, ActiveRegionFollowsTheMotionAndEmpties) {
  const SoilSettings s;
  HeightGrid g = flatGrid(200, 200, 0.1, 0.5, s.material.looseDensity);
  MassLedger ledger;
  Avalanche av(s);
  // A still grid: nothing to examine.
  EXPECT_EQ(av.relax(g, ledger), 0);
  EXPECT_EQ(av.activeCells(), 0);
  // One disturbed cell: the region stays local and empties once the pile has settled.
  g.addMass(100, 100, 2.0 * s.material.looseDensity * g.cellArea(), s.material.looseDensity);
  int peak = 0;
  const int steps = settle(av, g, ledger, &peak);
  EXPECT_LT(steps, kMaxSteps);
  EXPECT_EQ(av.activeCells(), 0);
  // 0.02 m^3 at 33 deg makes a cone of radius (3 V / (pi tan))^(1/3) = 0.31 m, about 30 cells;
  // with the ring of neighbours around it the region stays far under 400 of the 40000 cells.
  EXPECT_LT(peak, 400);
  EXPECT_EQ(av.relax(g, ledger), 0);
  std::printf("[figures] one disturbed cell on a 200 x 200 grid: %d steps, peak active %d cells\n", steps,
              peak);
}
