// Bad input: each bad scene or replay must give one InputError that names the file and the
// line and says what was expected, (a) through the loaders and (b) through the command line,
// where `soilbox check` and `soilbox run` exit with code 2, print one message on stderr and start
// no output file.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "src/InputError.h"
#include "src/Replay.h"
#include "src/SceneLoader.h"
#include "src/TerrainBuilder.h"
#include "tests/TestSupport.h"

namespace fs = std::filesystem;
using namespace soilbox;

namespace {

enum class Names { Scene, Replay, Extra };  // Extra: the file written beside the scene

/// A scene that loads: small, no vehicle, so replay cases fail only on their replay.
const char* const kGoodScene = "[vehicle]\nenabled = false\n[terrain]\nsize_x = 4.0\nsize_y = 4.0\n";
const char* const kMissing = "<missing>";

struct BadCase {
  std::string name;
  std::string scene;           // scene.toml text, or kMissing: the path is given but no file written
  std::string replay;          // empty: no --replay; kMissing: --replay names no file; else bad.keys text
  Names names;                 // the file the message must name
  int line;                    // the line it must name (0: a file-level problem)
  std::string expected;        // what the message must say
  std::string extraName = {};  // a file written beside the scene
  std::string extraContent = {};
};

void PrintTo(const BadCase& c, std::ostream* os) { *os << c.name; }

const std::vector<BadCase>& cases() {
  static const std::vector<BadCase> kCases = {
      {"ParticleBlockInsideOut",
       "[vehicle]\nenabled = false\n[[particles.block]]\nlower = [0, 0, 0]\nupper = [1, -1, 1]\n", "",
       Names::Scene, 5, "'upper' in [particles.block]: expected every coordinate of 'upper' above 'lower'"},
      {"UnknownWallKey",
       "[vehicle]\nenabled = false\n[[particles.wall]]\nkind = \"plane\"\nremove_after = 1.0\n", "",
       Names::Scene, 5, "unknown key 'remove_after' in [particles.wall]; did you mean 'remove_at'?"},
      {"WallNegativeFriction",
       "[vehicle]\nenabled = false\n[[particles.wall]]\nkind = \"plane\"\nfriction = -0.2\n", "",
       Names::Scene, 5, "'friction' in [particles.wall]: expected a finite number >= 0 (-), got -0.2"},
      {"WallPoissonRatioOfHalf",
       "[vehicle]\nenabled = false\n[[particles.wall]]\nkind = \"box\"\npoisson_ratio = 0.5\n", "",
       Names::Scene, 5, "'poisson_ratio' in [particles.wall]: expected a number in [0, 0.5) (-), got 0.5"},
      {"RestitutionOutOfReach", "[particles]\nrestitution = 0.99\n", "", Names::Scene, 2,
       "'restitution' in [particles]: expected 0 or a restitution in [0.10, 0.976] for these particles at "
       "step "
       "0.0166667 s"},
      {"RestitutionAndDamping", "[particles]\ndamping = 3\nrestitution = 0.5\n", "", Names::Scene, 3,
       "'restitution' in [particles]: expected either 'restitution' or 'damping', not both"},
      {"ZeroIterations", "[particles]\niterations = 0\n", "", Names::Scene, 2,
       "'iterations' in [particles]: expected an integer in [1, 100000] (PGS sweeps per step), got 0"},
      {"MalformedToml", "[terrain]\nsize_x = 4.0\ncell_size = = 0.1\n", "", Names::Scene, 3,
       "malformed TOML"},
      {"UnterminatedString", "name = \"oops\n", "", Names::Scene, 1, "malformed TOML"},
      {"UnknownKey", "[terrain]\ncell_sise = 0.1\n", "", Names::Scene, 2,
       "unknown key 'cell_sise' in [terrain]; did you mean 'cell_size'?"},
      {"UnknownTable", "name = \"x\"\n[terain]\nsize_x = 5.0\n", "", Names::Scene, 2,
       "unknown table [terain]; did you mean [terrain]?"},
      {"UnknownNestedKey", "[soil.bekker]\nn = 1.0\nkfi = 1e6\n", "", Names::Scene, 3,
       "unknown key 'kfi' in [soil.bekker]; did you mean 'kphi'?"},
      {"NotATable", "terrain = 5\n", "", Names::Scene, 1,
       "'terrain' at the top level: expected a table [terrain], got an integer"},
      {"ZeroCellSize", "[terrain]\ncell_size = 0.0\n", "", Names::Scene, 2,
       "'cell_size' in [terrain]: expected a positive finite number (m), got 0"},
      {"NegativeMass", "[vehicle]\nchassis_mass = -15000.0\n", "", Names::Scene, 2,
       "'chassis_mass' in [vehicle]: expected a number in [1, inf) (kg), got -15000"},
      {"InfiniteStep", "[simulation]\nduration = 5.0\nstep = inf\n", "", Names::Scene, 3,
       "'step' in [simulation]: expected a number in [1e-06, 1] (s), got inf"},
      {"ZeroStep", "[simulation]\nstep = 0\n", "", Names::Scene, 2,
       "'step' in [simulation]: expected a number in [1e-06, 1] (s), got 0"},
      {"NanModulus", "[soil.bekker]\nkphi = nan\n", "", Names::Scene, 2,
       "'kphi' in [soil.bekker]: expected a positive finite number (N/m^(n+2)), got nan"},
      {"NegativeInfinity", "[camera]\nfollow_height = -inf\n", "", Names::Scene, 2,
       "'follow_height' in [camera]: expected a finite number (m), got -inf"},
      {"StringForNumber", "[terrain]\nsize_x = \"forty\"\n", "", Names::Scene, 2,
       "'size_x' in [terrain]: expected a positive finite number (m), got a string"},
      {"FloatForInteger", "[output]\nwidth = 1280.5\n", "", Names::Scene, 2,
       "'width' in [output]: expected an integer in [16, 8192] (px), got a float"},
      {"PoissonOutOfRange", "[soil.material]\npoisson_ratio = 0.5\n", "", Names::Scene, 2,
       "'poisson_ratio' in [soil.material]: expected a number in [0, 0.5) (-), got 0.5"},
      {"UnknownFidelity", "[simulation]\nfidelity = \"dem\"\n", "", Names::Scene, 2,
       "'fidelity' in [simulation]: expected one of \"grid\", \"fast\", \"balanced\", \"accurate\", "
       "\"hybrid\", got \"dem\""},
      {"UnknownPassiveFailure", "[soil.excavation]\npassive_failure = \"spiral\"\n", "", Names::Scene, 2,
       "'passive_failure' in [soil.excavation]: expected one of \"planar\", \"least\", got \"spiral\""},
      {"MaxBelowLooseDensity", "[soil.material]\nloose_density = 1800.0\nmax_density = 1500.0\n", "",
       Names::Scene, 3, "expected max_density >= loose_density, got 1500 < 1800 kg/m^3"},
      {"DensityAboveMax", "[terrain]\ndensity = 2500.0\n", "", Names::Scene, 2,
       "expected the initial density at most soil.material.max_density (2100 kg/m^3)"},
      {"ShortVector", "[vehicle]\nchassis_size = [3.8, 1.8]\n", "", Names::Scene, 2,
       "expected an array [x, y, z], each element a positive finite number (m), got 2 elements"},
      {"HeightmapMissing", "[terrain]\nsurface = \"heightmap\"\nheightmap = \"nothere.png\"\n", "",
       Names::Scene, 3, "nothere.png' not found (expected an 8- or 16-bit grey PNG"},
      {"HeightmapNotPng", "[terrain]\nsurface = \"heightmap\"\nheightmap = \"fake.png\"\n", "", Names::Scene,
       3, "fake.png: not a PNG file (it does not start with the PNG signature)", "fake.png",
       "P2\n2 2\n255\n0 0 0 0\n"},
      {"HeightmapCorruptPng", "[terrain]\nsurface = \"heightmap\"\n\nheightmap = \"broken.png\"\n", "",
       Names::Scene, 4, "broken.png: unreadable PNG header", "broken.png",
       std::string("\x89PNG\r\n\x1a\n", 8) + "this is not a chunk"},
      {"HeightmapKeyAbsent", "[terrain]\nsurface = \"heightmap\"\n", "", Names::Scene, 2,
       "surface = \"heightmap\" expects a 'heightmap' key"},
      {"GridTooLarge", "[terrain]\nsize_x = 20000.0\nsize_y = 20000.0\ncell_size = 0.1\n", "", Names::Scene,
       4,
       "200000 x 200000 = 4e+10 cells, about 2385 GiB at 64 bytes per cell; expected at most 134217728 cells "
       "(8 GiB)"},
      {"VehicleOffTerrain", "[vehicle]\nposition = [29.0, 0.0]\n", "", Names::Scene, 2,
       "outside the terrain (x in [-10, 30], y in [-10, 10] m)"},
      {"SceneReplayMissing", "name = \"r\"\nreplay = \"gone.keys\"\n", "", Names::Scene, 2,
       "gone.keys' not found (expected a .keys replay file"},
      {"SceneFileMissing", kMissing, "", Names::Scene, 0, "cannot open the scene file"},
      {"ReplayDecreasingTime", kGoodScene, "0.0 W down\n2.0 W up\n1.0 A down\n", Names::Replay, 3,
       "times must never decrease"},
      {"ReplayUnknownKey", kGoodScene, "0.0 X down\n", Names::Replay, 1,
       "unknown key 'X' (expected W, S, A, D, Q, E or SPACE, or THROTTLE, STEER, BLADE or HOLD)"},
      {"ReplayThrottleOutOfRange", kGoodScene, "0.0 THROTTLE 1.5\n", Names::Replay, 1,
       "expected a throttle in [-1, 1] after THROTTLE, got '1.5'"},
      {"ReplaySteerNotANumber", kGoodScene, "0.0 W down\n1.0 STEER left\n", Names::Replay, 2,
       "expected a steering in [-1, 1] (+ left) after STEER, got 'left'"},
      {"ReplayBladeNonFinite", kGoodScene, "0.0 BLADE nan\n", Names::Replay, 1,
       "expected a blade rate in [-1, 1] (+ up) after BLADE, got 'nan'"},
      {"ReplayHoldOutOfRange", kGoodScene, "# hold\n0.5 HOLD 2\n", Names::Replay, 2,
       "expected a hold depth in m in [-1, 1] (+ below the ground) after HOLD, got '2'"},
      {"ReplayHoldMissingValue", kGoodScene, "0.5 HOLD\n", Names::Replay, 1,
       "expected '<time_s> <KEY> <down|up>' or '<time_s> <INPUT> <value>'"},
      {"ReplayBadState", kGoodScene, "# c\n0.0 W pressed\n", Names::Replay, 2,
       "expected 'down' or 'up', got 'pressed'"},
      {"ReplayNonFiniteTime", kGoodScene, "inf W down\n", Names::Replay, 1,
       "expected a finite time in seconds, got 'inf'"},
      {"ReplayMissingField", kGoodScene, "\n1.0 W\n", Names::Replay, 2,
       "expected '<time_s> <KEY> <down|up>'"},
      {"ReplayNegativeTime", kGoodScene, "-1.0 W down\n", Names::Replay, 1, "time must be >= 0"},
      {"ReplayFileMissing", kGoodScene, kMissing, Names::Replay, 0, "cannot open the replay file"},
      // Material presets (tools/calibrate): the message names the preset file and its line.
      {"PresetMissingFile", "[vehicle]\nenabled = false\n[soil]\nmaterial_preset = \"none.toml\"\n", "",
       Names::Scene, 4, "not found (expected a material preset TOML file"},
      {"PresetMalformed", "[vehicle]\nenabled = false\n[soil]\nmaterial_preset = \"p.toml\"\n", "",
       Names::Extra, 2, "malformed TOML", "p.toml", "[material_preset]\nfriction_angle_deg = = 30\n"},
      {"PresetMissingKey", "[vehicle]\nenabled = false\n[soil]\nmaterial_preset = \"p.toml\"\n", "",
       Names::Extra, 2, "[material_preset]: expected the key 'cohesion'", "p.toml",
       "# a preset\n[material_preset]\nfriction_angle_deg = 30.0\n"},
      {"PresetOutOfRange", "[vehicle]\nenabled = false\n[soil]\nmaterial_preset = \"p.toml\"\n", "",
       Names::Extra, 6, "'solid_fraction' in [material_preset]: expected", "p.toml",
       "[material_preset]\nfriction_angle_deg = 30.0\ncohesion = 0.0\nrepose_angle_deg = 27.0\ngrain_density "
       "= 2650.0\nsolid_fraction = 0.8\nloose_density = 1325.0\nbank_density = "
       "1325.0\ntool_friction_angle_deg = 30.0\n"},
      {"PresetUnknownKey", "[vehicle]\nenabled = false\n[soil]\nmaterial_preset = \"p.toml\"\n", "",
       Names::Extra, 10, "unknown key 'rolling' in [material_preset]", "p.toml",
       "[material_preset]\nfriction_angle_deg = 30.0\ncohesion = 0.0\nrepose_angle_deg = 27.0\ngrain_density "
       "= 2650.0\nsolid_fraction = 0.5\nloose_density = 1325.0\nbank_density = "
       "1325.0\ntool_friction_angle_deg = 30.0\nrolling = 0.3\n"},
      {"PresetInconsistentDensity", "[vehicle]\nenabled = false\n[soil]\nmaterial_preset = \"p.toml\"\n", "",
       Names::Extra, 7, "expected grain_density x solid_fraction = 1325 kg/m^3, got 1800", "p.toml",
       "[material_preset]\nfriction_angle_deg = 30.0\ncohesion = 0.0\nrepose_angle_deg = 27.0\ngrain_density "
       "= 2650.0\nsolid_fraction = 0.5\nloose_density = 1800.0\nbank_density = "
       "1325.0\ntool_friction_angle_deg = 30.0\n"},
  };
  return kCases;
}

/// The files of one case, written into a fresh folder.
struct CaseFiles {
  fs::path dir;
  std::string scene;
  std::string replay;  // empty: none
  std::string named() const { return replay.empty() ? scene : replay; }
};

CaseFiles writeCase(const BadCase& c, const fs::path& dir) {
  CaseFiles f;
  f.dir = dir;
  f.scene = (f.dir / "scene.toml").string();
  if (c.scene != kMissing) std::ofstream(f.scene, std::ios::binary) << c.scene;
  if (!c.replay.empty()) {
    f.replay = (f.dir / "bad.keys").string();
    if (c.replay != kMissing) std::ofstream(f.replay, std::ios::binary) << c.replay;
  }
  if (!c.extraName.empty()) std::ofstream(f.dir / c.extraName, std::ios::binary) << c.extraContent;
  return f;
}

std::string named(const BadCase& c, const CaseFiles& f) {
  if (c.names == Names::Extra) return (f.dir / c.extraName).string();
  return c.names == Names::Replay ? f.replay : f.scene;
}

std::string where(const BadCase& c, const CaseFiles& f) {
  const std::string file = named(c, f);
  return c.line > 0 ? file + ":" + std::to_string(c.line) + ": " : file + ": ";
}

class BadInput : public ::testing::TestWithParam<BadCase> {};

}  // namespace

TEST_P(BadInput, LoaderThrowsInputErrorWithFileLineAndExpectation) {
  const BadCase& c = GetParam();
  const test::ScratchDir scratch;
  const CaseFiles f = writeCase(c, scratch.path());
  try {
    const SceneConfig scene = loadScene(f.scene);
    buildGrid(scene);
    if (!f.replay.empty()) Replay::load(f.replay);
    FAIL() << "no InputError for " << c.name;
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), named(c, f));
    EXPECT_EQ(e.line(), c.line);
    const std::string message = e.what();
    EXPECT_EQ(message.rfind(where(c, f), 0), 0u) << message;
    EXPECT_NE(message.find(c.expected), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << "one line: " << message;
  }
}

TEST_P(BadInput, CommandLineExitsTwoWithOneMessageAndNoOutput) {
  const BadCase& c = GetParam();
  const test::ScratchDir scratch;
  const CaseFiles f = writeCase(c, scratch.path());
  const fs::path out = f.dir / "out";
  const std::string replayArg = f.replay.empty() ? "" : " --replay '" + f.replay + "'";
  const std::string commands[] = {
      "check '" + f.scene + "'" + replayArg,
      "run '" + f.scene + "'" + replayArg + " --duration 0.1 --summary '" + (out / "s.json").string() +
          "' --metrics '" + (out / "m.csv").string() + "' --frames '" + (out / "frames").string() + "'",
  };
  for (const std::string& args : commands) {
    SCOPED_TRACE(args);
    const fs::path errPath = f.dir / "stderr.txt";
    const std::string cmd =
        std::string("'") + SOILBOX_BINARY + "' " + args + " > /dev/null 2> '" + errPath.string() + "'";
    const int status = std::system(cmd.c_str());
    ASSERT_TRUE(WIFEXITED(status)) << "did not exit normally";
    EXPECT_EQ(WEXITSTATUS(status), 2);
    const std::string err = test::readText(errPath);
    fs::remove(errPath);
    EXPECT_NE(err.find(where(c, f)), std::string::npos) << err;
    EXPECT_NE(err.find(c.expected), std::string::npos) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << "expected one message line: " << err;
    EXPECT_FALSE(fs::exists(out)) << "an output was started in " << out;
  }
}

INSTANTIATE_TEST_SUITE_P(Cases, BadInput, ::testing::ValuesIn(cases()),
                         [](const ::testing::TestParamInfo<BadCase>& info) { return info.param.name; });
