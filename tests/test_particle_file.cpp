// Particle beds from a file ([[particles.file]]): a CSV bed and a VTK snapshot Soilbox wrote come
// back as the same spheres (the VTK to its 9 printed digits), and bad files are refused with the
// file and the line.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "soil/detail/Constants.h"
#include "soil/detail/dem/DemWorld.h"
#include "src/InputError.h"
#include "src/Outputs.h"
#include "src/ParticleFile.h"
#include "src/Replay.h"
#include "src/SceneLoader.h"
#include "src/Simulation.h"
#include "tests/TestSupport.h"

using namespace soilbox;
namespace fs = std::filesystem;

namespace {

std::string sceneWithFile(const std::string& file) {
  return "[vehicle]\nenabled = false\n[terrain]\nsize_x = 4.0\nsize_y = 4.0\norigin_x = -2.0\norigin_y = "
         "-2.0\n"
         "[[particles.file]]\npath = \"" +
         file + "\"\noffset = [0.0, 0.0, 0.5]\n";
}

}  // namespace

TEST(ParticleFile, CsvBedBecomesTheSameSpheres) {
  const soilbox::test::ScratchDir scratch;
  const fs::path d = scratch.path();
  {
    std::ofstream f(d / "bed.csv");
    f << "# a tiny bed\nx, y, z, r\n0.0,0.0,0.05,0.05\n0.2,0.0,0.05,0.04\n-0.25,0.1,0.06,0.06\n";
  }
  const SceneConfig s = parseScene(sceneWithFile("bed.csv"), (d / "scene.toml").string());
  Simulation sim(s, Replay{});
  const soil::DemState& p = sim.dem()->state();
  ASSERT_EQ(p.position.size(), 3u);
  EXPECT_EQ(p.position[1], Eigen::Vector3d(0.2, 0.0, 0.55));
  EXPECT_EQ(p.radius[2], 0.06);
  EXPECT_NEAR(p.mass[1], s.particles.dem.particleDensity * 4.0 / 3.0 * soil::kPi * std::pow(0.04, 3), 1e-15);
  EXPECT_EQ(sim.ledger().particleMass, sim.dem()->totalMass());
}

TEST(ParticleFile, VtkSnapshotComesBack) {
  soil::DemSettings settings;
  soil::DemWorld dem(settings);
  for (int k = 0; k < 20; ++k)
    dem.addParticleOfDensity(Eigen::Vector3d(0.123456789 * k, -0.05 * k, 0.3 + 0.011 * k), 0.02 + 0.001 * k);
  const soilbox::test::ScratchDir scratch;
  const fs::path d = scratch.path();
  writeTextFile((d / "snap.vtk").string(), particlesVtk(dem.state(), 1.25));
  const SphereBed bed = readSphereBed((d / "snap.vtk").string());
  ASSERT_EQ(bed.centres.size(), 20u);
  for (std::size_t k = 0; k < 20; ++k) {
    EXPECT_NEAR((bed.centres[k] - dem.state().position[k]).norm(), 0.0, 1e-8);
    EXPECT_NEAR(bed.radii[k], dem.state().radius[k], 1e-10);
  }
}

TEST(ParticleFile, BadFilesAreRefusedWithTheirLine) {
  const soilbox::test::ScratchDir scratch;
  const fs::path d = scratch.path();
  const struct {
    const char* name;
    const char* text;
    int line;
    const char* expect;
  } cases[] = {
      {"noheader.csv", "0,0,0,0.1\n", 1, "header"},
      {"word.csv", "x,y,z,r\n0,0,zero,0.1\n", 2, "four numbers"},
      {"short.csv", "x,y,z,r\n0,0,0\n", 2, "four numbers"},
      {"radius.csv", "x,y,z,r\n0,0,0,0.1\n0,0,0,-0.1\n", 3, "radius > 0"},
      {"nan.csv", "x,y,z,r\nnan,0,0,0.1\n", 2, "finite"},
      {"empty.vtk", "# vtk DataFile Version 3.0\nnothing\nASCII\n", 3, "POINTS"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    { std::ofstream(d / c.name) << c.text; }
    try {
      readSphereBed((d / c.name).string());
      ADD_FAILURE() << "accepted";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(std::string(c.name) + ":" + std::to_string(c.line) + ":"), std::string::npos)
          << what;
      EXPECT_NE(what.find(c.expect), std::string::npos) << what;
    }
  }
  EXPECT_THROW(readSphereBed((d / "bed.txt").string()), InputError);
}
