// Threads never change results. Oracle: the one-thread run. The default push in hybrid fidelity
// run with --threads 1 and --threads 2 (separate processes, so that llvmpipe rasterises on the
// calling thread in one and on two threads in the other) gives the same state and grid hashes,
// the same summary and metrics (minus wall-clock keys and columns) and byte-identical PNG
// frames. The frame writer hands frames written by its workers over in order and reports a
// worker's error.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "soil/detail/HeightGrid.h"
#include "src/render/FrameWriter.h"
#include "tests/TestSupport.h"

namespace fs = std::filesystem;

namespace {

// The summary minus what depends on the wall clock.
nlohmann::json physicsOnly(const fs::path& p) {
  return soilbox::test::physicsOnly(soilbox::test::readJson(p));
}

// Without LP_NUM_THREADS in the environment the thread count sets llvmpipe's threads.
int runCli(const std::string& args) { return soilbox::test::runCli(args, "env -u LP_NUM_THREADS"); }

using soilbox::test::readBytes;
using soilbox::test::ScratchDir;

// The metrics CSV without its wall-clock columns (t_<stage>_s), one string per row.
std::vector<std::string> metricsOnly(const fs::path& p) {
  std::ifstream f(p);
  std::vector<std::string> rows;
  std::vector<bool> keep;
  for (std::string line; std::getline(f, line);) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
    if (keep.empty())
      for (const std::string& c : cells) keep.push_back(c.rfind("t_", 0) != 0);
    std::string row;
    for (std::size_t k = 0; k < cells.size() && k < keep.size(); ++k)
      if (keep[k]) row += cells[k] + ",";
    rows.push_back(row);
  }
  return rows;
}

// Sorted PNG names in a folder.
std::vector<std::string> pngs(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".png") names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

soil::HeightGrid waveGrid(double phase) {
  soil::GridSpec s{90, 70, 0.1, 0.0, 0.0};
  std::vector<double> z(static_cast<std::size_t>(s.nx) * s.ny), b(z.size(), -1.0);
  for (int j = 0; j < s.ny; ++j)
    for (int i = 0; i < s.nx; ++i) z[j * s.nx + i] = 0.2 * std::sin(0.15 * i + 0.1 * j + phase);
  return soil::HeightGrid(s, z, b, 1800.0);
}

}  // namespace

TEST(Threads, DefaultHybridPushIsIdenticalWithOneAndTwoThreads) {
  const ScratchDir scratch;
  const fs::path& d = scratch.path();
  // 4 s: the blade is down and cutting from about 1.5 s, so particles are alive in the frames.
  const std::string common = "run --fidelity hybrid --duration 4 --fps 10 --size 192x108 --quiet";
  for (const char* n : {"1", "2"}) {
    const fs::path run = d / n;
    ASSERT_EQ(runCli(common + " --threads " + n + " --frames " + (run / "frames").string() + " --summary " +
                     (run / "s.json").string() + " --metrics " + (run / "m.csv").string()),
              0);
  }
  const nlohmann::json one = physicsOnly(d / "1" / "s.json"), two = physicsOnly(d / "2" / "s.json");
  EXPECT_EQ(one["state_hash"], two["state_hash"]);
  EXPECT_EQ(one["grid_hash"], two["grid_hash"]);
  EXPECT_GT(one["particles"]["peak_alive"].get<long>(), 0);  // the frames show spheres
  EXPECT_EQ(one, two);
  const std::vector<std::string> rows = metricsOnly(d / "1" / "m.csv");
  EXPECT_EQ(rows.size(), 241u);  // header and 240 steps
  EXPECT_TRUE(rows == metricsOnly(d / "2" / "m.csv"));

  const std::vector<std::string> frames = pngs(d / "1" / "frames");
  ASSERT_EQ(frames.size(), 41u);  // 0, 0.1, ..., 4.0 s
  ASSERT_EQ(pngs(d / "2" / "frames"), frames);
  for (const std::string& f : frames) {
    const std::vector<char> a = readBytes(d / "1" / "frames" / f), b = readBytes(d / "2" / "frames" / f);
    ASSERT_FALSE(a.empty()) << f;
    EXPECT_TRUE(a == b) << f << " differs between 1 and 2 threads";
  }
}

TEST(Threads, RejectsAThreadCountBelowOne) {
  EXPECT_EQ(runCli("run --duration 0.1 --quiet --threads 0"), 2);
  EXPECT_EQ(runCli("run --duration 0.1 --quiet --threads two"), 2);
}

TEST(FrameWriter, WorkersWriteTheBytesOfTheInlinePath) {
  // Six frames of changing ground, the view moving, one box: written inline and by workers.
  const ScratchDir scratch;
  const fs::path& d = scratch.path();
  for (int threads : {1, 2}) {
    soilbox::FrameWriter writer(160, 120, threads);
    for (int k = 0; k < 6; ++k) {
      soilbox::FrameScene& s = writer.next();
      s.terrain.capture(waveGrid(0.3 * k));
      s.boxes = {
          {Eigen::Isometry3d(Eigen::Translation3d(4.0, 3.0, 0.5)), {0.5, 0.4, 0.3}, {0.9f, 0.6f, 0.1f}}};
      s.spheres = {{Eigen::Vector3d(5.0, 3.5, 0.4), 0.2, {0.7f, 0.6f, 0.4f}}};
      s.view.eye = Eigen::Vector3d(-2.0 + 0.2 * k, -1.0, 4.0);
      s.view.target = Eigen::Vector3d(4.5, 3.5, 0.0);
      s.path = (d / ("t" + std::to_string(threads) + "_" + std::to_string(k) + ".png")).string();
      writer.submit();
    }
    writer.finish();
  }
  for (int k = 0; k < 6; ++k) {
    const std::vector<char> a = readBytes(d / ("t1_" + std::to_string(k) + ".png"));
    ASSERT_FALSE(a.empty());
    EXPECT_TRUE(a == readBytes(d / ("t2_" + std::to_string(k) + ".png"))) << "frame " << k;
  }
  // Consecutive frames differ: a stale or reordered scene would not go unseen.
  EXPECT_FALSE(readBytes(d / "t2_0.png") == readBytes(d / "t2_1.png"));
}

TEST(FrameWriter, AWorkersErrorReachesTheCaller) {
  soilbox::FrameWriter writer(32, 24, 2);
  soilbox::FrameScene& s = writer.next();
  s.terrain.capture(waveGrid(0.0));
  s.view.eye = Eigen::Vector3d(-1.0, -1.0, 3.0);
  s.view.target = Eigen::Vector3d(4.0, 3.0, 0.0);
  const ScratchDir scratch;
  s.path = (scratch / "no_such_dir" / "f.png").string();
  writer.submit();
  EXPECT_THROW(writer.finish(), std::runtime_error);
  EXPECT_THROW(writer.next(), std::runtime_error);  // and it stays failed
}
