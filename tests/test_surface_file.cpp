// Terrain round trip: a run's final terrain written as PNG16 (+ sidecar) or ESRI ASCII and read
// back as a scene's initial surface ([terrain] surface = "file"). Oracles: the re-imported
// heights equal the exported ones within half a PNG16 quantum (plus the ESRI text's 6 decimals);
// an ESRI grid comes back byte for byte; a file whose grid is not the scene's is refused (exit
// 2, naming the keys to set).
#include <gtest/gtest.h>

#include <unistd.h>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

int runCli(const std::string& args, const std::string& err = "/dev/null") {
  const int status = std::system((std::string(SOILBOX_BINARY) + " " + args + " >/dev/null 2>" + err).c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string readAll(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

std::vector<double> esriHeights(const fs::path& p) {
  std::istringstream in(readAll(p));
  std::string key;
  double v;
  for (int k = 0; k < 6; ++k) in >> key >> v;
  std::vector<double> z;
  while (in >> v) z.push_back(v);
  return z;
}

// The default scene with its initial surface read from `surfaceFile`, and the replay found.
void writeScene(const fs::path& path, const std::string& surfaceFile, const std::string& extra = "") {
  std::string s = readAll(fs::path(SOILBOX_SOURCE_DIR) / "assets/scenes/default.toml");
  const std::string flat = "surface = \"flat\"";
  s.replace(s.find(flat), flat.size(),
            "surface = \"file\"\nsurface_file = \"" + surfaceFile + "\"\n" + extra);
  const std::string replay = "replay = \"../replays/push.keys\"";
  s.replace(s.find(replay), replay.size(),
            "replay = \"" + std::string(SOILBOX_SOURCE_DIR) + "/assets/replays/push.keys\"");
  std::ofstream(path) << s;
}

}  // namespace

TEST(SurfaceFile, FinalTerrainIsTheNextRunsStart) {
  const fs::path d =
      fs::temp_directory_path() / ("soilbox_test_surface_file" + std::string("_") + std::to_string(getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  // The blade cuts from about 1.5 s: at 3 s the terrain has a cut, ruts and a berm.
  ASSERT_EQ(runCli("run --duration 3 --quiet --terrain-out " + (d / "a.png").string()), 0);
  ASSERT_EQ(runCli("run --duration 3 --quiet --terrain-out " + (d / "a.asc").string()), 0);
  const nlohmann::json side = nlohmann::json::parse(readAll(d / "a.png.json"));
  const double quantum = (side["max_m"].get<double>() - side["min_m"].get<double>()) / 65535.0;
  ASSERT_GT(side["max_m"].get<double>() - side["min_m"].get<double>(), 0.1);  // not a flat field
  EXPECT_EQ(side["nx"], 400);
  EXPECT_EQ(side["ny"], 200);

  writeScene(d / "from_png.toml", "a.png");
  ASSERT_EQ(runCli("check " + (d / "from_png.toml").string()), 0);
  ASSERT_EQ(runCli("run " + (d / "from_png.toml").string() + " --duration 0 --quiet --terrain-out " +
                   (d / "b.asc").string()),
            0);
  const std::vector<double> a = esriHeights(d / "a.asc"), b = esriHeights(d / "b.asc");
  ASSERT_EQ(a.size(), 400u * 200u);
  ASSERT_EQ(b.size(), a.size());
  double worst = 0.0;
  for (std::size_t k = 0; k < a.size(); ++k) worst = std::max(worst, std::abs(a[k] - b[k]));
  EXPECT_LE(worst, 0.5 * quantum + 1e-6) << "quantum " << quantum;  // + the ESRI text's rounding
  EXPECT_GT(worst, 0.0);  // PNG16 does quantise: the test compares what it should

  // ESRI ASCII comes back exactly: same 6-decimal text.
  writeScene(d / "from_asc.toml", "a.asc");
  ASSERT_EQ(runCli("run " + (d / "from_asc.toml").string() + " --duration 0 --quiet --terrain-out " +
                   (d / "c.asc").string()),
            0);
  EXPECT_EQ(readAll(d / "c.asc"), readAll(d / "a.asc"));
  fs::remove_all(d);
}

TEST(SurfaceFile, AFileOfAnotherGridIsRefused) {
  const fs::path d = fs::temp_directory_path() /
                     ("soilbox_test_surface_file_bad" + std::string("_") + std::to_string(getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  std::ofstream(d / "small.asc") << "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 0.5\n"
                                    "NODATA_value -9999\n0 0 0\n0 0 0\n";
  writeScene(d / "s.toml", "small.asc");
  EXPECT_EQ(runCli("check " + (d / "s.toml").string(), (d / "err.txt").string()), 2);
  const std::string err = readAll(d / "err.txt");
  EXPECT_NE(err.find("surface_file"), std::string::npos) << err;
  EXPECT_NE(err.find("set [terrain] size_x = 1.5, size_y = 1, cell_size = 0.5"), std::string::npos) << err;
  // A NODATA cell and a short row are named by their line.
  std::ofstream(d / "s2.asc") << "ncols 400\nnrows 200\nxllcorner -10\nyllcorner -10\ncellsize 0.1\n"
                                 "NODATA_value -9999\n-9999\n";
  writeScene(d / "s2.toml", "s2.asc");
  EXPECT_EQ(runCli("check " + (d / "s2.toml").string(), (d / "err2.txt").string()), 2);
  EXPECT_NE(readAll(d / "err2.txt").find("s2.asc:7: expected a height in every cell, found NODATA"),
            std::string::npos)
      << readAll(d / "err2.txt");
  // A PNG without its sidecar.
  std::ofstream(d / "lonely.png") << "not even a png";
  writeScene(d / "s3.toml", "lonely.png");
  EXPECT_EQ(runCli("check " + (d / "s3.toml").string()), 2);
  fs::remove_all(d);
}
