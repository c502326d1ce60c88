// tools/plot on a short run's metrics: five PNG charts of the documented size that decode and
// are drawn (many colours, not a blank canvas); a file that is not a metrics CSV is refused with
// exit code 2 and a file:line message, writing nothing. Skips where Debian's python3 lacks
// matplotlib (tools/install-deps installs it).
#include <gtest/gtest.h>

#include <unistd.h>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <string>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wsign-compare"
#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#include <stb_image.h>
#include "tests/TestSupport.h"
#pragma GCC diagnostic pop

namespace fs = std::filesystem;

namespace {

// The exit code of a shell command.
int runShell(const std::string& cmd) { return soilbox::test::exitCode(std::system(cmd.c_str())); }

const std::string kPlot = std::string(SOILBOX_SOURCE_DIR) + "/tools/plot";

bool haveMatplotlib() {
  return runShell("/usr/bin/python3 -c 'import matplotlib, numpy' >/dev/null 2>&1") == 0;
}

}  // namespace

TEST(Plot, DrawsTheStandardChartsOfARun) {
  ASSERT_TRUE(haveMatplotlib()) << "python3-matplotlib is missing: tools/install-deps installs it";
  const soilbox::test::ScratchDir scratch("run");
  const fs::path d = scratch.path();
  ASSERT_EQ(runShell(std::string(SOILBOX_BINARY) + " run --duration 2 --quiet --metrics " +
                     (d / "m.csv").string() + " >/dev/null 2>&1"),
            0);
  ASSERT_EQ(runShell(kPlot + " " + (d / "m.csv").string() + " --out " + (d / "plots").string() +
                     " >/dev/null 2>&1"),
            0);
  for (const char* name : {"speed_slip.png", "blade.png", "mass.png", "particles.png", "timings.png"}) {
    int w = 0, h = 0, n = 0;
    unsigned char* px = stbi_load((d / "plots" / name).string().c_str(), &w, &h, &n, 3);
    ASSERT_NE(px, nullptr) << name;
    EXPECT_EQ(w, 1200) << name;
    EXPECT_EQ(h, 700) << name;
    std::set<int> colours;
    for (int k = 0; k < w * h; ++k) colours.insert(px[3 * k] << 16 | px[3 * k + 1] << 8 | px[3 * k + 2]);
    stbi_image_free(px);
    EXPECT_GT(colours.size(), 20u) << name;  // axes, text, curves: not a blank canvas
  }
  fs::remove_all(d);
}

TEST(Plot, RefusesAFileThatIsNotAMetricsCsv) {
  ASSERT_TRUE(haveMatplotlib()) << "python3-matplotlib is missing: tools/install-deps installs it";
  const soilbox::test::ScratchDir scratch("bad");
  const fs::path d = scratch.path();
  std::ofstream(d / "bad.csv") << "time_s,speed_mps\n0.1,2\n";
  EXPECT_EQ(runShell(kPlot + " " + (d / "bad.csv").string() + " --out " + (d / "plots").string() + " 2> " +
                     (d / "err.txt").string()),
            2);
  std::ifstream f(d / "err.txt");
  const std::string err{std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
  EXPECT_NE(err.find("bad.csv:1: expected a soilbox metrics CSV"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(d / "plots"));
  // A row cut short is named by its line.
  std::ofstream(d / "cut.csv") << "time_s,speed_mps,slip_left,slip_right,blade_force_h_n,cut_mass_kg,"
                                  "berm_mass_kg,particles_alive,particles_spawned,particles_merged\n"
                                  "0.1,1,0,0,0,0,0,0,0,0\n0.2,1,0\n";
  EXPECT_EQ(runShell(kPlot + " " + (d / "cut.csv").string() + " --out " + (d / "plots").string() + " 2> " +
                     (d / "err.txt").string()),
            2);
  std::ifstream g(d / "err.txt");
  const std::string err2{std::istreambuf_iterator<char>(g), std::istreambuf_iterator<char>()};
  EXPECT_NE(err2.find("cut.csv:3: expected 10 values, found 3"), std::string::npos) << err2;
  fs::remove_all(d);
}
