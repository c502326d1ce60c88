// ParaView series: --particles-out indexes its .vtp snapshots in particles.pvd and
// --terrain-series writes the height field as .vti indexed in terrain.pvd. Oracles: the index
// lists every snapshot at k / fps; the raw appended arrays decode to the particles of the legacy
// .vtk written at the same time (count and positions) and to the final ESRI grid (heights); the
// state field marks the initial particles new and nothing new later in a scene that spawns none.
#include <gtest/gtest.h>

#include <unistd.h>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

int runCli(const std::string& args) {
  const int status = std::system((std::string(SOILBOX_BINARY) + " " + args + " >/dev/null 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string readAll(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

// The values of the appended DataArray `name` of a VTK XML file.
template <typename T>
std::vector<T> appendedArray(const std::string& xml, const std::string& name) {
  const std::size_t at = xml.find("Name=\"" + name + "\"");
  if (at == std::string::npos) return {};
  const std::size_t off = xml.find("offset=\"", at);
  const std::size_t offset = std::stoull(xml.substr(off + 8));
  const std::size_t base =
      xml.find("<AppendedData encoding=\"raw\">\n_") + std::strlen("<AppendedData encoding=\"raw\">\n_");
  std::uint64_t bytes = 0;
  std::memcpy(&bytes, xml.data() + base + offset, sizeof bytes);
  std::vector<T> out(bytes / sizeof(T));
  std::memcpy(out.data(), xml.data() + base + offset + sizeof bytes, bytes);
  return out;
}

std::vector<std::pair<double, std::string>> pvdEntries(const fs::path& p) {
  std::vector<std::pair<double, std::string>> out;
  const std::string s = readAll(p);
  for (std::size_t at = s.find("<DataSet"); at != std::string::npos; at = s.find("<DataSet", at + 1)) {
    const std::size_t t = s.find("timestep=\"", at) + 10, f = s.find("file=\"", at) + 6;
    out.emplace_back(std::stod(s.substr(t)), s.substr(f, s.find('"', f) - f));
  }
  return out;
}

}  // namespace

TEST(VtkSeries, ParticlesAndTerrainAreIndexedAndDecodeToTheRun) {
  const fs::path d =
      fs::temp_directory_path() / ("soilbox_test_vtk_series" + std::string("_") + std::to_string(getpid()));
  fs::remove_all(d);
  ASSERT_EQ(runCli("run " + std::string(SOILBOX_SOURCE_DIR) +
                   "/assets/scenes/column.toml --duration 1 --fps 4 "
                   "--quiet --particles-out " +
                   (d / "p").string() + " --terrain-series " + (d / "t").string() + " --terrain-out " +
                   (d / "final.asc").string()),
            0);
  for (const char* series : {"p/particles.pvd", "t/terrain.pvd"}) {
    const auto entries = pvdEntries(d / series);
    ASSERT_EQ(entries.size(), 5u) << series;  // 0, 0.25, ..., 1 s
    for (std::size_t k = 0; k < entries.size(); ++k) {
      EXPECT_DOUBLE_EQ(entries[k].first, 0.25 * k) << series;
      EXPECT_TRUE(fs::exists(d / fs::path(series).parent_path() / entries[k].second)) << entries[k].second;
    }
  }
  for (int k = 0; k < 5; ++k) {
    char name[40];
    std::snprintf(name, sizeof name, "particles_%06d", k);
    const std::string vtp = readAll(d / "p" / (std::string(name) + ".vtp"));
    std::istringstream vtk(readAll(d / "p" / (std::string(name) + ".vtk")));
    std::string line;
    std::size_t n = 0;
    while (std::getline(vtk, line) && line.rfind("POINTS ", 0) != 0) {}
    n = std::stoul(line.substr(7));
    const std::vector<double> points = appendedArray<double>(vtp, "Points");
    ASSERT_EQ(points.size(), 3 * n) << name;
    ASSERT_GT(n, 100u);
    double x, y, z;
    vtk >> x >> y >> z;  // the first particle, printed with 9 significant digits
    EXPECT_NEAR(points[0], x, 1e-8 * std::max(1.0, std::abs(x)));
    EXPECT_NEAR(points[1], y, 1e-8 * std::max(1.0, std::abs(y)));
    EXPECT_NEAR(points[2], z, 1e-8 * std::max(1.0, std::abs(z)));
    const std::vector<std::uint32_t> ids = appendedArray<std::uint32_t>(vtp, "id");
    const std::vector<std::uint8_t> state = appendedArray<std::uint8_t>(vtp, "state");
    const std::vector<double> radius = appendedArray<double>(vtp, "radius");
    const std::vector<double> velocity = appendedArray<double>(vtp, "velocity");
    ASSERT_EQ(ids.size(), n);
    ASSERT_EQ(state.size(), n);
    ASSERT_EQ(radius.size(), n);
    ASSERT_EQ(velocity.size(), 3 * n);
    for (std::size_t i = 1; i < n; ++i) ASSERT_LT(ids[i - 1], ids[i]);  // creation order
    for (std::size_t i = 0; i < n; ++i) {
      EXPECT_DOUBLE_EQ(radius[i], 0.05);
      // The column's spheres exist from the start: new in the first snapshot only.
      if (k == 0)
        EXPECT_EQ(state[i], 0);
      else
        EXPECT_TRUE(state[i] == 1 || state[i] == 2);
    }
    if (k == 4) {  // the column has collapsed: some move, the pile's base is settling
      int moving = 0;
      for (std::uint8_t s : state) moving += s == 1;
      EXPECT_GT(moving, 0);
    }
  }
  // The last terrain snapshot is the final grid (Float32 against the ESRI grid's 6 decimals).
  const std::string vti = readAll(d / "t" / "terrain_000004.vti");
  const std::vector<float> height = appendedArray<float>(vti, "height");
  const std::vector<float> dz = appendedArray<float>(vti, "dz");
  std::istringstream asc(readAll(d / "final.asc"));
  std::string key;
  int nx = 0, ny = 0;
  double skip;
  asc >> key >> nx >> key >> ny >> key >> skip >> key >> skip >> key >> skip >> key >> skip;
  ASSERT_EQ(height.size(), static_cast<std::size_t>(nx) * ny);
  ASSERT_EQ(dz.size(), height.size());
  double maxErr = 0.0;
  for (int j = ny - 1; j >= 0; --j)
    for (int i = 0; i < nx; ++i) {
      double h;
      asc >> h;
      maxErr = std::max(maxErr, std::abs(h - height[j * nx + i]));
      EXPECT_NEAR(dz[j * nx + i], height[j * nx + i], 1e-6);  // the initial surface is z = 0
    }
  EXPECT_LT(maxErr, 1e-6);
  fs::remove_all(d);
}
