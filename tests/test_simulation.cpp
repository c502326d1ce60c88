// The whole step on the default scene: mass conservation over the push, determinism, the dozer
// slowing under a heavy blade load, a full-throttle run into a steep bank, and the stages a scene
// does not use costing nothing.
#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <stdexcept>

#include "src/Outputs.h"
#include "src/Replay.h"
#include "src/SceneLoader.h"
#include "src/Simulation.h"

using namespace soilbox;

namespace {

Replay pushReplay() { return Replay::parse(builtinPushReplay(), "<builtin push>"); }

void runFor(Simulation& sim, double seconds) {
  const long n = std::lround(seconds / sim.scene().sim.step);
  for (long k = 0; k < n; ++k) sim.step();
}

// Lowest height of a track box's bottom corners above the bedrock beneath them (m).
double trackClearanceAboveBedrock(const vehicle::Dozer& dozer, const soil::HeightGrid& grid) {
  double clearance = 1e9;
  for (const vehicle::BodyBox& b : dozer.bodyBoxes()) {
    if (b.part != vehicle::BodyBox::Part::Track) continue;
    for (int sx : {-1, 1})
      for (int sy : {-1, 1}) {
        const Eigen::Vector3d c =
            b.pose * Eigen::Vector3d(sx * b.halfExtents.x(), sy * b.halfExtents.y(), -b.halfExtents.z());
        clearance = std::min(clearance, c.z() - grid.bedrockHeightAt(c.x(), c.y()));
      }
  }
  return clearance;
}

}  // namespace

// Oracle: conservation of mass. Every transfer (ruts, compaction, cut, berm, avalanche, what
// leaves the domain) is booked, so the relative drift stays at rounding level at every step.
TEST(Simulation, LedgerHoldsEveryStepOfThePush) {
  Simulation sim(defaultScene(), pushReplay());
  double worst = 0.0;
  double cut = 0.0;
  const long n = std::lround(15.0 / sim.scene().sim.step);
  for (long k = 0; k < n; ++k) {
    sim.step();
    worst = std::max(worst, std::fabs(sim.lastStep().massDrift));
    cut += sim.lastStep().excavation.cutMass;
    ASSERT_LE(std::fabs(sim.lastStep().massDrift), 1e-9) << "step " << k;
  }
  std::printf("push: worst relative mass drift %.3e, mass cut %.1f kg\n", worst, cut);
  EXPECT_GT(cut, 1000.0) << "the push replay should cut soil";
}

// Oracle: same build, scene and replay give bit-identical state.
TEST(Simulation, TwoRunsAreBitIdentical) {
  Simulation a(defaultScene(), pushReplay());
  Simulation b(defaultScene(), pushReplay());
  runFor(a, 6.0);
  runFor(b, 6.0);
  EXPECT_EQ(a.grid().hash(), b.grid().hash());
  EXPECT_EQ(a.stateHash(), b.stateHash());
  EXPECT_EQ(a.terrainVolume(), b.terrainVolume());
}

// The spoil is the soil above the initial surface: on the flat default site (at z = 0) that is
// the positive part of every cell's height, and after 6 s of the push it lies ahead of where the
// blade started (its cutting edge at about 3 m) and no farther than the blade has gone.
TEST(Simulation, SpoilIsTheSoilAboveTheInitialSurface) {
  Simulation sim(defaultScene(), pushReplay());
  EXPECT_EQ(sim.spoil().volume, 0.0);
  runFor(sim, 6.0);
  const soil::HeightGrid& g = sim.grid();
  double volume = 0.0, moment = 0.0;
  for (int j = 0; j < g.ny(); ++j)
    for (int i = 0; i < g.nx(); ++i) {
      const double v = std::max(0.0, g.height(i, j)) * g.cellArea();
      volume += v;
      moment += v * g.cellCenter(i, j).x();
    }
  const Spoil s = sim.spoil();
  const double reach = sim.dozer()->telemetry().position.x() + 6.0;
  std::printf("[spoil] %.4f m^3 at x %.3f m (y %.3f m); the dozer at x %.3f m\n", s.volume, s.centroidX,
              s.centroidY, sim.dozer()->telemetry().position.x());
  EXPECT_GT(volume, 0.1);
  EXPECT_NEAR(s.volume, volume, 1e-12 * volume);
  EXPECT_NEAR(s.centroidX, moment / volume, 1e-9);
  EXPECT_GT(s.centroidX, 3.0);
  EXPECT_LT(s.centroidX, reach);
}

// The blade feels what it cuts and pushes: with the blade dug in, the same throttle gives a
// lower ground speed than with the blade carried above the soil.
TEST(Simulation, DozerSlowsUnderHeavyBladeLoad) {
  const auto speedAfterPush = [](const char* replayText) {
    Simulation sim(defaultScene(), Replay::parse(replayText, "<test>"));
    runFor(sim, 8.0);
    return sim.dozer()->telemetry().forwardSpeed;
  };
  const double carried = speedAfterPush("0 W down\n");
  const double digging = speedAfterPush("0 W down\n0.5 E down\n2.5 E up\n");
  std::printf("ground speed after 8 s: blade carried %.3f m/s, blade dug in %.3f m/s\n", carried, digging);
  EXPECT_GT(carried, 0.5);
  EXPECT_LT(digging, 0.9 * carried);
}

// Stability at the extremes, the part that needs the whole step: full throttle with the blade dug
// in, into a 30-degree bank 1.5 m high, at three steps. Pass: finite everywhere, mass exact, the
// dozer never below bedrock, and its vertical motion does not grow (the last second's vertical
// speed range is no larger than twice the range over the whole run's first half, which holds the
// impact on the bank).
TEST(Simulation, FullThrottleIntoASteepBankStaysStable) {
  std::printf("%-8s %9s %10s %12s %12s %12s\n", "h_s", "x_end_m", "drift", "vz_range_1", "vz_range_end",
              "min_clear_m");
  for (double h : {1.0 / 30.0, 1.0 / 60.0, 1.0 / 1000.0}) {
    SceneConfig scene = loadScene(std::string(SOILBOX_SOURCE_DIR) + "/assets/scenes/bank.toml");
    scene.sim.step = h;
    Simulation sim(scene, Replay::parse("0 W down\n0.3 E down\n1.3 E up\n", "<bank test>"));
    const long n = std::lround(8.0 / h);
    double vzMinA = 1e9, vzMaxA = -1e9, vzMinB = 1e9, vzMaxB = -1e9, clearance = 1e9;
    for (long k = 0; k < n; ++k) {
      ASSERT_NO_THROW(sim.step()) << "h = " << h << ", step " << k;
      const vehicle::DozerTelemetry d = sim.dozer()->telemetry();
      ASSERT_TRUE(d.position.allFinite() && d.velocity.allFinite());
      const double vz = d.velocity.z();
      if (k < n / 2) vzMinA = std::min(vzMinA, vz), vzMaxA = std::max(vzMaxA, vz);
      if (k >= n - std::lround(1.0 / h)) vzMinB = std::min(vzMinB, vz), vzMaxB = std::max(vzMaxB, vz);
      clearance = std::min(clearance, trackClearanceAboveBedrock(*sim.dozer(), sim.grid()));
      ASSERT_LE(std::fabs(sim.lastStep().massDrift), 1e-9);
    }
    const double x = sim.dozer()->telemetry().position.x();
    std::printf("%-8.5f %9.3f %10.2e %12.4f %12.4f %12.4f\n", h, x, sim.lastStep().massDrift, vzMaxA - vzMinA,
                vzMaxB - vzMinB, clearance);
    EXPECT_GT(clearance, -0.02) << "the dozer sank through bedrock at h = " << h;
    EXPECT_LE(vzMaxB - vzMinB, 2.0 * (vzMaxA - vzMinA) + 1e-3) << "growing oscillation at h = " << h;
    EXPECT_GT(x, 3.0) << "the dozer should have driven up to the bank's toe at h = " << h;
  }
}

// A scene pays only for what it uses: the stages it does not use are not even timed, so their
// summary timings are exactly zero (docs/design.md, "The step"). Grid fidelity has no DEM and no
// settling; a site with no vehicle and nothing to relax runs neither the vehicle, the excavation
// nor the avalanche; the ledger is checked every step in both.
TEST(Simulation, UnusedStagesCostNothingInTheSummary) {
  Simulation push(defaultScene(), pushReplay());
  runFor(push, 2.0);
  const nlohmann::json a = makeSummary(push, 1.0, "push")["timing"];
  EXPECT_EQ(a["dem"].get<double>(), 0.0);
  EXPECT_EQ(a["settle"].get<double>(), 0.0);
  EXPECT_GT(a["vehicle"].get<double>(), 0.0);
  EXPECT_GT(a["avalanche"].get<double>(), 0.0);
  EXPECT_GT(a["ledger"].get<double>(), 0.0);

  Simulation still(parseScene("[vehicle]\nenabled = false\n", "still.toml"), Replay{});
  runFor(still, 1.0);
  const nlohmann::json b = makeSummary(still, 1.0, "")["timing"];
  for (const char* stage : {"controls", "vehicle", "excavation", "dem", "settle", "avalanche"})
    EXPECT_EQ(b[stage].get<double>(), 0.0) << stage;
  EXPECT_GT(b["ledger"].get<double>(), 0.0);
}

// Particles that leave the site leave the model. A column of spheres stands in the corner of a
// 1.2 x 1.2 m site and collapses over its edges. Oracles: the mass ledger (what crosses the grid's
// extent is booked as having left the domain, so the drift stays at rounding level), and energy:
// no sphere moves faster than the free fall from the column's top, sqrt(2 g 1.0) = 4.43 m/s, with
// a margin for the collapse's own push. (Kept beyond the edge, a sphere that fell below the edge's
// height counted as below the surface there and was thrown back up: 17.9 m/s in this column.)
TEST(Simulation, ParticlesThatLeaveTheSiteLeaveTheModel) {
  Simulation sim(parseScene("[vehicle]\nenabled = false\n[terrain]\nsize_x = 1.2\nsize_y = 1.2\norigin_x = 0.0\norigin_y = 0.0\n"
                            "soil_depth = 0.5\n[particles]\nradius = 0.025\n"
                            "[[particles.block]]\nlower = [0.0, 0.0, 0.0]\nupper = [0.3, 0.3, 1.0]\n",
                            "corner.toml"),
                 Replay{});
  const double initial = sim.dem()->totalMass();
  double fastest = 0.0;
  const long n = std::lround(2.0 / sim.scene().sim.step);
  for (long k = 0; k < n; ++k) {
    sim.step();
    ASSERT_LE(std::fabs(sim.lastStep().massDrift), 1e-9) << "step " << k;
    const soil::DemState& p = sim.dem()->state();
    for (std::size_t i = 0; i < p.position.size(); ++i) {
      int ci = 0, cj = 0;
      ASSERT_TRUE(sim.grid().cellAt(p.position[i].x(), p.position[i].y(), ci, cj)) << "step " << k;
      fastest = std::max(fastest, p.velocity[i].norm());
    }
  }
  std::printf("corner column: %.1f kg of %.1f left the site, %zu spheres stay; fastest %.2f m/s\n",
              sim.ledger().leftDomain, initial, sim.dem()->state().position.size(), fastest);
  EXPECT_GT(sim.ledger().leftDomain, 0.0);
  EXPECT_NEAR(sim.ledger().leftDomain + sim.dem()->totalMass(), initial, 1e-9 * initial);
  EXPECT_LT(fastest, 6.0);
}

// Oracle: locality. The dozer's work reads and writes only the cells around it, so the same push
// on a site three times as wide (same lower corner, so the same cell coordinates to the bit)
// leaves the dozer in the same state, bit for bit, and moves the same soil: nothing in a step
// depends on the site's extent (docs/scaling.md measures what that buys).
TEST(Simulation, TheDozersWorkDoesNotDependOnTheSiteSize) {
  const auto site = [](double size) {
    const std::string text = "[terrain]\nsize_x = " + std::to_string(size) +
                             "\nsize_y = " + std::to_string(size) + "\norigin_x = -10.0\norigin_y = -15.0\n";
    return parseScene(text, "site.toml");
  };
  Simulation small(site(30.0), pushReplay());
  Simulation large(site(90.0), pushReplay());
  runFor(small, 4.0);
  runFor(large, 4.0);
  ASSERT_NE(small.grid().nx(), large.grid().nx());
  EXPECT_EQ(small.dozer()->stateHash(), large.dozer()->stateHash());
  EXPECT_EQ(small.bladeWork(), large.bladeWork());
  EXPECT_GT(small.bladeWork(), 0.0);
  // The soil the dozer moved: the same mass in every cell of the smaller site.
  for (int j = 0; j < small.grid().ny(); ++j)
    for (int i = 0; i < small.grid().nx(); ++i)
      ASSERT_EQ(small.grid().mass(i, j), large.grid().mass(i, j)) << "cell " << i << ", " << j;
}

// Out of the trap it digs (the case): the blade held 8 cm below the tracks dives along its
// own cut, the dozer stalls against the berm and spins its tracks at full slip for 5 s in a
// 0.7 m deep slot; then the blade is raised and full reverse is held for 3 s. A 20 t crawler on
// dry sand backs out of that at a small slip: behind it lies its own slot, and the soil gives
// c A + W tan(phi) = 0.54 W of thrust against the few per cent of W the rut's compaction and the
// slot's entry ramp ask. Before the tracks' shear unloaded elastically, it moved back 0.14 m in
// those 3 s while its tracks sank from 0.15 to 0.26 m: the forward shear stored at full slip held it.
TEST(Simulation, DozerBacksOutOfTheCutItStalledIn) {
  const Replay trap = Replay::parse(
      "0.0 W down\n1.0 E down\n1.8 E up\n9.0 Q down\n9.6 Q up\n10.0 W up\n10.5 SPACE down\n"
      "11.5 SPACE up\n12.0 S down\n15.0 S up\n",
      "trap.keys");
  Simulation sim(defaultScene(), trap);
  runFor(sim, 9.0);
  const vehicle::DozerTelemetry stalled = sim.dozer()->telemetry();
  runFor(sim, 3.0);
  const vehicle::DozerTelemetry before = sim.dozer()->telemetry();
  runFor(sim, 3.0);
  const vehicle::DozerTelemetry after = sim.dozer()->telemetry();
  std::printf(
      "[trap] stalled at x %.2f m, z %.3f m (chassis %.2f m below its start), slip %.3f %.3f; reverse 3 s: x "
      "%.2f -> "
      "%.2f m, z %.3f m, speed %.2f m/s, slip %.3f %.3f, sinkage %.3f m\n",
      stalled.position.x(), stalled.position.z(), 1.193 - stalled.position.z(), stalled.tracks[0].slip,
      stalled.tracks[1].slip, before.position.x(), after.position.x(), after.position.z(), after.forwardSpeed,
      after.tracks[0].slip, after.tracks[1].slip, after.tracks[0].meanSinkage);
  EXPECT_GT(stalled.tracks[0].slip, 0.9) << "the push should stall at full slip";
  EXPECT_LT(after.position.x(), before.position.x() - 3.0) << "reverse should back it out of its cut";
  EXPECT_LT(after.tracks[0].meanSinkage, 0.2);
}

// Inputs from code (Simulation::setInput) are the replay's inputs by another road: set each step,
// they reach the state hash of a replay holding the same events (the oracle), and set over a
// replay they take only their own axes.
TEST(Simulation, InputsFromCodeDriveAsTheSameReplay) {
  Simulation fromFile(defaultScene(), Replay::parse("0 THROTTLE 1\n1 HOLD 0.1\n", "drive.keys"));
  Simulation fromCode(defaultScene(), Replay{});
  const long n = std::lround(1.5 / fromCode.scene().sim.step);
  for (long k = 0; k < n; ++k) {
    InputOverride in;
    in.throttle = 1.0;
    if (fromCode.time() >= 1.0) in.holdDepth = 0.1;
    fromCode.setInput(in);
    fromCode.step();
    fromFile.step();
  }
  EXPECT_EQ(fromCode.stateHash(), fromFile.stateHash());
  EXPECT_GT(fromCode.dozer()->telemetry().forwardSpeed, 1.0);

  // Over the push replay: the throttle held at 0 stops the machine, the blade still follows the
  // replay's hold, so the blade's axis of the two runs asks for the same thing.
  Simulation over(defaultScene(), pushReplay());
  InputOverride stop;
  stop.throttle = 0.0;
  over.setInput(stop);
  EXPECT_EQ(over.operatorInput(0.0).throttle, std::optional<double>(0.0));
  EXPECT_EQ(over.operatorInput(0.0).holdDepth, pushReplay().inputAt(0.0).holdDepth);
  runFor(over, 1.0);
  EXPECT_LT(std::abs(over.dozer()->telemetry().forwardSpeed), 0.05);
  over.clearInput();
  EXPECT_EQ(over.operatorInput(1.0).throttle, pushReplay().inputAt(1.0).throttle);

  InputOverride bad;
  bad.steer = 1.5;
  EXPECT_THROW(over.setInput(bad), std::invalid_argument);
  bad.steer.reset();
  bad.holdDepth = std::nan("");
  EXPECT_THROW(over.setInput(bad), std::invalid_argument);
}
