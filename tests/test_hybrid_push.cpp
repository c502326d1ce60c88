// Hybrid fidelity over the whole step on the stalling push (below): the ledger holds at every step, two
// runs are bit-identical, no particle ends inside the grid or below bedrock, and once the dozer has
// backed off and parked every particle has settled and merged back into the grid.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "src/Replay.h"
#include "src/SceneLoader.h"
#include "src/Simulation.h"

using namespace soilbox;

namespace {

SceneConfig hybridScene() {
  SceneConfig s = defaultScene();
  s.sim.fidelity = Fidelity::Hybrid;
  return s;
}

// The stalling push (the default push before the operator's controls): forward at full
// throttle with the blade held 8 cm below the tracks, so the blade dives along its cut and the
// dozer stalls against its berm at full slip, lifts at 9 s, brakes and backs off 12-15 s. Its
// heavy load and the berm it leaves are what these tests need.
Replay pushReplay() {
  return Replay::parse(
      "0.0 W down\n1.0 E down\n1.8 E up\n9.0 Q down\n9.6 Q up\n10.0 W up\n"
      "10.5 SPACE down\n11.5 SPACE up\n12.0 S down\n15.0 S up\n",
      "<stalling push>");
}

}  // namespace

TEST(HybridPush, LedgerHoldsAndEveryParticleMergesOnceParked) {
  Simulation sim(hybridScene(), pushReplay());
  // The push ends at 10 s (throttle released, the blade lifted) with the dozer stalled in its
  // trench against the berm (the bank's cutting resistance); it then brakes, backs out of its
  // trench and parks at 15 s. The oracle is the soil of the push: every particle alive when the
  // push ends has merged 18 s later; the later ones are counted and printed.
  const long parkedAt = std::lround(10.0 / sim.scene().sim.step);
  const long n = std::lround(28.0 / sim.scene().sim.step);
  double worst = 0.0, worstPenetration = 0.0;
  std::vector<std::uint32_t> atParking;
  for (long k = 0; k < n; ++k) {
    sim.step();
    worst = std::max(worst, std::fabs(sim.lastStep().massDrift));
    ASSERT_LE(std::fabs(sim.lastStep().massDrift), 1e-9) << "step " << k;
    const soil::DemState& p = sim.dem()->state();
    for (std::size_t i = 0; i < p.position.size(); ++i) {
      const Eigen::Vector3d& x = p.position[i];
      const double bottom = x.z() - p.radius[i];
      ASSERT_GE(bottom, sim.grid().bedrockHeightAt(x.x(), x.y()) - 0.5 * p.radius[i])
          << "particle below bedrock at step " << k;
      worstPenetration = std::max(worstPenetration, sim.grid().surfaceHeightAt(x.x(), x.y()) - bottom);
    }
    if (k + 1 == parkedAt) atParking = p.id;
  }
  const soil::HybridStats& t = sim.hybrid()->totals();
  const std::vector<std::uint32_t>& end = sim.dem()->state().id;
  int survivors = 0;
  for (std::uint32_t id : end) survivors += std::binary_search(atParking.begin(), atParking.end(), id);
  std::printf(
      "hybrid push: spawned %d, merged %d, lifted %d, removed %d, cap hits %d, peak alive %d, "
      "worst drift %.2e, deepest particle bottom below the surface %.4f m, left the site "
      "%.3f kg; alive at 10 s %zu, of them alive at 28 s %d; alive at 28 s %zu\n",
      t.spawned, t.merged, t.lifted, t.removed, t.capHits, sim.peakParticles(), worst, worstPenetration,
      sim.ledger().leftDomain, atParking.size(), survivors, end.size());
  EXPECT_GT(t.spawned, 100) << "the push should turn cut soil into particles";
  EXPECT_GT(atParking.size(), 100u) << "the berm should still be particles when the push ends";
  EXPECT_EQ(survivors, 0) << "particles of the push still alive 18 s after it ended";
  // The berm stays on the site: before the bank's cutting load the dozer dug to bedrock and pushed
  // 178 t over the far edge. What still leaves is the odd sphere thrown from the stalled blade
  // (measured: one, 1.8 kg, of 7,057 spawned), bounded here at 0.1% of the spawned mass.
  EXPECT_LE(sim.ledger().leftDomain, 1e-3 * t.spawnedMass);
  EXPECT_NEAR(sim.ledger().particleMass, sim.dem()->totalMass(), 1e-9 * sim.ledger().initialMass);
}

// Two-way coupling: at full throttle the dozer cuts in at its top speed, then the berm the DEM
// carries on the blade (plus the bank's cutting load) loads the blade, slows the machine and
// makes its tracks slip more (measured 2026-12-17: 2.93 m/s, slip 0.001 and 3.7 kN on the blade
// over 1-2 s; 2.15 m/s, slip 0.12 and 16.0 kN over 8-9 s with about 840 particles alive).
// Until issue 11 the machine stalled there (0.05 m/s, slip 0.96), riding on the sinkage that soil
// falling into its ruts and pressed out again had ratcheted up (HeightGrid::addMass).
TEST(HybridPush, DozerSlowsAndSlipsMoreAsTheBermGrows) {
  Simulation sim(hybridScene(), pushReplay());
  struct Window {
    double speed = 0, slip = 0, alive = 0, blade = 0;
    int n = 0;
  };
  Window early, late;
  const long n = std::lround(9.0 / sim.scene().sim.step);
  for (long k = 0; k < n; ++k) {
    sim.step();
    const double t = sim.time();
    Window* w = t > 1.0 && t <= 2.0 ? &early : t > 8.0 ? &late : nullptr;
    if (!w) continue;
    const vehicle::DozerTelemetry d = sim.dozer()->telemetry();
    w->speed += d.forwardSpeed;
    w->slip += 0.5 * (d.tracks[0].slip + d.tracks[1].slip);
    w->alive += sim.dem()->particleCount();
    w->blade -= d.budget.blade;
    ++w->n;
  }
  for (Window* w : {&early, &late}) w->speed /= w->n, w->slip /= w->n, w->alive /= w->n, w->blade /= w->n;
  std::printf(
      "coupling: 1-2 s speed %.3f m/s slip %.3f, blade %.1f kN, %.0f particles; 8-9 s speed %.3f m/s slip "
      "%.3f, blade %.1f kN, %.0f particles\n",
      early.speed, early.slip, early.blade / 1e3, early.alive, late.speed, late.slip, late.blade / 1e3,
      late.alive);
  EXPECT_GT(early.speed, 2.5);
  EXPECT_GT(late.blade, 3.0 * early.blade);
  EXPECT_LT(late.speed, 0.85 * early.speed);
  EXPECT_GT(late.slip, early.slip + 0.05);
  EXPECT_GT(late.alive, 100.0);
}

TEST(HybridPush, TwoRunsAreBitIdentical) {
  Simulation a(hybridScene(), pushReplay());
  Simulation b(hybridScene(), pushReplay());
  for (int k = 0; k < 300; ++k) {
    a.step();
    b.step();
  }
  EXPECT_GT(a.dem()->particleCount() + a.hybrid()->totals().merged, 0);
  EXPECT_EQ(a.grid().hash(), b.grid().hash());
  EXPECT_EQ(a.stateHash(), b.stateHash());
}

namespace {

// Mean horizontal soil force (N) on a kinematic blade pushed straight at constant depth and speed
// through flat sand in hybrid mode, over the last 40% of the push (the steady phase).
double steadyBladeForce(double depth, double width) {
  const double dx = 0.1, h = 1.0 / 60.0, speed = 0.8, duration = 5.0;
  soil::GridSpec spec{120, 60, dx, 0.0, 0.0};
  const std::size_t n = static_cast<std::size_t>(spec.nx) * spec.ny;
  soil::HeightGrid grid(spec, std::vector<double>(n, 0.0), std::vector<double>(n, -1.0), 1800.0);
  soil::SoilSettings soilSettings;
  soil::HybridSoil hybrid(soilSettings, soil::HybridSettings{}, dx);
  soil::DemWorld dem(soil::DemSettings{});
  soil::MassLedger ledger;
  ledger.initialMass = grid.totalMass();
  soil::ToolShape blade;
  blade.halfExtents = {0.15, 0.5 * width, 0.65};
  blade.linearVelocity = {speed, 0.0, 0.0};
  const long steps = std::lround(duration / h);
  double sum = 0.0;
  int counted = 0;
  for (long k = 0; k < steps; ++k) {
    blade.pose.translation() = Eigen::Vector3d(1.0 + speed * h * k, 3.0, -depth + blade.halfExtents.z());
    const std::vector<soil::ToolShape> tools{blade};
    hybrid.spawn(tools, grid, dem, ledger, h);
    dem.setTools(tools);
    dem.step(h, &grid);
    hybrid.settle(tools, grid, dem, ledger, h);
    const soil::ToolLoad load = dem.toolLoad(0), cut = hybrid.gridLoad(0);
    if (k >= 0.6 * steps) {
      sum += std::hypot(load.force.x() + cut.force.x(), load.force.y() + cut.force.y());
      ++counted;
    }
    EXPECT_LE(std::fabs(ledger.drift(grid.totalMass())), 1e-9);
  }
  return sum / counted;
}

}  // namespace

// Issue 4: the steady horizontal blade force grows with the cut depth and with the blade width.
TEST(HybridPush, SteadyBladeForceGrowsWithDepthAndWidth) {
  const double shallow = steadyBladeForce(0.1, 1.5);
  const double deep = steadyBladeForce(0.2, 1.5);
  const double wide = steadyBladeForce(0.1, 3.0);
  std::printf(
      "steady horizontal blade force, 0.8 m/s: depth 0.1 m width 1.5 m %.0f N; depth 0.2 m "
      "width 1.5 m %.0f N; depth 0.1 m width 3.0 m %.0f N\n",
      shallow, deep, wide);
  EXPECT_GT(shallow, 0.0);
  EXPECT_GT(deep, 1.2 * shallow);
  EXPECT_GT(wide, 1.2 * shallow);
}
