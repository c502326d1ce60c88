// Grid-mode excavation: a box tool moved kinematically through a flat grid. Oracles: mass
// conservation, the channel left at the cutting-edge height, the berm holding exactly the bank soil
// that was cut (depth x width x distance), bedrock never cut, and the load against Rankine's and
// Coulomb's passive earth pressure for a vertical wall (the cases in which the earthmoving equation
// reduces to them) plus the berm's sliding friction.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "soil/detail/Avalanche.h"
#include "soil/detail/Excavation.h"
#include "tests/TestSupport.h"

using soil::GridExcavator;
using soil::GridSpec;
using soil::HeightGrid;
using soil::MassLedger;
using soil::PassiveFailure;
using soil::SoilSettings;
using soil::ToolShape;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kStep = 1.0 / 60.0;  // s

using soilbox::test::flatGrid;

// An upright box whose cutting edge is at (x + hx, y, edgeZ), moving at vx along +x.
ToolShape box(double x, double y, double edgeZ, double hx, double hy, double hz, double vx) {
  ToolShape t;
  t.halfExtents = {hx, hy, hz};
  t.pose = Eigen::Isometry3d::Identity();
  t.pose.translation() = Eigen::Vector3d(x, y, edgeZ + hz);
  t.linearVelocity = {vx, 0.0, 0.0};
  return t;
}

// kg, soil above the level z0 of an initially flat grid (the loose soil the tool moved there).
double looseAbove(const HeightGrid& g, double z0) {
  double kg = 0.0;
  for (int j = 0; j < g.ny(); ++j)
    for (int i = 0; i < g.nx(); ++i)
      kg += std::max(0.0, g.height(i, j) - z0) * g.density(i, j) * g.cellArea();
  return kg;
}

struct PushRun {
  soil::ExcavationStep last;
  double bermAt1m = 0.0;       // kg, berm after 1 m of travel
  double bermAt3m = 0.0;       // kg, berm after 3 m of travel
  double looseAt1m = 0.0;      // kg, soil above the initial surface after 1 m of travel
  double looseAt3m = 0.0;      // kg, the same after 3 m
  double worstPower = -1e300;  // W, largest F . v seen (must stay <= 0)
};

// Pushes a tool of half width hy with its edge at depth `depth` below a surface at 1.0 m, from
// x = 1.02 at 1 m/s, for `steps` steps; the start is off the cell boundaries so that no cell
// centre ties with the footprint's edge.
PushRun push(HeightGrid& g, MassLedger& ledger, const SoilSettings& s, double depth, double hy, int steps,
             soil::Avalanche* avalanche = nullptr) {
  GridExcavator ex(s);
  PushRun r;
  for (int k = 0; k <= steps; ++k) {
    const ToolShape t = box(1.02 + k * kStep, 1.5, 1.0 - depth, 0.1, hy, 0.4, 1.0);
    r.last = ex.step(t, g, ledger, kStep);
    if (avalanche) avalanche->relax(g, ledger);
    r.worstPower = std::max(r.worstPower, r.last.load.force.dot(t.linearVelocity));
    if (k == 60) {
      r.bermAt1m = r.last.bermMass;
      r.looseAt1m = looseAbove(g, 1.0);
    }
    if (k == 180) {
      r.bermAt3m = r.last.bermMass;
      r.looseAt3m = looseAbove(g, 1.0);
    }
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
  double worstChannel = 0.0, lowestOutside = 1e300, bankCut = 0.0;
  for (int j = 0; j < g.ny(); ++j) {
    for (int i = 0; i < g.nx(); ++i) {
      const Eigen::Vector2d c = g.cellCenter(i, j);
      if (g.height(i, j) < 1.0) bankCut += (1.0 - g.height(i, j)) * g.density(i, j) * g.cellArea();
      const bool under = c.y() > 1.0 && c.y() < 2.0;
      if (under && c.x() > 1.3 && c.x() < 4.7)
        worstChannel = std::max(worstChannel, std::fabs(g.height(i, j) - (1.0 - depth)));
      if (!under) lowestOutside = std::min(lowestOutside, g.height(i, j));
    }
  }
  EXPECT_LE(worstChannel, 1e-12);
  // Beside the path soil only arrives (the berm spills round the blade's ends), never leaves.
  EXPECT_GE(lowestOutside, 1.0);
  // The loose soil (ahead, and in the windrows beside the path) is all the bank soil that was cut,
  // and grows by rho d w per metre travelled; the push zone holds part of it.
  const double perMetre = s.material.looseDensity * depth * width;
  EXPECT_LE(rel(looseAbove(g, 1.0), bankCut), 1e-9);
  EXPECT_GT(r.last.bermMass, 0.0);
  EXPECT_LE(r.last.bermMass, bankCut * (1.0 + 1e-9));
  const double growth = (r.looseAt3m - r.looseAt1m) / (2.0 * perMetre);
  EXPECT_NEAR(growth, 1.0, 0.02);
  EXPECT_NEAR(r.last.cutDepth, depth, 1e-9);
  EXPECT_LE(r.worstPower, 0.0);
  EXPECT_LT(r.last.load.force.x(), 0.0);
  std::printf(
      "[figures] drift %.3e, channel |z - z_edge| max %.3e m, berm growth / (rho d w) %.6f, "
      "berm %.2f kg vs bank cut %.2f kg, cut depth %.6f m, Fx %.1f N\n",
      drift, worstChannel, growth, r.last.bermMass, bankCut, r.last.cutDepth, r.last.load.force.x());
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
  for (int k = 0; k <= 8; ++k) ex.step(box(1.02 + k * 0.5, 1.5, 0.8, 0.1, 0.5, 0.4, 30.0), g, ledger, kStep);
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
  const double slow = ex.step(box(x, 1.5, 0.8, 0.1, 0.5, 0.4, 0.5 * eps), g, ledger, kStep).load.force.x();
  const double fast = ex2.step(box(x, 1.5, 0.8, 0.1, 0.5, 0.4, 2.0 * eps), g2, ledger, kStep).load.force.x();
  EXPECT_LT(fast, 0.0);
  EXPECT_NEAR(slow / fast, 0.5, 1e-12);
}

namespace {
constexpr PassiveFailure kMechanisms[] = {PassiveFailure::Planar, PassiveFailure::Least};
const char* name(PassiveFailure m) { return m == PassiveFailure::Planar ? "planar" : "least"; }
}  // namespace

// Both settings: at delta = 0 the least load is the planar wedge's, Rankine's.
TEST(Excavation, EarthmovingFactorsReduceToRankineForASmoothVerticalBlade) {
  const double phi = 28.0 * kPi / 180.0;
  const double kp = std::pow(std::tan(kPi / 4.0 + phi / 2.0), 2.0);
  for (PassiveFailure m : kMechanisms) {
    for (double weight : {1.0, 0.0}) {
      SCOPED_TRACE(name(m));
      const soil::EarthmovingFactors f = soil::earthmovingFactors(kPi / 2.0, phi, 0.0, weight, 1.0, 0.0, m);
      EXPECT_NEAR(f.nGamma, kp / 2.0, 1e-9);
      EXPECT_NEAR(f.nC, 2.0 * std::sqrt(kp), 1e-9);
      EXPECT_NEAR(f.reach, 1.0 / std::tan(kPi / 4.0 - phi / 2.0), 1e-6);
      EXPECT_FALSE(f.logSpiral);
      const soil::EarthmovingFactors q = soil::earthmovingFactors(kPi / 2.0, phi, 0.0, 0.0, 0.0, 1.0, m);
      EXPECT_NEAR(q.nQ, kp, 1e-9);  // Rankine's surcharge term, K_p q d
    }
  }
}

// With wall friction (and PassiveFailure::Least) the least load comes from the log-spiral mechanism, checked against Caquot
// and Kerisel's (1948) log-spiral passive coefficients for a vertical wall and level ground, as
// tabulated (two figures) in Look, "Geotechnical Investigation and Design Tables" (2007), Table
// 19.13. At delta = phi the planar wedge's Coulomb K_p is far too high (64 at 39 deg); the spiral
// lies below it and above the delta = phi/2 value.
TEST(Excavation, LogSpiralFactorsMatchCaquotKeriselAndStayBelowCoulomb) {
  struct Row {
    double phiDeg, deltaOverPhi, kp;
  };
  const Row rows[] = {{20, 1.0 / 3, 2.3}, {20, 0.5, 2.6}, {30, 1.0 / 3, 4.0}, {30, 0.5, 4.5},
                      {35, 1.0 / 3, 5.4}, {35, 0.5, 6.0}, {40, 1.0 / 3, 7.5}, {40, 0.5, 9.0}};
  for (const Row& row : rows) {
    const double phi = row.phiDeg * kPi / 180.0, delta = row.deltaOverPhi * phi;
    const soil::EarthmovingFactors f =
        soil::earthmovingFactors(kPi / 2.0, phi, delta, 1.0, 0.0, 0.0, PassiveFailure::Least);
    EXPECT_TRUE(f.logSpiral);
    EXPECT_LE(rel(2.0 * f.nGamma, row.kp), 0.10) << row.phiDeg << " " << row.deltaOverPhi;
    std::printf("[figures] phi %.0f, delta/phi %.2f: K_p %.2f against Caquot-Kerisel %.1f (%+.1f%%)\n",
                row.phiDeg, row.deltaOverPhi, 2.0 * f.nGamma, row.kp,
                100.0 * (2.0 * f.nGamma / row.kp - 1.0));
  }
  for (double phiDeg : {30.0, 39.0, 40.0}) {
    const double phi = phiDeg * kPi / 180.0;
    const double root = std::sqrt(std::sin(2.0 * phi) * std::sin(phi) / std::cos(phi));
    const double coulomb = std::cos(phi) * std::cos(phi) / (std::cos(phi) * (1.0 - root) * (1.0 - root));
    const soil::EarthmovingFactors f =
        soil::earthmovingFactors(kPi / 2.0, phi, phi, 1.0, 0.0, 0.0, PassiveFailure::Least);
    const soil::EarthmovingFactors half =
        soil::earthmovingFactors(kPi / 2.0, phi, 0.5 * phi, 1.0, 0.0, 0.0, PassiveFailure::Least);
    EXPECT_TRUE(f.logSpiral);
    EXPECT_LT(2.0 * f.nGamma, coulomb);
    EXPECT_GT(f.nGamma, half.nGamma);
    std::printf("[figures] phi = delta = %.0f: K_p %.2f (Coulomb %.1f)\n", phiDeg, 2.0 * f.nGamma, coulomb);
  }
}

// A vertical blade in cohesionless soil. With the planar wedge (the default), or with a smooth face
// (delta = 0), the earthmoving equation is Coulomb's passive earth pressure, P = 1/2 gamma d^2 K_p w
// (N), inclined at delta to the face normal, with (vertical wall, level surface)
//   K_p = cos^2 phi / (cos delta (1 - sqrt(sin(phi + delta) sin phi / cos delta))^2),
// = Rankine's tan^2(45 + phi/2) at delta = 0: the oracle there; with the least of both mechanisms
// and friction the load is the log spiral's (checked against Caquot-Kerisel above).
namespace {
double coulombPassive(const SoilSettings& s, double depth, double width) {
  const double phi = s.bekker.frictionAngleDeg * kPi / 180.0;
  const double delta = s.excavation.toolFrictionAngleDeg * kPi / 180.0;
  const double root = std::sqrt(std::sin(phi + delta) * std::sin(phi) / std::cos(delta));
  const double kp = std::cos(phi) * std::cos(phi) / (std::cos(delta) * (1.0 - root) * (1.0 - root));
  return 0.5 * s.material.looseDensity * soil::kGravity * depth * depth * kp * width;
}

// The load the mechanism's factors give (with Least the log spiral's where delta > 0), for a vertical
// tool under a uniform surcharge q; with the planar wedge or at delta = 0 it must be Coulomb's, whose
// surcharge acts on the same wedge: K_p (gamma d^2 / 2 + q d) w.
double mechanismPassive(const SoilSettings& s, double depth, double width, double q) {
  const double phi = s.bekker.frictionAngleDeg * kPi / 180.0;
  const double delta = s.excavation.toolFrictionAngleDeg * kPi / 180.0;
  const double gamma = s.material.looseDensity * soil::kGravity;
  const soil::EarthmovingFactors f =
      soil::earthmovingFactors(kPi / 2.0, phi, delta, gamma * width * depth * depth, 0.0, q * width * depth,
                               s.excavation.passiveFailure);
  const double p = width * (gamma * depth * depth * f.nGamma + q * depth * f.nQ);
  if (delta == 0.0 || s.excavation.passiveFailure == PassiveFailure::Planar) {
    EXPECT_LE(rel(p, coulombPassive(s, depth, width) * (1.0 + 2.0 * q / (gamma * depth))), 1e-9);
  }
  return p;
}
}  // namespace

// The berm adds tan(phi) M g to the passive pressure, with either mechanism setting.
TEST(Excavation, SteadyLoadMatchesPassiveEarthPressurePlusBermFriction) {
  for (PassiveFailure m : kMechanisms)
    for (double deltaDeg : {0.0, 19.0}) {
      SCOPED_TRACE(name(m));
      SoilSettings s;
      s.bekker.cohesion = 0.0;
      s.excavation.toolFrictionAngleDeg = deltaDeg;
      s.excavation.passiveFailure = m;
      HeightGrid g = flatGrid(60, 30, 1.0, 0.0, s.material.looseDensity);
      MassLedger ledger;
      const double depth = 0.2, width = 1.0;
      const PushRun r = push(g, ledger, s, depth, 0.5 * width, 60);
      const double phi = s.bekker.frictionAngleDeg * kPi / 180.0, delta = deltaDeg * kPi / 180.0;
      const double p = mechanismPassive(s, depth, width, 0.0);
      const double berm = std::tan(phi) * r.last.bermMass * soil::kGravity;
      EXPECT_LE(rel(-r.last.load.force.x(), p * std::cos(delta) + berm), 1e-6);
      EXPECT_LE(std::fabs(r.last.load.force.z() - p * std::sin(delta)), 1e-6 * p);
      EXPECT_NEAR(r.last.load.force.y(), 0.0, 1e-9 * p);
      std::printf("[figures] %s, delta %.0f deg: Fx %.2f N (cut %.2f + berm %.2f), Fz %.2f N vs %.2f\n",
                  name(m), deltaDeg, r.last.load.force.x(), -p * std::cos(delta), -berm,
                  r.last.load.force.z(), p * std::sin(delta));
    }
}

// Hybrid mode's share of the load: the bank-cutting term alone (the particles carry the berm's),
// for the cut the tool is about to make. Same oracle as above, and no mass moves.
TEST(Excavation, CuttingLoadIsThePassiveEarthPressureAloneAndMovesNoMass) {
  for (PassiveFailure m : kMechanisms)
    for (double deltaDeg : {0.0, 19.0}) {
      SCOPED_TRACE(name(m));
      SoilSettings s;
      s.bekker.cohesion = 0.0;
      s.excavation.toolFrictionAngleDeg = deltaDeg;
      s.excavation.passiveFailure = m;
      HeightGrid g = flatGrid(60, 30, 1.0, 0.0, s.material.looseDensity);
      const std::uint64_t before = g.hash();
      GridExcavator ex(s);
      const double depth = 0.2, width = 1.0;
      const ToolShape tool = box(2.0, 1.5, 1.0 - depth, 0.1, 0.5 * width, 0.4, 1.0);
      const soil::DeformationZone zone =
          soil::findDeformationZone(tool, g, s.excavation.marginCells * g.dx(), kStep);
      ASSERT_FALSE(zone.cells.empty());
      const soil::ToolLoad load = ex.cuttingLoad(tool, g, zone, soil::DemState{});
      const double delta = deltaDeg * kPi / 180.0;
      const double p = mechanismPassive(s, depth, width, 0.0);
      EXPECT_LE(rel(-load.force.x(), p * std::cos(delta)), 1e-9);
      EXPECT_LE(std::fabs(load.force.z() - p * std::sin(delta)), 1e-9 * p);
      EXPECT_EQ(g.hash(), before);
    }
}

namespace {
// Spheres of radius r and mass m in rows 2r apart along x from x0 and one per 0.1 m strip across
// y in [1.0, 2.0], resting on the surface at z = 1.0: a weight per area of m g / (2r 0.1) over
// x > x0 - r.
soil::DemState sphereLayer(double x0, double xEnd, double r, double m) {
  soil::DemState ps;
  for (double x = x0; x < xEnd; x += 2.0 * r) {
    for (int k = 0; k < 10; ++k) {
      ps.position.emplace_back(x, 1.05 + 0.1 * k, 1.0 + r);
      ps.radius.push_back(r);
      ps.mass.push_back(m);
    }
  }
  return ps;
}
}  // namespace

// Hybrid mode's surcharge: the weight of what rests on the failure surface (Reece's q d N_q). For a
// vertical wall in cohesionless soil under a uniform surcharge q, the load is
// P = w (gamma d^2 N_gamma + q d N_q), inclined at delta to the face normal; with the planar wedge
// (or at delta = 0) it is Coulomb's K_p (gamma d^2 / 2 + q d) w (the surcharge's and the weight's
// wedge are the same, both proportional to cot b). Spheres beside the blade or behind its face add
// nothing; no mass moves.
TEST(Excavation, CuttingLoadAddsTheSurchargeOfWhatRestsOnTheWedge) {
  for (PassiveFailure mech : kMechanisms)
    for (double deltaDeg : {0.0, 19.0}) {
      for (double depth : {0.15, 0.3}) {
        SCOPED_TRACE(name(mech));
        SoilSettings s;
        s.bekker.cohesion = 0.0;
        s.excavation.toolFrictionAngleDeg = deltaDeg;
        s.excavation.passiveFailure = mech;
        HeightGrid g = flatGrid(60, 30, 1.0, 0.0, s.material.looseDensity);
        const std::uint64_t before = g.hash();
        GridExcavator ex(s);
        const double width = 1.0, r = 0.05, m = 1.8;
        const ToolShape tool = box(2.0, 1.5, 1.0 - depth, 0.1, 0.5 * width, 0.4, 1.0);
        const soil::DeformationZone zone =
            soil::findDeformationZone(tool, g, s.excavation.marginCells * g.dx(), kStep);
        soil::DemState ps = sphereLayer(2.1 + r, 5.0, r, m);  // from the face on
        for (double y : {0.5, 2.5}) {                         // beside the blade, and behind its face
          ps.position.emplace_back(2.5, y, 1.0 + r);
          ps.position.emplace_back(1.5, 1.5, 1.2);
          ps.radius.insert(ps.radius.end(), 2, r);
          ps.mass.insert(ps.mass.end(), 2, 100.0 * m);
        }
        const soil::ToolLoad load = ex.cuttingLoad(tool, g, zone, ps);
        const double q = m * soil::kGravity / (2.0 * r * 0.1);
        const double p0 = mechanismPassive(s, depth, width, 0.0);
        const double p = mechanismPassive(s, depth, width, q);
        const double delta = deltaDeg * kPi / 180.0;
        EXPECT_LE(rel(-load.force.x(), p * std::cos(delta)), 1e-9);
        EXPECT_LE(std::fabs(load.force.z() - p * std::sin(delta)), 1e-9 * p);
        EXPECT_NEAR(load.force.y(), 0.0, 1e-9 * p);
        EXPECT_EQ(g.hash(), before);
        std::printf("[figures] %s, delta %.0f deg, d %.2f m, q %.0f Pa: Fx %.1f N = %.2f x the bare cut\n",
                    name(mech), deltaDeg, depth, q, load.force.x(), p / p0);
      }
    }
}

// The grid's loose soil above the bank on the wedge surcharges it as spheres of the same weight do.
TEST(Excavation, LooseGridSoilOnTheWedgeSurchargesItAsSpheresOfTheSameWeight) {
  SoilSettings s;
  HeightGrid g = flatGrid(60, 30, 1.0, 0.0, s.material.looseDensity);
  const ToolShape tool = box(2.0, 1.5, 0.75, 0.1, 0.5, 0.4, 1.0);
  GridExcavator spheres(s), loose(s);
  const soil::DeformationZone zone =
      soil::findDeformationZone(tool, g, s.excavation.marginCells * g.dx(), kStep);
  const double r = 0.05, m = 0.9;  // one sphere of m per 0.1 x 0.1 m: 90 kg/m^2
  const double withSpheres = spheres.cuttingLoad(tool, g, zone, sphereLayer(2.25, 5.0, r, m)).force.x();
  const double bare = loose.cuttingLoad(tool, g, zone, soil::DemState{}).force.x();
  // The same weight per area as grid soil, in the cells from x = 2.2 on (beyond the footprint).
  for (int j = 10; j < 20; ++j)
    for (int i = 22; i < 50; ++i) g.addMass(i, j, m, s.material.looseDensity);
  const double withLoose = loose.cuttingLoad(tool, g, zone, soil::DemState{}).force.x();
  EXPECT_LT(withSpheres, bare);  // more resistance against the push (-x)
  EXPECT_LE(rel(withLoose, withSpheres), 1e-9);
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
    worstPower =
        std::max(worstPower, st.load.force.dot(t.linearVelocity) + st.load.torque.dot(t.angularVelocity));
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
  // The bank soil cut rides ahead or lies in the windrows spilled round the blade's ends (a 1 m
  // blade loses about half of it there over 4 m, see BermStandsAtTheReposeAngle...); none spills
  // over the blade onto the channel's centre.
  const double cutBank = s.material.looseDensity * depth * width * (5.02 - 1.02);
  EXPECT_GT(looseAhead, 0.0);
  EXPECT_GT(r.bermAt3m, r.bermAt1m);
  EXPECT_LE(worstCentre, 1e-9);
  std::printf(
      "[figures] with avalanche: drift %.3e, loose ahead %.1f kg / behind %.1f kg, "
      "of %.1f kg cut; berm in push zone %.1f kg = %.2f of it, channel centre |dz| %.2e m\n",
      drift, looseAhead, looseBehind, cutBank, r.last.bermMass, r.last.bermMass / cutBank, worstCentre);
}

namespace {

struct BermShape {
  double crest = -1e300;      // m, highest surface ahead of the leading face across the blade
  double top = 0.0;           // m, the blade's top edge
  double steepest = 0.0;      // -, largest downhill slope along the push ahead of the face
  double steepestSide = 0.0;  // -, largest slope across the push ahead of the face
  double spilledOver = 0.0;   // kg, loose soil on the channel behind the blade
  double loose = 0.0;         // kg, bank soil cut (rho d w times the travel)
  double berm = 0.0;          // kg, ExcavationStep::bermMass at the end
  double drift = 0.0;         // -, relative mass drift
};

// Pushes the default blade (3.3 m x 1.3 m, soil/detail/Tool.h) along +x at 1 m/s with its edge `depth`
// below a flat surface at 1.0 m, with the avalanche, until `load` kg of bank soil were cut, and
// measures the berm ahead and the channel behind.
BermShape pushDefaultBlade(double depth, double load, double halfHeight) {
  const SoilSettings s;
  const ToolShape ref;
  const double hx = ref.halfExtents.x(), hy = ref.halfExtents.y();
  const double perMetre = s.material.looseDensity * depth * 2.0 * hy;
  const int steps = static_cast<int>(std::ceil(load / perMetre / kStep));
  const double x0 = 1.02, travel = steps * kStep;
  HeightGrid g =
      flatGrid(static_cast<int>(std::ceil((x0 + travel + 4.0) / 0.1)), 90, 1.0, 0.0, s.material.looseDensity);
  MassLedger ledger;
  ledger.initialMass = g.totalMass();
  GridExcavator ex(s);
  soil::Avalanche av(s);
  const double y = 4.5, edgeZ = 1.0 - depth;
  BermShape b;
  double x = x0;
  for (int k = 0; k <= steps; ++k) {
    x = x0 + k * kStep;
    b.berm = ex.step(box(x, y, edgeZ, hx, hy, halfHeight, 1.0), g, ledger, kStep).bermMass;
    av.relax(g, ledger);
  }
  b.top = edgeZ + 2.0 * halfHeight;
  // Past the footprint's margin (ExcavationSettings::marginCells), where the berm begins.
  const double face = x + hx + s.excavation.marginCells * g.dx();
  for (int j = 0; j < g.ny(); ++j) {
    for (int i = 0; i + 1 < g.nx(); ++i) {
      const Eigen::Vector2d c = g.cellCenter(i, j);
      const bool acrossBlade = std::fabs(c.y() - y) < hy;
      if (acrossBlade && c.x() > face) {
        b.crest = std::max(b.crest, g.height(i, j));
        b.steepest = std::max(b.steepest, (g.height(i, j) - g.height(i + 1, j)) / g.dx());
        if (j + 1 < g.ny())
          b.steepestSide = std::max(b.steepestSide, std::fabs(g.height(i, j) - g.height(i, j + 1)) / g.dx());
      }
      // The channel's middle just behind the blade, where soil falling over the top would land
      // and the windrows' slump (the avalanche's work) has not reached yet.
      if (std::fabs(c.y() - y) < hy - 0.5 && c.x() > x - 1.5 && c.x() < x - hx)
        b.spilledOver += std::max(0.0, g.height(i, j) - edgeZ) * g.density(i, j) * g.cellArea();
    }
  }
  b.loose = perMetre * travel;
  b.drift = std::fabs(ledger.drift(g.totalMass()));
  return b;
}

}  // namespace

TEST(Excavation, BermStandsAtTheReposeAngleAheadOfTheBladeAndBelowItsTop) {
  // 10 t of bank soil cut 0.15 m deep by the default blade (about 11 m of travel). The berm rolls
  // over itself: the soil ahead of the face lies on a slope no steeper than the repose angle, up
  // to the avalanche's settle tolerance (kAvalancheSettleSlope: the excavator's cone fill is
  // exact, the avalanche moves nothing within that tolerance); it spills round the blade's ends
  // into windrows, so its crest stays below the top without any soil falling over the blade.
  const SoilSettings s;
  const double tanRepose = std::tan(s.material.reposeAngleDeg * kPi / 180.0);
  const double depth = 0.15;
  const BermShape b = pushDefaultBlade(depth, 10000.0, ToolShape().halfExtents.z());
  EXPECT_LE(b.drift, 1e-12);
  EXPECT_LE(b.steepest, tanRepose + soil::kAvalancheSettleSlope);
  EXPECT_LE(b.steepestSide, tanRepose + soil::kAvalancheSettleSlope);
  EXPECT_LT(b.crest, b.top);
  EXPECT_GT(b.crest, 1.0);
  EXPECT_EQ(b.spilledOver, 0.0);
  std::printf(
      "[figures] default blade, %.0f kg cut at %.2f m: crest %.3f m above the surface (top %.3f), "
      "steepest slope along %.4f / across %.4f vs tan(repose) %.4f, berm in push zone %.0f kg, "
      "drift %.3e\n",
      b.loose, depth, b.crest - 1.0, b.top - 1.0, b.steepest, b.steepestSide, tanRepose, b.berm, b.drift);
}

TEST(Excavation, ABermTallerThanTheBladeSpillsOverItsTop) {
  // A blade only 0.3 m tall cutting 0.2 m deep: its top is 0.1 m above the surface, far under the
  // berm's natural height, so the berm is capped at the top and the rest falls behind the blade.
  const double halfHeight = 0.15;
  const BermShape b = pushDefaultBlade(0.2, 3000.0, halfHeight);
  EXPECT_LE(b.drift, 1e-12);
  EXPECT_LE(b.crest, b.top + 1e-9);
  EXPECT_GT(b.spilledOver, 0.0);
  std::printf("[figures] low blade: crest %.4f m vs top %.4f m, %.0f kg spilled over, drift %.3e\n", b.crest,
              b.top, b.spilledOver, b.drift);
}
