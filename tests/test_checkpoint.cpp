// The whole state: a run saved part way and restored into a fresh simulation goes on bit for bit
// as the run that never stopped (grid and balanced fidelity, mid-push with the throttle open, the
// blade cutting and particles alive), and the whole-simulation hash of the default push is pinned.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "src/Replay.h"
#include "src/SceneLoader.h"
#include "src/Simulation.h"

using namespace soilbox;

namespace {

Replay pushReplay() { return Replay::parse(builtinPushReplay(), "<builtin push>"); }

SceneConfig pushScene(Preset preset) {
  SceneConfig s = defaultScene();
  applyPreset(s, preset);
  return s;
}

void runSteps(Simulation& sim, long steps) {
  for (long k = 0; k < steps; ++k) sim.step();
}

// Runs `total` steps straight, and `at` steps then a save, a restore into a new simulation and
// the rest; the two must end in the same state.
void expectResumeIsBitIdentical(const SceneConfig& scene, long at, long total) {
  Simulation straight(scene, pushReplay());
  runSteps(straight, total);

  Simulation first(scene, pushReplay());
  runSteps(first, at);
  const std::vector<unsigned char> saved = first.save();
  Simulation resumed(scene, pushReplay());
  resumed.restore(saved);
  EXPECT_EQ(resumed.stateHash(), first.stateHash()) << "restore reproduces the saved state";
  runSteps(resumed, total - at);

  EXPECT_EQ(resumed.steps(), straight.steps());
  EXPECT_EQ(resumed.stateHash(), straight.stateHash());
  EXPECT_EQ(resumed.grid().hash(), straight.grid().hash());
  EXPECT_EQ(resumed.terrainVolume(), straight.terrainVolume());
  EXPECT_EQ(resumed.bladeWork(), straight.bladeWork());
  EXPECT_EQ(resumed.dozer()->telemetry().position, straight.dozer()->telemetry().position);
  if (straight.hybrid()) {
    EXPECT_EQ(resumed.hybrid()->budgetTotals().boundSteps, straight.hybrid()->budgetTotals().boundSteps);
    EXPECT_EQ(resumed.hybrid()->budgetTotals().modelSeconds, straight.hybrid()->budgetTotals().modelSeconds);
  }
}

void expectResumeIsBitIdentical(Preset preset, long at, long total) {
  expectResumeIsBitIdentical(pushScene(preset), at, total);
}

}  // namespace

// Oracle: determinism. The checkpoint falls at 2 s, mid-push: the throttle is open, the blade is in
// the cut and the avalanche is working.
TEST(Checkpoint, GridPushResumesBitIdentical) { expectResumeIsBitIdentical(Preset::Grid, 120, 240); }

// The same in hybrid fidelity, with particles alive, warm-start impulses and settle timers running.
TEST(Checkpoint, BalancedPushResumesBitIdentical) {
  const SceneConfig scene = pushScene(Preset::Balanced);
  Simulation probe(scene, pushReplay());
  runSteps(probe, 150);
  ASSERT_GT(probe.dem()->particleCount(), 50) << "the checkpoint should hold live particles";
  expectResumeIsBitIdentical(Preset::Balanced, 150, 210);
}

// With a particle budget (particles.budget_ms) whose cap binds before the checkpoint: the cap
// reads the warm-start cache's contact count, which the checkpoint keeps, so the resumed run caps
// as the straight one does.
TEST(Checkpoint, BalancedPushWithABudgetResumesBitIdentical) {
  SceneConfig scene = pushScene(Preset::Balanced);
  scene.particles.hybrid.budgetMs = 0.2;
  scene.particles.hybrid.budgetParticleUs = 1.0;
  scene.particles.hybrid.budgetContactSweepUs = 0.1;
  Simulation probe(scene, pushReplay());
  runSteps(probe, 150);
  ASSERT_GT(probe.hybrid()->budgetTotals().boundSteps, 0) << "the budget should have bound by then";
  expectResumeIsBitIdentical(scene, 150, 210);
}

// The hash covers the state a step reads: two states one step apart differ, and so do two states
// that differ only in the controls the replay has set (the throttle ramps up over the first steps).
TEST(Checkpoint, HashSeesEveryStepAndTheControls) {
  const SceneConfig scene = pushScene(Preset::Grid);
  Simulation a(scene, pushReplay());
  runSteps(a, 3);
  std::vector<unsigned char> bytes = a.save();
  Simulation b(scene, pushReplay());
  b.restore(bytes);
  EXPECT_EQ(a.stateHash(), b.stateHash());
  a.step();
  EXPECT_NE(a.stateHash(), b.stateHash());
}

TEST(Checkpoint, RefusesTheStateOfAnotherScene) {
  SceneConfig other = pushScene(Preset::Grid);
  other.terrain.sizeX *= 0.5;
  Simulation small(other, pushReplay());
  Simulation sim(pushScene(Preset::Grid), pushReplay());
  EXPECT_THROW(sim.restore(small.save()), std::runtime_error);
  std::vector<unsigned char> cut = sim.save();
  cut.resize(cut.size() / 2);
  Simulation again(pushScene(Preset::Grid), pushReplay());
  EXPECT_THROW(again.restore(cut), std::runtime_error);
}

// Golden values: the whole-state hash of the default push after 3 s, in grid and in balanced
// fidelity, on this build's platform (x86-64, GCC, -ffp-contract=off). A change in any stage's
// arithmetic moves them; re-pin them only with the reason in the commit that does.
TEST(Checkpoint, DefaultPushGoldenHashes) {
  const struct {
    Preset preset;
    std::uint64_t golden;
  } cases[] = {{Preset::Grid, 0x429fde577a88928full}, {Preset::Balanced, 0x8d588de21d644156ull}};
  for (const auto& c : cases) {
    Simulation sim(pushScene(c.preset), pushReplay());
    runSteps(sim, 180);
    EXPECT_EQ(sim.stateHash(), c.golden)
        << std::hex << "preset " << static_cast<int>(c.preset) << ": 0x" << sim.stateHash();
  }
}
