// The command line end to end: `soilbox run` writes frames, metrics, a summary with the documented
// keys and an ESRI ASCII grid; two runs give identical summaries; `soilbox regress` passes its
// cases and fails a case pinned to a wrong volume; `--fidelity` applies a preset but keeps the
// scene's own knobs.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "src/Regress.h"
#include "tests/TestSupport.h"

namespace fs = std::filesystem;

using soilbox::test::physicsOnly;
using soilbox::test::readJson;
using soilbox::test::runCli;
using soilbox::test::ScratchDir;

TEST(Cli, RunWritesEveryOutput) {
  const ScratchDir scratch;
  const fs::path& d = scratch.path();
  const std::string args = "run --duration 1 --fps 10 --size 160x90 --quiet --frames " +
                           (d / "frames").string() + " --metrics " + (d / "m.csv").string() + " --summary " +
                           (d / "s.json").string() + " --terrain-out " + (d / "t.asc").string();
  ASSERT_EQ(runCli(args), 0);
  // Frames at 0, 0.1, ..., 1.0 s.
  int frames = 0;
  for (const auto& e : fs::directory_iterator(d / "frames")) frames += e.path().extension() == ".png";
  EXPECT_EQ(frames, 11);
  EXPECT_TRUE(fs::exists(d / "frames" / "frame_000000.png"));
  // One metrics row per step plus the header.
  std::ifstream m(d / "m.csv");
  int rows = 0;
  for (std::string line; std::getline(m, line);) ++rows;
  EXPECT_EQ(rows, 61);
  const nlohmann::json s = readJson(d / "s.json");
  for (const char* key :
       {"final_terrain_volume_m3", "initial_soil_mass_kg", "final_soil_mass_kg", "mass_drift_rel",
        "sim_time_s", "wall_time_s", "real_time_factor", "steps", "fidelity", "timing"})
    EXPECT_TRUE(s.contains(key)) << key;
  EXPECT_EQ(s["steps"].get<int>(), 60);
  EXPECT_EQ(s["fidelity"].get<std::string>(), "grid");
  EXPECT_EQ(s["preset"].get<std::string>(), "grid");
  EXPECT_EQ(s["timing"]["metrics"].get<double>() > 0.0, true);  // this run writes metrics
  EXPECT_LE(std::fabs(s["mass_drift_rel"].get<double>()), 1e-9);
  EXPECT_DOUBLE_EQ(s["timing"]["dem"].get<double>(), 0.0);  // grid mode pays nothing for DEM
  // The ESRI grid: header, then nrows rows of ncols heights.
  std::ifstream a(d / "t.asc");
  std::string key;
  int ncols = 0, nrows = 0;
  a >> key >> ncols >> key >> nrows;
  EXPECT_EQ(key, "nrows");
  EXPECT_EQ(ncols, 400);
  EXPECT_EQ(nrows, 200);
  std::string line;
  int dataRows = 0;
  for (int k = 0; k < 5; ++k) std::getline(a, line);  // rest of the header
  while (std::getline(a, line)) {
    std::istringstream row(line);
    int n = 0;
    for (double z; row >> z;) ++n;
    EXPECT_EQ(n, ncols);
    ++dataRows;
  }
  EXPECT_EQ(dataRows, nrows);
}

TEST(Cli, TwoRunsGiveIdenticalSummaries) {
  const ScratchDir scratch;
  const fs::path& d = scratch.path();
  ASSERT_EQ(runCli("run --duration 3 --quiet --summary " + (d / "a.json").string()), 0);
  ASSERT_EQ(runCli("run --duration 3 --quiet --summary " + (d / "b.json").string()), 0);
  EXPECT_EQ(physicsOnly(readJson(d / "a.json")), physicsOnly(readJson(d / "b.json")));
}

TEST(Cli, RegressPassesItsCasesAndCatchesAWrongGolden) {
  const ScratchDir scratch;
  const fs::path& d = scratch.path();
  EXPECT_EQ(runCli("regress " + std::string(SOILBOX_SOURCE_DIR) + "/assets/regress/cases.toml --junit " +
                   (d / "j.xml").string()),
            0);
  EXPECT_TRUE(fs::exists(d / "j.xml"));
  // The same case pinned 1% off must fail with exit code 4.
  std::ofstream bad(d / "bad.toml");
  bad << "[[case]]\nname = \"wrong\"\nscene = \"default\"\nduration = 0.5\n"
         "expected_volume_m3 = 1.0\nrel_tolerance = 1e-6\n";
  bad.close();
  EXPECT_EQ(runCli("regress " + (d / "bad.toml").string()), 4);
  // A case takes a preset as its fidelity; a word that names none is bad input.
  std::ofstream fast(d / "fast.toml");
  fast << "[[case]]\nname = \"fast\"\nscene = \"default\"\nduration = 0.2\nfidelity = \"fast\"\n"
          "expected_volume_m3 = 0\n";
  fast.close();
  EXPECT_EQ(runCli("regress " + (d / "fast.toml").string() + " --update"), 0);
  std::ofstream typo(d / "typo.toml");
  typo << "[[case]]\nname = \"typo\"\nscene = \"default\"\nfidelity = \"fastest\"\n"
          "expected_volume_m3 = 0\n";
  typo.close();
  EXPECT_EQ(runCli("regress " + (d / "typo.toml").string()), 2);
  // The spoil's pins: --update fills them, the case then passes, and a spoil 1% off fails.
  const auto spoilCase = [&](double volume, double spoil, double x) {
    std::ofstream f(d / "spoil.toml");
    f.precision(17);
    f << "[[case]]\nname = \"spoil\"\nscene = \"default\"\nduration = 3.0\nexpected_volume_m3 = " << volume
      << "\nexpected_spoil_m3 = " << spoil << "\nexpected_spoil_x_m = " << x << "\n";
  };
  spoilCase(0.0, 0.0, 0.0);
  EXPECT_EQ(runCli("regress " + (d / "spoil.toml").string() + " --update"), 0);
  const soilbox::RegressCase pinned = soilbox::loadRegressCases((d / "spoil.toml").string()).at(0);
  EXPECT_GT(pinned.spoilVolume.expected, 0.1);  // the berm ahead of the blade after 3 s of the cut
  EXPECT_GT(pinned.spoilX.expected, 2.0);       // ahead of the blade's start
  EXPECT_EQ(runCli("regress " + (d / "spoil.toml").string()), 0);
  spoilCase(pinned.expectedVolume, 1.01 * pinned.spoilVolume.expected, pinned.spoilX.expected);
  EXPECT_EQ(runCli("regress " + (d / "spoil.toml").string()), 4);
  spoilCase(pinned.expectedVolume, pinned.spoilVolume.expected, 1.01 * pinned.spoilX.expected);
  EXPECT_EQ(runCli("regress " + (d / "spoil.toml").string()), 4);
}

// A particle scene from the command line: a column of spheres in a cylinder that is removed at
// 0.5 s. Snapshots come at the frame rate and at the end as legacy VTK, their point count is the
// summary's, the DEM stage is timed, and mass is exact.
TEST(Cli, ParticleSceneWritesVtkSnapshots) {
  const ScratchDir scratch;
  const fs::path& d = scratch.path();
  ASSERT_EQ(runCli("run " + std::string(SOILBOX_SOURCE_DIR) +
                   "/assets/scenes/column.toml --duration 1 "
                   "--fps 4 --quiet --particles-out " +
                   (d / "p").string() + " --summary " + (d / "s.json").string()),
            0);
  const nlohmann::json s = readJson(d / "s.json");
  const int alive = s["particles"]["alive"].get<int>();
  EXPECT_GT(alive, 100);
  EXPECT_GT(s["timing"]["dem"].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(s["timing"]["vehicle"].get<double>(), 0.0);  // no vehicle: no Bullet work
  EXPECT_LE(std::fabs(s["mass_drift_rel"].get<double>()), 1e-12);
  for (const char* name : {"particles_000000.vtk", "particles_000004.vtk", "particles_final.vtk"}) {
    std::ifstream f(d / "p" / name);
    ASSERT_TRUE(f) << name;
    std::string line, dataset, points;
    std::getline(f, line);
    EXPECT_EQ(line, "# vtk DataFile Version 3.0");
    std::getline(f, line);
    std::getline(f, line);
    EXPECT_EQ(line, "ASCII");
    std::getline(f, dataset);
    EXPECT_EQ(dataset, "DATASET POLYDATA");
    int n = 0;
    f >> points >> n;
    EXPECT_EQ(points, "POINTS");
    EXPECT_EQ(n, alive) << name;
  }
  EXPECT_FALSE(fs::exists(d / "p" / "particles_000005.vtk"));  // 1 s at 4 per second: 0..4
}

// --fidelity applies a preset's knobs except those the scene sets itself; an unknown preset is a
// usage error (exit 2).
TEST(Cli, FidelityPresetKeepsTheScenesOwnKnobs) {
  const ScratchDir scratch;
  const fs::path& d = scratch.path();
  const std::string base =
      "[vehicle]\nenabled = false\n[terrain]\nsize_x = 4.0\nsize_y = 4.0\n"
      "origin_x = -2.0\norigin_y = -2.0\n";
  std::ofstream(d / "plain.toml") << base;
  std::ofstream(d / "own.toml") << base << "cell_size = 0.25\n[simulation]\nstep = 0.01\n";
  ASSERT_EQ(runCli("run " + (d / "plain.toml").string() +
                   " --fidelity fast --duration 0.5 --quiet --summary " + (d / "plain.json").string()),
            0);
  ASSERT_EQ(runCli("run " + (d / "own.toml").string() + " --fidelity fast --duration 0.5 --quiet --summary " +
                   (d / "own.json").string()),
            0);
  const nlohmann::json plain = readJson(d / "plain.json"), own = readJson(d / "own.json");
  EXPECT_EQ(plain["fidelity"].get<std::string>(), "hybrid");
  EXPECT_EQ(plain["preset"].get<std::string>(), "fast");
  EXPECT_DOUBLE_EQ(plain["timing"]["metrics"].get<double>(), 0.0);  // no --metrics: not even timed
  EXPECT_DOUBLE_EQ(plain["settings"]["max_vehicle_substep_s"].get<double>(), 1.0 / 120.0);
  EXPECT_DOUBLE_EQ(plain["settings"]["cell_size_m"].get<double>(), 0.2);
  EXPECT_EQ(plain["settings"]["grid_cells"].get<int>(), 20 * 20);
  EXPECT_EQ(own["fidelity"].get<std::string>(), "hybrid");
  EXPECT_DOUBLE_EQ(own["settings"]["step_s"].get<double>(), 0.01);
  EXPECT_DOUBLE_EQ(own["settings"]["cell_size_m"].get<double>(), 0.25);
  EXPECT_DOUBLE_EQ(own["settings"]["max_vehicle_substep_s"].get<double>(), 1.0 / 120.0);
  EXPECT_EQ(runCli("run " + (d / "plain.toml").string() + " --fidelity fastest --duration 0.1 --quiet"), 2);
}

// Oracle: determinism through the files. A run that writes a checkpoint at 1.5 s and a second
// run that resumes from it end in the state of one run straight through: same state hash, grid
// hash, terrain volume and blade work.
TEST(Cli, ResumedRunEndsWhereTheStraightRunEnds) {
  const soilbox::test::ScratchDir scratch;
  const fs::path d = scratch.path();
  const std::string ck = (d / "at1.5.ckpt").string();
  ASSERT_EQ(runCli("run --duration 3 --quiet --threads 1 --summary " + (d / "straight.json").string() +
                   " --checkpoint-at 1.5 " + ck),
            0);
  ASSERT_TRUE(fs::exists(ck));
  ASSERT_EQ(runCli("run --duration 3 --quiet --threads 1 --resume " + ck + " --summary " +
                   (d / "resumed.json").string() + " --metrics " + (d / "resumed.csv").string()),
            0);
  const nlohmann::json a = readJson(d / "straight.json"), b = readJson(d / "resumed.json");
  for (const char* key : {"state_hash", "grid_hash", "final_terrain_volume_m3", "steps", "blade"})
    EXPECT_EQ(a[key], b[key]) << key;
  // The resumed metrics cover 1.5 s to 3 s: 90 rows and the header.
  std::ifstream m(d / "resumed.csv");
  int rows = 0;
  for (std::string line; std::getline(m, line);) ++rows;
  EXPECT_EQ(rows, 91);
}

TEST(Cli, ResumeRefusesAFileThatIsNoCheckpoint) {
  const soilbox::test::ScratchDir scratch;
  const fs::path d = scratch.path();
  { std::ofstream(d / "junk.ckpt") << "not a checkpoint\n"; }
  EXPECT_EQ(runCli("run --duration 1 --quiet --resume " + (d / "junk.ckpt").string() + " --summary " +
                   (d / "s.json").string()),
            2);
  EXPECT_FALSE(fs::exists(d / "s.json"));
  // A checkpoint of another scene: the particle column has no dozer and another grid.
  const std::string ck = (d / "column.ckpt").string();
  ASSERT_EQ(runCli("run " + std::string(SOILBOX_SOURCE_DIR) +
                   "/assets/scenes/column.toml --duration 0.1 "
                   "--quiet --checkpoint-at 0.05 " +
                   ck),
            0);
  EXPECT_EQ(runCli("run --duration 1 --quiet --resume " + ck), 2);
}

// Without --duration a run lasts as long as its replay plus the 5 s settle (a 40 s replay on the
// default scene ran 20 s before); a scene's own duration and --duration still win.
TEST(Cli, RunLastsAsLongAsItsReplayPlusTheSettle) {
  const soilbox::test::ScratchDir scratch;
  const fs::path d = scratch.path();
  std::ofstream(d / "short.keys") << "0.0 W down\n1.5 W up\n";
  std::ofstream(d / "long.keys") << "0.0 S down\n0.5 S up\n24.0 SPACE down\n24.5 SPACE up\n";
  const std::string base =
      "[vehicle]\nenabled = false\n[terrain]\nsize_x = 4.0\nsize_y = 4.0\n"
      "origin_x = -2.0\norigin_y = -2.0\n";
  std::ofstream(d / "plain.toml") << base;
  std::ofstream(d / "own.toml") << base << "[simulation]\nduration = 2.0\n";
  auto simTime = [&](const std::string& args, const std::string& name) {
    EXPECT_EQ(runCli("run " + args + " --quiet --summary " + (d / name).string()), 0) << args;
    return readJson(d / name)["sim_time_s"].get<double>();
  };
  const double h = 1.0 / 60.0;
  EXPECT_NEAR(simTime((d / "plain.toml").string() + " --replay " + (d / "short.keys").string(), "a.json"),
              6.5, 0.5 * h);
  EXPECT_NEAR(simTime((d / "plain.toml").string() + " --replay " + (d / "long.keys").string(), "b.json"),
              29.5, 0.5 * h);
  EXPECT_NEAR(simTime((d / "own.toml").string() + " --replay " + (d / "long.keys").string(), "c.json"), 2.0,
              0.5 * h);
  EXPECT_NEAR(
      simTime((d / "plain.toml").string() + " --replay " + (d / "long.keys").string() + " --duration 1",
              "e.json"),
      1.0, 0.5 * h);
  EXPECT_NEAR(simTime((d / "plain.toml").string(), "f.json"), 20.0, 0.5 * h);  // no replay: 20 s
}
