// Grid-mode excavation: a box tool moved kinematically through a flat grid. Oracles: mass
// conservation, the channel left at the cutting-edge height, the berm holding exactly the bank soil
// that was cut (depth x width x distance), bedrock never cut, and the load against Rankine's and
// Coulomb's passive earth pressure for a vertical wall (the cases in which the earthmoving equation
// reduces to them) plus the berm's sliding friction.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "soil/Avalanche.h"
#include "soil/Excavation.h"

using soil::GridExcavator;
using soil::GridSpec;
using soil::HeightGrid;
using soil::MassLedger;
using soil::SoilSettings;
using soil::ToolShape;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kStep = 1.0 / 60.0;  // s

HeightGrid flatGrid(int nx, int ny, double z, double bed, double rho) {
  GridSpec s{nx, ny, 0.1, 0.0, 0.0};
  return HeightGrid(s, std::vector<double>(nx * ny, z), std::vector<double>(nx * ny, bed), rho);
}

// An upright box whose cutting edge is at (x + hx, y, edgeZ), moving at vx along +x.
ToolShape box(double x, double y, double edgeZ, double hx, double hy, double hz, double vx) {
  ToolShape t;
  t.halfExtents = {hx, hy, hz};
  t.pose = Eigen::Isometry3d::Identity();
  t.pose.translation() = Eigen::Vector3d(x, y, edgeZ + hz);
  t.linearVelocity = {vx, 0.0, 0.0};
  return t;
}

struct PushRun {
  soil::ExcavationStep last;
  double bermAt1m = 0.0;       // kg, berm after 1 m of travel
  double bermAt3m = 0.0;       // kg, berm after 3 m of travel
  double worstPower = -1e300;  // W, largest F . v seen (must stay <= 0)
  bool bermMonotone = true;
};

// Pushes a tool of half width hy with its edge at depth `depth` below a surface at 1.0 m, from
// x = 1.02 at 1 m/s, for `steps` steps; the start is off the cell boundaries so that no cell
// centre ties with the footprint's edge.
PushRun push(HeightGrid& g, MassLedger& ledger, const SoilSettings& s, double depth, double hy,
             int steps, soil::Avalanche* avalanche = nullptr) {
  GridExcavator ex(s);
  PushRun r;
  double prevBerm = 0.0;
  for (int k = 0; k <= steps; ++k) {
    const ToolShape t = box(1.02 + k * kStep, 1.5, 1.0 - depth, 0.1, hy, 0.4, 1.0);
    r.last = ex.step(t, g, ledger, kStep);
    if (avalanche) avalanche->relax(g, ledger);
    r.worstPower = std::max(r.worstPower, r.last.load.force.dot(t.linearVelocity));
    if (r.last.bermMass < prevBerm - 1e-9) r.bermMonotone = false;
    prevBerm = r.last.bermMass;
    if (k == 60) r.bermAt1m = r.last.bermMass;
    if (k == 180) r.bermAt3m = r.last.bermMass;
  }
  return r;
}

double rel(double a, double b) { return std::fabs(a - b) / std::fabs(b); }

}  // namespace

TEST(Excavation, KinematicCutConservesMassAndLeavesChannelAtEdgeHeight) {
  const SoilSettings s;
  HeightGrid g = flatGrid(80, 30, 1.0, 0.0, s.material.looseDensity);
  MassLedger ledger;
  ledger.initialMass = g.totalMass();
  const double depth = 0.2, width = 1.0;
  const PushRun r = push(g, ledger, s, depth, 0.5 * width, 240);  // 4 m

  const double drift = std::fabs(ledger.drift(g.totalMass()));
  EXPECT_LE(drift, 1e-12);
  // Cells the footprint passed over entirely (x from 1.3 to 4.7), across the blade (y in 1..2).
  double worstChannel = 0.0, worstOutside = 0.0, bankCut = 0.0;
  for (int j = 0; j < g.ny(); ++j) {
    for (int i = 0; i < g.nx(); ++i) {
      const Eigen::Vector2d c = g.cellCenter(i, j);
      if (g.height(i, j) < 1.0) bankCut += (1.0 - g.height(i, j)) * g.density(i, j) * g.cellArea();
      const bool under = c.y() > 1.0 && c.y() < 2.0;
      if (under && c.x() > 1.3 && c.x() < 4.7)
        worstChannel = std::max(worstChannel, std::fabs(g.height(i, j) - (1.0 - depth)));
      if (!under) worstOutside = std::max(worstOutside, std::fabs(g.height(i, j) - 1.0));
    }
  }
  EXPECT_LE(worstChannel, 1e-12);
  EXPECT_EQ(worstOutside, 0.0);
  // The berm holds all the bank soil that was cut, and grows by rho d w per metre travelled.
  const double perMetre = s.material.looseDensity * depth * width;
  EXPECT_TRUE(r.bermMonotone);
  EXPECT_LE(rel(r.last.bermMass, bankCut), 1e-9);
  const double growth = (r.bermAt3m - r.bermAt1m) / (2.0 * perMetre);
  EXPECT_NEAR(growth, 1.0, 0.02);
  EXPECT_NEAR(r.last.cutDepth, depth, 1e-9);
  EXPECT_LE(r.worstPower, 0.0);
  EXPECT_LT(r.last.load.force.x(), 0.0);
  std::printf(
      "[figures] drift %.3e, channel |z - z_edge| max %.3e m, berm growth / (rho d w) %.6f, "
      "berm %.2f kg vs bank cut %.2f kg, cut depth %.6f m, Fx %.1f N\n",
      drift, worstChannel, growth, r.last.bermMass, bankCut, r.last.cutDepth,
      r.last.load.force.x());
}

TEST(Excavation, MassExactWithDenseBankLooseBermAndEdgeOutflow) {
  // Bank soil denser than the loose berm (columns mix), and a run that pushes the berm off the
  // grid's +x edge: the ledger must account for every kilogram.
  SoilSettings s;
  HeightGrid g = flatGrid(40, 30, 1.0, 0.0, 2000.0);
  MassLedger ledger;
  ledger.initialMass = g.totalMass();
  push(g, ledger, s, 0.25, 0.5, 200);  // ends at x = 4.35, past the edge at 4.0
  EXPECT_GT(ledger.leftDomain, 0.0);
  const double drift = std::fabs(ledger.drift(g.totalMass()));
  EXPECT_LE(drift, 1e-12);
  std::printf("[figures] left the domain %.2f kg, drift %.3e\n", ledger.leftDomain, drift);
}

TEST(Excavation, AFastToolSkipsNoCell) {
  // 30 m/s moves the box 0.5 m a step, more than its 0.3 m footprint: the footprint covers the
  // distance swept during the step, so the channel has no uncut cell.
  const SoilSettings s;
  HeightGrid g = flatGrid(80, 30, 1.0, 0.0, s.material.looseDensity);
  MassLedger ledger;
  GridExcavator ex(s);
  for (int k = 0; k <= 8; ++k)
    ex.step(box(1.02 + k * 0.5, 1.5, 0.8, 0.1, 0.5, 0.4, 30.0), g, ledger, kStep);
  double worst = 0.0;
  for (int j = 11; j < 20; ++j)
    for (int i = 12; i < 50; ++i) worst = std::max(worst, std::fabs(g.height(i, j) - 0.8));
  EXPECT_LE(worst, 1e-12);
}

TEST(Excavation, NothingIsCutBelowBedrock) {
  const SoilSettings s;
  HeightGrid g = flatGrid(60, 30, 1.0, 0.9, s.material.looseDensity);  // 0.1 m of soil
  MassLedger ledger;
  ledger.initialMass = g.totalMass();
  const PushRun r = push(g, ledger, s, 0.3, 0.5, 120);  // edge 0.2 m below bedrock
  double lowest = 1e9;
  for (int j = 0; j < g.ny(); ++j)
    for (int i = 0; i < g.nx(); ++i) lowest = std::min(lowest, g.height(i, j) - g.bedrock(i, j));
  EXPECT_GE(lowest, 0.0);
  EXPECT_LE(std::fabs(ledger.drift(g.totalMass())), 1e-12);
  // The load sees only the soil that lies above bedrock.
  EXPECT_NEAR(r.last.cutDepth, 0.1, 1e-9);
}

TEST(Excavation, ResistanceGrowsWithDepthAndWidthAndNeverPushesForward) {
  const SoilSettings s;
  auto drag = [&](double depth, double width) {
    HeightGrid g = flatGrid(60, 30, 1.0, 0.0, s.material.looseDensity);
    MassLedger ledger;
    const PushRun r = push(g, ledger, s, depth, 0.5 * width, 60);
    EXPECT_LE(r.worstPower, 0.0);
    return -r.last.load.force.x();
  };
  const double d1 = drag(0.1, 1.0), d2 = drag(0.2, 1.0), d3 = drag(0.3, 1.0);
  const double w1 = drag(0.2, 0.6), w3 = drag(0.2, 1.4);
  EXPECT_GT(d1, 0.0);
  EXPECT_GT(d2, d1);
  EXPECT_GT(d3, d2);
  EXPECT_GT(d2, w1);
  EXPECT_GT(w3, d2);
  std::printf(
      "[figures] drag after 1 m, w = 1 m: d 0.1/0.2/0.3 m -> %.0f/%.0f/%.0f N; "
      "d = 0.2 m: w 0.6/1.0/1.4 m -> %.0f/%.0f/%.0f N\n",
      d1, d2, d3, w1, d2, w3);
}

TEST(Excavation, NoLoadAboveTheSurfaceAtRestOrMovingAway) {
  const SoilSettings s;
  HeightGrid g = flatGrid(60, 30, 1.0, 0.0, s.material.looseDensity);
  MassLedger ledger;
  GridExcavator ex(s);
  // Above the surface: nothing cut, no load.
  soil::ExcavationStep st = ex.step(box(2.02, 1.5, 1.05, 0.1, 0.5, 0.4, 1.0), g, ledger, kStep);
  EXPECT_EQ(st.cellsCut, 0);
  EXPECT_EQ(st.cutMass, 0.0);
  EXPECT_EQ(st.load.force.norm(), 0.0);
  EXPECT_EQ(st.load.torque.norm(), 0.0);
  // Cut 1 m forward, then stop: at rest in the soil the load is zero.
  for (int k = 0; k <= 60; ++k)
    ex.step(box(2.02 + k * kStep, 1.5, 0.8, 0.1, 0.5, 0.4, 1.0), g, ledger, kStep);
  const double x = 2.02 + 60 * kStep;
  st = ex.step(box(x, 1.5, 0.8, 0.1, 0.5, 0.4, 0.0), g, ledger, kStep);
  EXPECT_EQ(st.load.force.norm(), 0.0);
  EXPECT_GT(st.bermMass, 0.0);
  // Backing out of the cut, away from the berm: nothing in the way, no load.
  for (int k = 1; k <= 30; ++k) {
    st = ex.step(box(x - k * kStep, 1.5, 0.8, 0.1, 0.5, 0.4, -1.0), g, ledger, kStep);
    EXPECT_EQ(st.cutMass, 0.0);
    EXPECT_EQ(st.load.force.norm(), 0.0);
  }
}

TEST(Excavation, LoadScalesLinearlyBelowTheRegularisationSpeed) {
  const SoilSettings s;
  HeightGrid g = flatGrid(60, 30, 1.0, 0.0, s.material.looseDensity);
  MassLedger ledger;
  GridExcavator ex(s);
  for (int k = 0; k <= 60; ++k)
    ex.step(box(2.02 + k * kStep, 1.5, 0.8, 0.1, 0.5, 0.4, 1.0), g, ledger, kStep);
  const double x = 2.02 + 61 * kStep, eps = s.excavation.pushSpeedEps;
  HeightGrid g2 = g;
  GridExcavator ex2 = ex;
  const double slow =
      ex.step(box(x, 1.5, 0.8, 0.1, 0.5, 0.4, 0.5 * eps), g, ledger, kStep).load.force.x();
  const double fast =
      ex2.step(box(x, 1.5, 0.8, 0.1, 0.5, 0.4, 2.0 * eps), g2, ledger, kStep).load.force.x();
  EXPECT_LT(fast, 0.0);
  EXPECT_NEAR(slow / fast, 0.5, 1e-12);
}

TEST(Excavation, EarthmovingFactorsReduceToRankineForASmoothVerticalBlade) {
  const double phi = 28.0 * kPi / 180.0;
  const double kp = std::pow(std::tan(kPi / 4.0 + phi / 2.0), 2.0);
  for (double weight : {1.0, 0.0}) {
    const soil::EarthmovingFactors f = soil::earthmovingFactors(kPi / 2.0, phi, 0.0, weight, 1.0);
    EXPECT_NEAR(f.nGamma, kp / 2.0, 1e-9);
    EXPECT_NEAR(f.nC, 2.0 * std::sqrt(kp), 1e-9);
    EXPECT_NEAR(f.failureAngle, kPi / 4.0 - phi / 2.0, 1e-6);
  }
}

TEST(Excavation, SteadyLoadMatchesPassiveEarthPressurePlusBermFriction) {
  // A vertical blade in cohesionless soil: the earthmoving equation with a planar failure surface
  // is Coulomb's passive earth pressure, P = 1/2 gamma d^2 K_p w, inclined at delta to the face
  // normal, with (vertical wall, level surface)
  //   K_p = cos^2 phi / (cos delta (1 - sqrt(sin(phi + delta) sin phi / cos delta))^2),
  // which for delta = 0 is Rankine's tan^2(45 + phi/2). The berm adds tan(phi) M g.
  for (double deltaDeg : {0.0, 19.0}) {
    SoilSettings s;
    s.bekker.cohesion = 0.0;
    s.excavation.toolFrictionAngleDeg = deltaDeg;
    HeightGrid g = flatGrid(60, 30, 1.0, 0.0, s.material.looseDensity);
    MassLedger ledger;
    const double depth = 0.2, width = 1.0;
    const PushRun r = push(g, ledger, s, depth, 0.5 * width, 60);
    const double phi = s.bekker.frictionAngleDeg * kPi / 180.0, delta = deltaDeg * kPi / 180.0;
    const double root = std::sqrt(std::sin(phi + delta) * std::sin(phi) / std::cos(delta));
    const double kp =
        std::cos(phi) * std::cos(phi) / (std::cos(delta) * (1.0 - root) * (1.0 - root));
    const double p = 0.5 * s.material.looseDensity * soil::kGravity * depth * depth * kp * width;
    const double berm = std::tan(phi) * r.last.bermMass * soil::kGravity;
    EXPECT_LE(rel(-r.last.load.force.x(), p * std::cos(delta) + berm), 1e-6);
    EXPECT_LE(std::fabs(r.last.load.force.z() - p * std::sin(delta)), 1e-6 * p);
    EXPECT_NEAR(r.last.load.force.y(), 0.0, 1e-9 * p);
    std::printf("[figures] delta %.0f deg: Fx %.2f N (cut %.2f + berm %.2f), Fz %.2f N vs %.2f\n",
                deltaDeg, r.last.load.force.x(), -p * std::cos(delta), -berm, r.last.load.force.z(),
                p * std::sin(delta));
  }
}

TEST(Excavation, CornerCutFeelsAYawTorque) {
  // Only the +y half of the blade is in the soil (a trench along y < 1.5 was dug already): the
  // drag acts on that half, so the torque about z turns the tool towards the soil side.
  const SoilSettings s;
  GridSpec spec{60, 30, 0.1, 0.0, 0.0};
  std::vector<double> z(60 * 30, 1.0), bed(60 * 30, 0.0);
  for (int j = 0; j < 15; ++j)
    for (int i = 0; i < 60; ++i) z[j * 60 + i] = 0.5;
  HeightGrid g(spec, z, bed, s.material.looseDensity);
  MassLedger ledger;
  const PushRun r = push(g, ledger, s, 0.2, 0.5, 30);
  EXPECT_LT(r.last.load.force.x(), 0.0);
  EXPECT_GT(r.last.load.torque.z(), 0.0);  // force -x applied at y > centre: +z torque
  EXPECT_LE(r.worstPower, 0.0);
}

TEST(Excavation, YawedTiltedToolConservesMassAndRespectsBedrock) {
  const SoilSettings s;
  HeightGrid g = flatGrid(80, 80, 1.0, 0.75, 1700.0);
  MassLedger ledger;
  ledger.initialMass = g.totalMass();
  GridExcavator ex(s);
  soil::Avalanche av(s);
  const Eigen::Vector3d dir(std::cos(0.6), std::sin(0.6), 0.0);
  double worstPower = -1e300;
  for (int k = 0; k <= 180; ++k) {
    ToolShape t;
    t.halfExtents = {0.15, 0.8, 0.5};
    t.pose = Eigen::Translation3d(Eigen::Vector3d(2.0, 2.0, 1.35) + dir * (k * kStep * 1.2)) *
             Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitZ()) *
             Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()) *
             Eigen::AngleAxisd(-0.25, Eigen::Vector3d::UnitY());
    t.linearVelocity = 1.2 * dir;
    t.angularVelocity = {0.0, 0.0, 0.2};
    const soil::ExcavationStep st = ex.step(t, g, ledger, kStep);
    av.relax(g, ledger);
    // Power of the load on the moving, turning tool: F . v + T . w.
    worstPower = std::max(
        worstPower, st.load.force.dot(t.linearVelocity) + st.load.torque.dot(t.angularVelocity));
  }
  double lowest = 1e9;
  for (int j = 0; j < g.ny(); ++j)
    for (int i = 0; i < g.nx(); ++i) lowest = std::min(lowest, g.height(i, j) - g.bedrock(i, j));
  EXPECT_GE(lowest, 0.0);
  const double drift = std::fabs(ledger.drift(g.totalMass()));
  EXPECT_LE(drift, 1e-12);
  EXPECT_LE(worstPower, 0.0);
  std::printf("[figures] yawed, rolled, pitched tool with avalanche: drift %.3e\n", drift);
}

TEST(Excavation, WithAvalancheTheBermRidesAheadAndTheChannelCentreStays) {
  const SoilSettings s;
  HeightGrid g = flatGrid(80, 30, 1.0, 0.0, s.material.looseDensity);
  MassLedger ledger;
  ledger.initialMass = g.totalMass();
  soil::Avalanche av(s);
  const double depth = 0.2, width = 1.0;
  const PushRun r = push(g, ledger, s, depth, 0.5 * width, 240, &av);  // ends at x = 5.02
  const double drift = std::fabs(ledger.drift(g.totalMass()));
  EXPECT_LE(drift, 1e-12);
  // Loose soil (above the initial surface) lies ahead of the blade.
  double looseAhead = 0.0, looseBehind = 0.0, worstCentre = 0.0;
  for (int j = 0; j < g.ny(); ++j) {
    for (int i = 0; i < g.nx(); ++i) {
      const Eigen::Vector2d c = g.cellCenter(i, j);
      const double loose = std::max(0.0, g.height(i, j) - 1.0) * g.density(i, j) * g.cellArea();
      (c.x() > 5.02 ? looseAhead : looseBehind) += loose;
      if (c.y() > 1.3 && c.y() < 1.7 && c.x() > 1.5 && c.x() < 4.5)
        worstCentre = std::max(worstCentre, std::fabs(g.height(i, j) - (1.0 - depth)));
    }
  }
  // Most of the bank soil cut rides ahead; what stays behind is the windrows spilled past the
  // blade's ends.
  const double cutBank = s.material.looseDensity * depth * width * (5.02 - 1.02);
  EXPECT_GT(looseAhead, 0.5 * cutBank);
  EXPECT_GT(looseAhead, looseBehind);
  EXPECT_GT(r.bermAt3m, r.bermAt1m);
  EXPECT_LE(worstCentre, 1e-9);
  std::printf(
      "[figures] with avalanche: drift %.3e, loose ahead %.1f kg / behind %.1f kg, "
      "of %.1f kg cut; berm in push zone %.1f kg = %.2f of it, channel centre |dz| %.2e m\n",
      drift, looseAhead, looseBehind, cutBank, r.last.bermMass, r.last.bermMass / cutBank,
      worstCentre);
}
