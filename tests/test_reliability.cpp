// Nothing slips through (docs/reliability.md): outputs are whole or a clear error, the watchdog
// stops a run whose state breaks a bound, accepted scenes neither hang nor blow up, and the
// smaller defects (bare-CR replays, regress --update on an inline table, control characters in
// JUnit XML, usage errors) stay fixed. Oracles: exit codes, messages, file contents and types.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "soil/detail/Geometry.h"
#include "soil/detail/dem/Broadphase.h"
#include "soil/detail/dem/DemWorld.h"
#include "src/Checkpoint.h"
#include "src/Heightmap.h"
#include "src/InputError.h"
#include "src/OutputFile.h"
#include "src/Regress.h"
#include "src/Replay.h"
#include "src/SceneLoader.h"
#include "src/Simulation.h"
#include "src/Watchdog.h"
#include "tests/TestSupport.h"

extern char** environ;

namespace fs = std::filesystem;
using namespace soilbox;
using test::CliRun;
using test::readText;
using test::runCliCaptured;
using test::ScratchDir;
using test::writeText;

namespace {

bool isLink(const fs::path& p) {
  std::error_code ec;
  return fs::is_symlink(fs::symlink_status(p, ec));
}

// No PATH.part debris anywhere under dir.
void expectNoParts(const fs::path& dir) {
  for (const auto& e : fs::recursive_directory_iterator(dir))
    EXPECT_NE(e.path().extension(), ".part") << "left behind: " << e.path();
}

int lines(const std::string& text) { return static_cast<int>(std::count(text.begin(), text.end(), '\n')); }

// A small site the dozer fits on: x in [-5, 9], y in [-5, 5] m.
const char* const kSmallSite = "[terrain]\nsize_x = 14.0\nsize_y = 10.0\norigin_x = -5.0\norigin_y = -5.0\n";

}  // namespace

// ---- Output files ---------------------------------------------------------------------------

TEST(OutputFile, AppearsOnlyWholeAtCommit) {
  const ScratchDir d;
  const fs::path p = d / "sub" / "out.txt";
  {
    OutputFile f(p.string(), true);  // creates the folder
    f.write("half");
    EXPECT_FALSE(fs::exists(p));
    EXPECT_TRUE(fs::exists(p.string() + ".part"));
  }  // destroyed without a commit: nothing, no debris
  EXPECT_FALSE(fs::exists(p));
  EXPECT_FALSE(fs::exists(p.string() + ".part"));
  writeText(p, "old");
  {
    OutputFile f(p.string());
    f.write("new text");
    EXPECT_EQ(readText(p), "old");
    f.commit();
  }
  EXPECT_EQ(readText(p), "new text");
  expectNoParts(d.path());
}

TEST(OutputFile, RefusesAFolderADanglingLinkAndAFileAsFolder) {
  const ScratchDir d;
  fs::create_directories(d / "dir");
  EXPECT_THROW(OutputFile((d / "dir").string()), InputError);
  fs::create_symlink(d / "nowhere" / "x", d / "dangling");
  EXPECT_THROW(OutputFile((d / "dangling").string()), InputError);
  writeText(d / "file", "x");
  EXPECT_THROW(OutputFile((d / "file" / "out.txt").string()), InputError);
  EXPECT_THROW(OutputFile::prepareFolder((d / "file").string()), InputError);
  expectNoParts(d.path());
}

TEST(OutputFile, WritesThroughASymlinkAndKeepsTheLink) {
  const ScratchDir d;
  writeText(d / "target.json", "old");
  fs::create_symlink(d / "target.json", d / "link.json");
  writeWholeFile((d / "link.json").string(), "new");
  EXPECT_TRUE(isLink(d / "link.json"));
  EXPECT_EQ(readText(d / "target.json"), "new");
  expectNoParts(d.path());
}

TEST(OutputFile, WritesADeviceDirectlyAndNeverReplacesIt) {
  writeWholeFile("/dev/null", "discarded\n");
  struct stat st {};
  ASSERT_EQ(::stat("/dev/null", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
  // /dev/full takes nothing: the failure surfaces, naming the file, by the commit at the latest.
  try {
    OutputFile f("/dev/full");
    f.write(std::string(1 << 16, 'x'));
    f.commit();
    FAIL() << "no OutputError for /dev/full";
  } catch (const OutputError& e) {
    EXPECT_EQ(e.file(), "/dev/full");
    EXPECT_NE(std::string(e.what()).find("/dev/full"), std::string::npos) << e.what();
  }
  ASSERT_EQ(::stat("/dev/full", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
}

TEST(CliOutputs, AFullDeviceEndsTheRunWithExitFiveNamingIt) {
  const ScratchDir d;
  const CliRun alone = runCliCaptured("run --duration 0.5 --quiet --summary /dev/full", d.path());
  EXPECT_EQ(alone.code, 5) << alone.err;
  EXPECT_NE(alone.err.find("/dev/full"), std::string::npos) << alone.err;
  EXPECT_EQ(lines(alone.err), 1) << alone.err;
  for (const char* option : {"--metrics", "--terrain-out"}) {
    SCOPED_TRACE(option);
    const CliRun r = runCliCaptured(std::string("run --duration 0.5 --quiet ") + option +
                                        " /dev/full --summary " + (d / "s.json").string(),
                                    d.path());
    EXPECT_EQ(r.code, 5) << r.err;
    EXPECT_NE(r.err.find("/dev/full"), std::string::npos) << r.err;
    EXPECT_EQ(lines(r.err), 1) << r.err;
    // The other outputs are closed whole: the summary says why the run ended.
    const nlohmann::json s = test::readJson(d / "s.json");
    EXPECT_EQ(s["ended"].get<std::string>().rfind("write failed: /dev/full", 0), 0u) << s["ended"];
    fs::remove(d / "s.json");
  }
  expectNoParts(d.path());
}

TEST(CliOutputs, BadLocationsAreRefusedBeforeTheFirstStep) {
  const ScratchDir d;
  fs::create_directories(d / "dir");
  writeText(d / "file", "keep");
  const std::string cases[] = {
      "--metrics " + (d / "dir").string(),              // a folder as a file
      "--summary " + (d / "file" / "s.json").string(),  // a file as a folder
      "--frames " + (d / "file").string(),              // a file as the frames folder
  };
  for (const std::string& c : cases) {
    SCOPED_TRACE(c);
    const CliRun r = runCliCaptured("run --duration 0.5 --quiet " + c, d.path());
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_EQ(lines(r.err), 1) << r.err;
    EXPECT_NE(r.err.find(d.str()), std::string::npos) << "names the path: " << r.err;
  }
  EXPECT_EQ(readText(d / "file"), "keep");
  EXPECT_TRUE(fs::is_empty(d / "dir"));
  expectNoParts(d.path());
}

TEST(CliOutputs, ASymlinkedSummaryIsWrittenThroughTheLink) {
  const ScratchDir d;
  writeText(d / "real.json", "{}");
  fs::create_symlink(d / "real.json", d / "s.json");
  const CliRun r =
      runCliCaptured("run --duration 0.2 --quiet --summary " + (d / "s.json").string(), d.path());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(isLink(d / "s.json"));
  EXPECT_EQ(test::readJson(d / "real.json")["ended"], "done");
}

// SIGTERM mid-run: the run stops after the step it is in, every output whole (the metrics end
// with a complete row, one per step done), the summary says "interrupted", exit code 130.
TEST(CliOutputs, SigtermStopsTheRunWithWholeOutputs) {
  const ScratchDir d;
  const std::string metrics = (d / "m.csv").string(), summary = (d / "s.json").string(),
                    terrain = (d / "t.asc").string();
  std::vector<std::string> args = {SOILBOX_BINARY, "run",       "--duration", "600",   "--quiet",
                                   "--metrics",    metrics,     "--summary",  summary, "--terrain-out",
                                   terrain,        "--threads", "1"};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, SOILBOX_BINARY, nullptr, nullptr, argv.data(), environ), 0);
  // Wait until it is stepping (its metrics part file has grown), then ask it to stop.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  std::error_code ec;
  const auto partSize = [&] {
    const std::uintmax_t n = fs::file_size(metrics + ".part", ec);
    return ec ? 0 : n;
  };
  while (partSize() < 20000 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_EQ(::kill(pid, SIGTERM), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status)) << "killed instead of stopping";
  EXPECT_EQ(WEXITSTATUS(status), 130);
  const nlohmann::json s = test::readJson(summary);
  EXPECT_EQ(s["ended"], "interrupted");
  const long steps = s["steps"].get<long>();
  EXPECT_GT(steps, 0);
  EXPECT_LT(steps, 36000);
  const std::string m = readText(metrics);
  ASSERT_FALSE(m.empty());
  EXPECT_EQ(m.back(), '\n');
  EXPECT_EQ(lines(m), steps + 1);  // the header and one row per step done
  EXPECT_TRUE(fs::exists(terrain));
  expectNoParts(d.path());
}

// ---- Watchdog -------------------------------------------------------------------------------

TEST(Watchdog, ANonFiniteParticleIsABreachOfTheDemStage) {
  soil::DemState s;
  for (int k = 0; k < 3; ++k) {
    s.position.emplace_back(k, 0.0, 1.0);
    s.velocity.emplace_back(0.0, 0.0, -1.0);
    s.id.push_back(static_cast<std::uint32_t>(k));
  }
  const WatchdogBounds b;
  EXPECT_FALSE(checkParticles(s, b));
  s.velocity[1].y() = std::numeric_limits<double>::quiet_NaN();
  std::optional<WatchdogBreach> breach = checkParticles(s, b);
  ASSERT_TRUE(breach);
  EXPECT_EQ(breach->stage, "dem");
  EXPECT_NE(breach->what.find("particle 1 went non-finite"), std::string::npos) << breach->what;
  s.velocity[1] = Eigen::Vector3d(0.0, 0.0, -51.0);  // over the 50 m/s bound
  breach = checkParticles(s, b);
  ASSERT_TRUE(breach);
  EXPECT_NE(breach->what.find("speed 51 m/s exceeds the bound 50 m/s"), std::string::npos) << breach->what;
  s.velocity[1] = Eigen::Vector3d(0.0, 0.0, -49.0);
  s.position[2].x() = std::numeric_limits<double>::infinity();
  breach = checkParticles(s, b);
  ASSERT_TRUE(breach);
  EXPECT_NE(breach->what.find("particle 2 went non-finite"), std::string::npos) << breach->what;
}

TEST(Watchdog, ANonFiniteCellIsABreachOfTheGridStage) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  soil::HeightGrid g = test::flatGrid(8, 8, 1.0, 0.0, 1800.0);
  EXPECT_FALSE(checkGrid(g));
  g.addMass(3, 4, 1.0, nan);  // soil of NaN density arrives: the cell's height goes NaN
  std::optional<WatchdogBreach> breach = checkGrid(g);
  ASSERT_TRUE(breach);
  EXPECT_EQ(breach->stage, "grid");
  EXPECT_NE(breach->what.find("1 cell heights went non-finite"), std::string::npos) << breach->what;
  soil::HeightGrid h = test::flatGrid(8, 8, 1.0, 0.0, 1800.0);
  h.addMass(5, 2, std::numeric_limits<double>::infinity(), 1800.0);  // an infinite mass
  breach = checkGrid(h);
  ASSERT_TRUE(breach);
  EXPECT_NE(breach->what.find("soil mass went non-finite"), std::string::npos) << breach->what;
}

TEST(Watchdog, ANonFiniteBodyIsABreachOfTheVehicleStage) {
  const SceneConfig scene = defaultScene();
  Simulation sim(scene, Replay{});
  ASSERT_TRUE(sim.dozer());
  EXPECT_FALSE(checkState(sim));
  // A NaN load on the blade spreads through the joint into every body in one advance.
  vehicle::Dozer dozer(*scene.dozer, scene.soil, sim.grid());
  soil::HeightGrid grid = sim.grid();
  soil::MassLedger ledger;
  soil::ToolLoad nan;
  nan.force = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  dozer.setBladeLoad(nan);
  dozer.advance(scene.sim.step, scene.sim.maxVehicleSubstep, vehicle::Controls{}, grid, ledger);
  const std::optional<WatchdogBreach> breach = checkVehicle(dozer, grid, WatchdogBounds{});
  ASSERT_TRUE(breach);
  EXPECT_EQ(breach->stage, "vehicle");
  EXPECT_NE(breach->what.find("non-finite"), std::string::npos) << breach->what;
}

TEST(Watchdog, TheSpeedBoundAndTheLedgerBoundAreChecked) {
  Simulation sim(defaultScene(), Replay::parse(builtinPushReplay(), "<builtin push>"));
  for (int k = 0; k < 180; ++k) sim.step();  // 3 s: driving at about 1 m/s
  const double speed = sim.dozer()->telemetry().velocity.norm();
  ASSERT_GT(speed, 0.3);
  WatchdogBounds tight;
  EXPECT_FALSE(checkState(sim, tight));
  tight.maxVehicleSpeed = 0.5 * speed;
  const std::optional<WatchdogBreach> breach = checkState(sim, tight);
  ASSERT_TRUE(breach);
  EXPECT_EQ(breach->stage, "vehicle");
  EXPECT_NE(breach->what.find("the chassis speed"), std::string::npos) << breach->what;
  soil::MassLedger ledger = sim.ledger();
  ledger.leftDomain += 1e-6 * ledger.initialMass;  // a drift of 1e-6
  const std::optional<WatchdogBreach> drift = checkLedger(ledger, sim.grid().totalMass(), WatchdogBounds{});
  ASSERT_TRUE(drift);
  EXPECT_EQ(drift->stage, "ledger");
}

// The dozer driven off the edge of a small site: exit 3 naming the step, time and stage, the
// metrics whole up to the breach, the summary saying why.
TEST(Watchdog, ADozerDrivenOffTheSiteEndsTheRunWithExitThree) {
  const ScratchDir d;
  writeText(d / "site.toml", std::string(kSmallSite) + "[vehicle]\nposition = [0.0, 0.0]\n");
  writeText(d / "w.keys", "0.0 W down\n");
  const CliRun r = runCliCaptured("run " + (d / "site.toml").string() + " --replay " +
                                      (d / "w.keys").string() + " --duration 40 --quiet --metrics " +
                                      (d / "m.csv").string() + " --summary " + (d / "s.json").string(),
                                  d.path());
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_NE(r.err.find("in stage 'vehicle': the dozer left the site"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("at step "), std::string::npos) << r.err;
  EXPECT_EQ(lines(r.err), 1) << r.err;
  const nlohmann::json s = test::readJson(d / "s.json");
  EXPECT_EQ(s["ended"].get<std::string>().rfind("diverged: ", 0), 0u) << s["ended"];
  const long steps = s["steps"].get<long>();
  EXPECT_LT(steps, 2400);  // stopped before the 40 s end
  const std::string m = readText(d / "m.csv");
  EXPECT_EQ(lines(m), steps + 1);
  const double x = s["dozer"]["final_position_m"][0].get<double>();
  EXPECT_GT(x, 9.0);  // just past the edge
  EXPECT_LT(x, 9.5);  // and stopped there, not kilometres later
  expectNoParts(d.path());
}

// A NaN in a body, a particle and a cell, through the CLI: the default push at balanced is saved
// at 2.5 s with one double of the state made NaN (a body's velocity; a particle's velocity and a
// cell's mass wherever their 8 bytes occur), and the run
// resumed from it must stop at its first step with exit 3 naming the stage, its metrics, summary
// and terrain whole and no part file left.
namespace {

enum class Poisoned { Body, Particle, Cell };

void putNaN(std::vector<unsigned char>& bytes, std::size_t at) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  ASSERT_LE(at + sizeof nan, bytes.size());
  std::memcpy(bytes.data() + at, &nan, sizeof nan);
}

// Every place the 8 bytes of value occur in the saved state.
std::vector<std::size_t> placesOf(const std::vector<unsigned char>& bytes, double value) {
  std::vector<std::size_t> at;
  for (std::size_t k = 0; k + sizeof value <= bytes.size(); ++k)
    if (std::memcmp(bytes.data() + k, &value, sizeof value) == 0) at.push_back(k);
  return at;
}

void expectResumedRunStopsAtItsFirstStep(Poisoned what, const std::string& stage) {
  const ScratchDir d;
  SceneConfig scene = defaultScene();
  applyPreset(scene, Preset::Balanced);
  Simulation sim(scene, Replay::parse(builtinPushReplay(), "<builtin push>"));
  for (int k = 0; k < 150; ++k) sim.step();
  ASSERT_GT(sim.dem()->particleCount(), 50);
  std::vector<unsigned char> state = sim.save();
  std::vector<std::size_t> places;
  switch (what) {
    case Poisoned::Body: {  // the first body's linear velocity: after the tag, the body count and two poses
      const char tag[] = "DOZR";
      const auto at = std::search(state.begin(), state.end(), tag, tag + 4);
      ASSERT_NE(at, state.end());
      places.push_back(static_cast<std::size_t>(at - state.begin()) + 4 + 8 + 24 * sizeof(double));
      break;
    }
    case Poisoned::Particle:
      places = placesOf(state, sim.dem()->state().velocity[7].x());
      break;
    case Poisoned::Cell: {  // the heaviest cell: a berm cell, its mass a sum no other double shares
      const soil::HeightGrid& g = sim.grid();
      double heaviest = 0.0;
      for (int j = 0; j < g.ny(); ++j)
        for (int i = 0; i < g.nx(); ++i) heaviest = std::max(heaviest, g.mass(i, j));
      places = placesOf(state, heaviest);
      break;
    }
  }
  ASSERT_FALSE(places.empty()) << "the value is not in the saved state";
  for (std::size_t at : places) putNaN(state, at);
  sim.restore(state);
  writeText(d / "nan.ckpt", checkpointBytes(sim));

  const CliRun r =
      runCliCaptured("run --fidelity balanced --resume " + (d / "nan.ckpt").string() +
                         " --duration 4 --quiet --threads 1 --metrics " + (d / "m.csv").string() +
                         " --summary " + (d / "s.json").string() + " --terrain-out " + (d / "t.asc").string(),
                     d.path());
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_NE(r.err.find("at step 151 "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("in stage '" + stage + "'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("non-finite"), std::string::npos) << r.err;
  EXPECT_EQ(lines(r.err), 1) << r.err;
  const nlohmann::json s = test::readJson(d / "s.json");
  EXPECT_EQ(s["ended"].get<std::string>().rfind("diverged: ", 0), 0u) << s["ended"];
  const std::string m = readText(d / "m.csv");
  ASSERT_FALSE(m.empty());
  EXPECT_EQ(m.back(), '\n');
  // A step's own check stops it before its row; the watchdog after it, with the row written.
  const long steps = s["steps"].get<long>();
  EXPECT_TRUE(steps == 150 || steps == 151) << steps;
  EXPECT_EQ(lines(m), steps - 150 + 1) << "the header and one row per step done";
  EXPECT_TRUE(fs::exists(d / "t.asc"));
  expectNoParts(d.path());
}

}  // namespace

TEST(Watchdog, ANaNBodyInAResumedRunEndsItWithExitThree) {
  expectResumedRunStopsAtItsFirstStep(Poisoned::Body, "vehicle");
}
TEST(Watchdog, ANaNParticleInAResumedRunEndsItWithExitThree) {
  expectResumedRunStopsAtItsFirstStep(Poisoned::Particle, "dem");
}
TEST(Watchdog, ANaNCellInAResumedRunEndsItWithExitThree) {
  expectResumedRunStopsAtItsFirstStep(Poisoned::Cell, "grid");
}

// ---- Accepted scenes neither hang nor blow up --------------------------------------------

struct Refused {
  const char* name;
  std::string scene;
  std::string expected;
};

TEST(Limits, MeaninglessRangesAreRefusedWithTheirRange) {
  const std::vector<Refused> cases = {
      {"repose", "[soil.material]\nrepose_angle_deg = 1e-9\n", "a number in [1, 89) (deg)"},
      {"mass", "[vehicle]\nchassis_mass = 1e-6\n", "a number in [1, inf) (kg)"},
      {"origin", "[terrain]\norigin_x = 1e300\n", "where a double resolves only"},
      {"blocks",
       "[vehicle]\nenabled = false\n[terrain]\nsize_x = 4.0\nsize_y = 4.0\n"
       "[[particles.block]]\nlower = [0.5, 0.5, 0.5]\nupper = [1.0, 1.0, 1.0]\n"
       "[[particles.block]]\nlower = [0.5, 0.5, 0.5]\nupper = [1.0, 1.0, 1.0]\n",
       "overlaps the block at line 6"},
      {"radius", "[simulation]\nfidelity = \"balanced\"\n[particles]\nradius = 1.5\n",
       "expected particles.radius at most the cell size"},
      {"memory",
       "[vehicle]\nenabled = false\n[terrain]\nsize_x = 40.0\nsize_y = 40.0\n[particles]\nradius = 0.005\n"
       "[[particles.block]]\nlower = [0.0, 0.0, 0.0]\nupper = [30.0, 30.0, 10.0]\n",
       "the scene needs about"},
  };
  const ScratchDir d;
  for (const Refused& c : cases) {
    SCOPED_TRACE(c.name);
    const fs::path scene = d / (std::string(c.name) + ".toml");
    writeText(scene, c.scene);
    for (const char* command : {"check ", "run "}) {
      const CliRun r = runCliCaptured(command + scene.string() + " --replay /dev/null" +
                                          (command[0] == 'r' ? " --duration 0.1 --quiet" : ""),
                                      d.path());
      EXPECT_EQ(r.code, 2) << command << r.err;
      EXPECT_NE(r.err.find(scene.string()), std::string::npos) << r.err;
      EXPECT_NE(r.err.find(c.expected), std::string::npos) << r.err;
      EXPECT_EQ(lines(r.err), 1) << r.err;
    }
  }
}

// The scene's own radius fits its grid cells, the preset's finer cells do not.
TEST(Limits, AParticleRadiusOverTheCellIsRefusedAfterAPresetToo) {
  const ScratchDir d;
  writeText(d / "r.toml", "[particles]\nradius = 0.15\n");
  const std::string run = "run " + (d / "r.toml").string() + " --replay /dev/null --duration 0.1 --quiet";
  EXPECT_EQ(runCliCaptured(run + " --fidelity fast", d.path()).code, 0);
  const CliRun r = runCliCaptured(run + " --fidelity balanced", d.path());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("preset 'balanced': a particle radius of 0.15 m at terrain.cell_size 0.1 m"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(lines(r.err), 1) << r.err;
}

TEST(Limits, CommandLineNumbersAreRangeChecked) {
  const ScratchDir d;
  const CliRun size = runCliCaptured("run --duration 0.1 --quiet --size 4294967312x16", d.path());
  EXPECT_EQ(size.code, 2);
  EXPECT_NE(size.err.find("--size"), std::string::npos) << size.err;
  const CliRun duration = runCliCaptured("run --duration 1e19 --quiet", d.path());
  EXPECT_EQ(duration.code, 2);
  EXPECT_NE(duration.err.find("--duration"), std::string::npos) << duration.err;
  EXPECT_NE(duration.err.find("expected at most"), std::string::npos) << duration.err;
  const CliRun usage = runCliCaptured("run --no-such-option", d.path());
  EXPECT_EQ(usage.code, 2);
  EXPECT_EQ(lines(usage.err), 1) << usage.err;
  EXPECT_EQ(usage.err.rfind("soilbox: error: ", 0), 0u) << usage.err;
}

// A stiffness that asks the vehicle for more substeps than the cap: exit 3 naming the cap.
TEST(Limits, TheVehicleSubstepCapEndsTheRunWithExitThree) {
  const ScratchDir d;
  writeText(d / "stiff.toml", "[soil.bekker]\nelastic_stiffness = 1e26\n");
  const CliRun r = runCliCaptured(
      "run " + (d / "stiff.toml").string() + " --duration 1 --quiet --summary " + (d / "s.json").string(),
      d.path());
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_NE(r.err.find("in stage 'vehicle'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("the cap is 10000"), std::string::npos) << r.err;
  EXPECT_EQ(test::readJson(d / "s.json")["steps"], 0);
}

// The float-to-int conversions of the broadphase and the surface search, fed coordinates no int
// holds (1e300, NaN): no undefined behaviour (tools/run-sanitizers runs this under UBSan's
// float-cast-overflow) and sensible answers.
TEST(Limits, FarAndNonFiniteCoordinatesConvertSafely) {
  soil::Broadphase broad;
  std::vector<std::pair<int, int>> pairs;
  const std::vector<Eigen::Vector3d> position = {
      {0.0, 0.0, 0.0}, {0.15, 0.0, 0.0}, {1e300, -1e300, 1e300}, {1e300, -1e300, 1e300 * 1.5}};
  broad.findPairs(position, {0.1, 0.1, 0.1, 0.1}, 0.0, pairs);
  // The near pair is found; the far ones are candidates at most (the narrowphase measures them).
  EXPECT_NE(std::find(pairs.begin(), pairs.end(), std::make_pair(0, 1)), pairs.end());
  const soil::GridSpec spec{10, 10, 0.1, 0.0, 0.0};
  const auto flat = [](int, int) { return 0.0; };
  EXPECT_TRUE(soil::nearestSurfacePoint(spec, flat, Eigen::Vector3d(0.5, 0.5, 0.05), 0.2).found);
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(1e300, 0.5, 0.05), Eigen::Vector3d(-1e300, 0.5, 0.05),
                                   Eigen::Vector3d(std::nan(""), 0.5, 0.05)})
    EXPECT_FALSE(soil::nearestSurfacePoint(spec, flat, p, 0.2).found) << p.transpose();
}

// fuzz_heightmap's finding (fuzz/corpus/heightmap/finding-chunk-length.png): an empty IDAT chunk
// made stb copy into a null buffer; a chunk longer than the file would overrun its read pointer.
TEST(Defects, CorruptPngChunksAreRefusedBeforeStbReadsThem) {
  const std::vector<unsigned char> finding = [] {
    const std::string t =
        test::readText(std::string(SOILBOX_SOURCE_DIR) + "/fuzz/corpus/heightmap/finding-chunk-length.png");
    return std::vector<unsigned char>(t.begin(), t.end());
  }();
  ASSERT_GT(finding.size(), 33u);
  try {
    decodeHeightmap(finding, "finding.png");
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("the IDAT chunk at byte 33 is empty"), std::string::npos)
        << e.what();
  }
  std::vector<unsigned char> longChunk(finding.begin(), finding.begin() + 33);
  const unsigned char tail[] = {0x7f, 0xff, 0xff, 0xff, 'I', 'D', 'A', 'T', 1, 2, 3};
  longChunk.insert(longChunk.end(), std::begin(tail), std::end(tail));
  try {
    decodeHeightmap(longChunk, "long.png");
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("declares 2147483647 bytes"), std::string::npos) << e.what();
  }
}

// ---- Smaller defects -------------------------------------------------------------------------

TEST(Defects, BareCarriageReturnsEndReplayLines) {
  const Replay cr = Replay::parse("# old Mac file\r0.0 W down\r1.0 W up\r", "cr.keys");
  EXPECT_EQ(cr.events().size(), 2u);
  const Replay crlf = Replay::parse("0.0 W down\r\n1.0 W up\r\n", "crlf.keys");
  EXPECT_EQ(crlf.events().size(), 2u);
  try {
    Replay::parse("0.0 W down\r1.0 X up\r", "bad.keys");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 2);
  }
}

TEST(Defects, RegressUpdateKeepsAnInlineTableCase) {
  const ScratchDir d;
  const std::string text =
      "case = [ { name = \"inline\", scene = \"default\", duration = 0.1, expected_volume_m3 = 0.0, "
      "rel_tolerance = 1e-9 } ]  # kept\n";
  writeText(d / "cases.toml", text);
  const CliRun r = runCliCaptured("regress " + (d / "cases.toml").string() + " --update", d.path());
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  const std::string updated = readText(d / "cases.toml");
  EXPECT_EQ(
      updated.rfind(
          "case = [ { name = \"inline\", scene = \"default\", duration = 0.1, expected_volume_m3 = ", 0),
      0u)
      << updated;
  EXPECT_NE(updated.find(", rel_tolerance = 1e-9 } ]  # kept\n"), std::string::npos) << updated;
  const std::vector<RegressCase> cases = loadRegressCases((d / "cases.toml").string());
  ASSERT_EQ(cases.size(), 1u);
  EXPECT_GT(cases[0].expectedVolume, 0.0);
  // And it passes now.
  EXPECT_EQ(runCliCaptured("regress " + (d / "cases.toml").string(), d.path()).code, 0);
}

TEST(Defects, JunitXmlHasNoRawControlCharacter) {
  const ScratchDir d;
  writeText(d / "cases.toml",
            "[[case]]\nname = \"bell\\u0007and\\u001btab\\tquote\\\"\"\nscene = \"default\"\nduration = 0.1\n"
            "expected_volume_m3 = 1.0\n");
  const CliRun r = runCliCaptured(
      "regress " + (d / "cases.toml").string() + " --junit " + (d / "j.xml").string(), d.path());
  EXPECT_EQ(r.code, 4) << r.err;  // the volume is wrong: a failure with a message
  const std::string xml = readText(d / "j.xml");
  for (char c : xml)
    EXPECT_FALSE(static_cast<unsigned char>(c) < 0x20 && c != '\n') << "raw control character " << int(c);
  EXPECT_NE(xml.find("name=\"bell\\x07and\\x1Btab&#9;quote&quot;\""), std::string::npos) << xml;
}
