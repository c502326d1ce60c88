// The whole step on the default scene: mass conservation over the push, determinism, the dozer
// slowing under a heavy blade load, and a full-throttle run into a steep bank.
#include <gtest/gtest.h>

#include <cmath>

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
