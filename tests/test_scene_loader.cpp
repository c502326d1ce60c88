// Scene loading and the initial terrain: an empty scene gives the struct defaults, every key
// reaches its field, the built-in default scene is the asset file and restates the defaults, the
// fidelity presets set their documented knobs and a scene's own knobs win over them, and the
// flat, sloped, bank and heightmap surfaces have the heights their definitions give.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "src/Heightmap.h"
#include "src/InputError.h"
#include "src/Replay.h"
#include "src/SceneLoader.h"
#include "src/TerrainBuilder.h"
#include "tests/TestSupport.h"

namespace fs = std::filesystem;
using namespace soilbox;

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string readText(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

void writeBytes(const fs::path& p, const std::vector<unsigned char>& bytes) {
  std::ofstream f(p, std::ios::binary);
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

using soilbox::test::writeText;

// ---- a minimal PNG encoder (zlib stored blocks), so the tests need no image library --------
std::uint32_t crc32(const std::vector<unsigned char>& data, std::size_t from) {
  std::uint32_t c = 0xffffffffu;
  for (std::size_t k = from; k < data.size(); ++k) {
    c ^= data[k];
    for (int b = 0; b < 8; ++b) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
  }
  return c ^ 0xffffffffu;
}

void put32(std::vector<unsigned char>& out, std::uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) out.push_back(static_cast<unsigned char>(v >> s));
}

void chunk(std::vector<unsigned char>& png, const char* type, const std::vector<unsigned char>& data) {
  put32(png, static_cast<std::uint32_t>(data.size()));
  const std::size_t start = png.size();
  png.insert(png.end(), type, type + 4);
  png.insert(png.end(), data.begin(), data.end());
  put32(png, crc32(png, start));
}

/// PNG of `channels` (1 grey, 3 RGB) samples per pixel at 8 or 16 bits, row 0 first.
std::vector<unsigned char> makePng(int w, int h, int bitDepth, int channels,
                                   const std::vector<unsigned>& samples) {
  std::vector<unsigned char> raw;
  for (int y = 0; y < h; ++y) {
    raw.push_back(0);  // filter: none
    for (int x = 0; x < w * channels; ++x) {
      const unsigned v = samples[static_cast<std::size_t>(y) * w * channels + x];
      if (bitDepth == 16) raw.push_back(static_cast<unsigned char>(v >> 8));
      raw.push_back(static_cast<unsigned char>(v & 0xff));
    }
  }
  std::vector<unsigned char> z = {0x78, 0x01};
  std::uint32_t a = 1, b = 0;
  for (unsigned char c : raw) {
    a = (a + c) % 65521u;
    b = (b + a) % 65521u;
  }
  for (std::size_t pos = 0; pos < raw.size() || pos == 0;) {
    const std::size_t n = std::min<std::size_t>(65535, raw.size() - pos);
    const bool last = pos + n == raw.size();
    z.push_back(last ? 1 : 0);
    z.push_back(static_cast<unsigned char>(n & 0xff));
    z.push_back(static_cast<unsigned char>(n >> 8));
    z.push_back(static_cast<unsigned char>(~n & 0xff));
    z.push_back(static_cast<unsigned char>((~n >> 8) & 0xff));
    z.insert(z.end(), raw.begin() + static_cast<long>(pos), raw.begin() + static_cast<long>(pos + n));
    pos += n;
    if (last) break;
  }
  put32(z, (b << 16) | a);
  std::vector<unsigned char> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  std::vector<unsigned char> ihdr;
  put32(ihdr, static_cast<std::uint32_t>(w));
  put32(ihdr, static_cast<std::uint32_t>(h));
  ihdr.push_back(static_cast<unsigned char>(bitDepth));
  ihdr.push_back(channels == 3 ? 2 : 0);  // colour type: RGB or grey
  ihdr.push_back(0);
  ihdr.push_back(0);
  ihdr.push_back(0);
  chunk(png, "IHDR", ihdr);
  chunk(png, "IDAT", z);
  chunk(png, "IEND", {});
  return png;
}

using TempDir = soilbox::test::ScratchDir;

void expectSameDozer(const vehicle::DozerSettings& a, const vehicle::DozerSettings& b) {
  EXPECT_EQ(a.chassisMass, b.chassisMass);
  EXPECT_EQ(a.trackMass, b.trackMass);
  EXPECT_EQ(a.bladeMass, b.bladeMass);
  EXPECT_EQ(a.chassisHalfExtents, b.chassisHalfExtents);
  EXPECT_EQ(a.chassisHeight, b.chassisHeight);
  EXPECT_EQ(a.comForwardOffset, b.comForwardOffset);
  EXPECT_EQ(a.trackLength, b.trackLength);
  EXPECT_EQ(a.trackWidth, b.trackWidth);
  EXPECT_EQ(a.trackHeight, b.trackHeight);
  EXPECT_EQ(a.trackGauge, b.trackGauge);
  EXPECT_EQ(a.bladeWidth, b.bladeWidth);
  EXPECT_EQ(a.bladeHeight, b.bladeHeight);
  EXPECT_EQ(a.bladeThickness, b.bladeThickness);
  EXPECT_EQ(a.bladeForwardOffset, b.bladeForwardOffset);
  EXPECT_EQ(a.armPivotForwardOffset, b.armPivotForwardOffset);
  EXPECT_EQ(a.armPivotHeight, b.armPivotHeight);
  EXPECT_EQ(a.bladeMinHeight, b.bladeMinHeight);
  EXPECT_EQ(a.bladeMaxHeight, b.bladeMaxHeight);
  EXPECT_EQ(a.bladeLiftSpeed, b.bladeLiftSpeed);
  EXPECT_EQ(a.bladeLiftAccel, b.bladeLiftAccel);
  EXPECT_EQ(a.bladeLiftMaxTorque, b.bladeLiftMaxTorque);
  EXPECT_EQ(a.maxBeltSpeed, b.maxBeltSpeed);
  EXPECT_EQ(a.maxReverseSpeed, b.maxReverseSpeed);
  EXPECT_EQ(a.enginePower, b.enginePower);
  EXPECT_EQ(a.maxTractiveForce, b.maxTractiveForce);
  EXPECT_EQ(a.beltInertiaMass, b.beltInertiaMass);
  EXPECT_EQ(a.throttleRate, b.throttleRate);
  EXPECT_EQ(a.steerRate, b.steerRate);
  EXPECT_EQ(a.steerRatio, b.steerRatio);
  EXPECT_EQ(a.startPosition, b.startPosition);
  EXPECT_EQ(a.startHeadingDeg, b.startHeadingDeg);
}

/// Every setting, not the name and the paths.
void expectSameSettings(const SceneConfig& a, const SceneConfig& b) {
  EXPECT_EQ(a.sim.step, b.sim.step);
  EXPECT_EQ(a.sim.maxVehicleSubstep, b.sim.maxVehicleSubstep);
  EXPECT_EQ(a.sim.duration, b.sim.duration);
  EXPECT_EQ(a.sim.fidelity, b.sim.fidelity);
  const TerrainSettings& t = a.terrain;
  const TerrainSettings& u = b.terrain;
  EXPECT_EQ(t.sizeX, u.sizeX);
  EXPECT_EQ(t.sizeY, u.sizeY);
  EXPECT_EQ(t.cellSize, u.cellSize);
  EXPECT_EQ(t.originX, u.originX);
  EXPECT_EQ(t.originY, u.originY);
  EXPECT_EQ(t.surface, u.surface);
  EXPECT_EQ(t.baseHeight, u.baseHeight);
  EXPECT_EQ(t.slopeXDeg, u.slopeXDeg);
  EXPECT_EQ(t.slopeYDeg, u.slopeYDeg);
  EXPECT_EQ(t.heightmapPath, u.heightmapPath);
  EXPECT_EQ(t.heightmapMin, u.heightmapMin);
  EXPECT_EQ(t.heightmapMax, u.heightmapMax);
  EXPECT_EQ(t.bankX, u.bankX);
  EXPECT_EQ(t.bankHeight, u.bankHeight);
  EXPECT_EQ(t.bankAngleDeg, u.bankAngleDeg);
  EXPECT_EQ(t.soilDepth, u.soilDepth);
  EXPECT_EQ(t.density, u.density);
  const soil::SoilMaterial& m = a.soil.material;
  const soil::SoilMaterial& n = b.soil.material;
  EXPECT_EQ(m.looseDensity, n.looseDensity);
  EXPECT_EQ(m.maxDensity, n.maxDensity);
  EXPECT_EQ(m.youngModulus, n.youngModulus);
  EXPECT_EQ(m.poissonRatio, n.poissonRatio);
  EXPECT_EQ(m.frictionCoefficient, n.frictionCoefficient);
  EXPECT_EQ(m.reposeAngleDeg, n.reposeAngleDeg);
  const soil::BekkerParams& p = a.soil.bekker;
  const soil::BekkerParams& q = b.soil.bekker;
  EXPECT_EQ(p.n, q.n);
  EXPECT_EQ(p.kc, q.kc);
  EXPECT_EQ(p.kphi, q.kphi);
  EXPECT_EQ(p.cohesion, q.cohesion);
  EXPECT_EQ(p.frictionAngleDeg, q.frictionAngleDeg);
  EXPECT_EQ(p.shearModulusK, q.shearModulusK);
  EXPECT_EQ(p.elasticStiffness, q.elasticStiffness);
  EXPECT_EQ(p.damping, q.damping);
  EXPECT_EQ(a.soil.avalancheFraction, b.soil.avalancheFraction);
  EXPECT_EQ(a.soil.excavation.marginCells, b.soil.excavation.marginCells);
  EXPECT_EQ(a.soil.excavation.toolFrictionAngleDeg, b.soil.excavation.toolFrictionAngleDeg);
  EXPECT_EQ(a.soil.excavation.pushSpeedEps, b.soil.excavation.pushSpeedEps);
  ASSERT_EQ(a.dozer.has_value(), b.dozer.has_value());
  if (a.dozer) expectSameDozer(*a.dozer, *b.dozer);
  EXPECT_EQ(a.camera.mode, b.camera.mode);
  EXPECT_EQ(a.camera.position, b.camera.position);
  EXPECT_EQ(a.camera.target, b.camera.target);
  EXPECT_EQ(a.camera.followDistance, b.camera.followDistance);
  EXPECT_EQ(a.camera.followHeight, b.camera.followHeight);
  EXPECT_EQ(a.camera.fovDeg, b.camera.fovDeg);
  EXPECT_EQ(a.output.width, b.output.width);
  EXPECT_EQ(a.output.height, b.output.height);
  EXPECT_EQ(a.output.fps, b.output.fps);
}

/// TOML text that sets one dotted key: "soil.bekker.n" -> "[soil.bekker]\nn = value\n".
std::string setKey(const std::string& dotted, const std::string& value) {
  const std::size_t dot = dotted.rfind('.');
  if (dot == std::string::npos) return dotted + " = " + value + "\n";
  return "[" + dotted.substr(0, dot) + "]\n" + dotted.substr(dot + 1) + " = " + value + "\n";
}

const std::string kSourceDir = SOILBOX_SOURCE_DIR;
const std::string kScenesDir = kSourceDir + "/assets/scenes";

}  // namespace

TEST(SceneLoader, EmptySceneHasTheStructDefaults) {
  const SceneConfig s = parseScene("", "empty.toml");
  const SceneConfig d;
  expectSameSettings(s, d);
  EXPECT_EQ(s.name, d.name);
  EXPECT_EQ(s.replayPath, "");
  EXPECT_EQ(s.sourcePath, "empty.toml");
}

// A material preset as tools/calibrate writes it reaches every field it names; the scene's own
// keys override it.
TEST(SceneLoader, MaterialPresetRoundTripsAndSceneKeysOverrideIt) {
  const test::ScratchDir scratch;
  writeText(scratch.path() / "sand.toml",
            "# written by tools/calibrate\n[material_preset]\nfriction_angle_deg = 31.5\ncohesion = 120\n"
            "repose_angle_deg = 26.25\ngrain_density = 2650\nsolid_fraction = 0.5125\n"
            "loose_density = 1358.12\nbank_density = 1358.12\ntool_friction_angle_deg = 31.5\n");
  const std::string scene = (scratch.path() / "scene.toml").string();
  writeText(scene, "[soil]\nmaterial_preset = \"sand.toml\"\n");
  const SceneConfig s = loadScene(scene);
  EXPECT_EQ(s.soil.bekker.frictionAngleDeg, 31.5);
  EXPECT_EQ(s.soil.bekker.cohesion, 120.0);
  EXPECT_EQ(s.soil.material.reposeAngleDeg, 26.25);
  EXPECT_EQ(s.particles.dem.particleDensity, 2650.0);
  EXPECT_EQ(s.particles.hybrid.solidFraction, 0.5125);
  EXPECT_EQ(s.soil.material.looseDensity, 1358.12);
  EXPECT_EQ(s.terrain.density, 1358.12);
  EXPECT_EQ(s.soil.excavation.toolFrictionAngleDeg, 31.5);
  writeText(scene,
            "[terrain]\ndensity = 1500\n[soil]\nmaterial_preset = \"sand.toml\"\n[soil.bekker]\n"
            "cohesion = 0\n[particles]\ndensity = 2600\n");
  const SceneConfig o = loadScene(scene);
  EXPECT_EQ(o.terrain.density, 1500.0);
  EXPECT_EQ(o.soil.bekker.cohesion, 0.0);
  EXPECT_EQ(o.particles.dem.particleDensity, 2600.0);
  EXPECT_EQ(o.soil.bekker.frictionAngleDeg, 31.5);
}

TEST(SceneLoader, BuiltinDefaultIsTheAssetFile) {
  EXPECT_EQ(std::string(defaultSceneText()), readText(kScenesDir + "/default.toml"));
  EXPECT_EQ(std::string(builtinPushReplay()), readText(kSourceDir + "/assets/replays/push.keys"));
}

TEST(SceneLoader, DefaultSceneRestatesTheStructDefaults) {
  const SceneConfig s = defaultScene();
  expectSameSettings(s, SceneConfig{});
  EXPECT_EQ(s.name, "default");
  EXPECT_EQ(s.sourcePath, kBuiltinSceneName);
  EXPECT_EQ(s.replayPath, kBuiltinPushReplayPath);
  // The built-in scene's replay is the compiled-in push, event for event the asset file's.
  const Replay builtin = Replay::load(s.replayPath);
  const Replay file = Replay::load(kSourceDir + "/assets/replays/push.keys");
  ASSERT_EQ(builtin.events().size(), file.events().size());
  ASSERT_GT(file.events().size(), 0u);
  for (std::size_t k = 0; k < file.events().size(); ++k) {
    EXPECT_EQ(builtin.events()[k].time, file.events()[k].time);
    EXPECT_EQ(builtin.events()[k].key, file.events()[k].key);
    EXPECT_EQ(builtin.events()[k].down, file.events()[k].down);
  }
  // The same file loaded from disk resolves its replay to the asset on disk.
  const SceneConfig onDisk = loadScene(kScenesDir + "/default.toml");
  expectSameSettings(onDisk, s);
  EXPECT_EQ(fs::path(onDisk.replayPath),
            fs::path(kSourceDir + "/assets/replays/push.keys").lexically_normal());
}

TEST(SceneLoader, EveryKeyReachesItsField) {
  struct Row {
    const char* key;
    const char* value;
    std::function<bool(const SceneConfig&)> holds;
  };
  const std::string pushKeys =
      (fs::path(kSourceDir) / "assets/replays/push.keys").lexically_normal().string();
  const std::vector<Row> rows = {
      {"name", "\"quarry\"", [](const SceneConfig& s) { return s.name == "quarry"; }},
      {"replay", "\"../replays/push.keys\"", [&](const SceneConfig& s) { return s.replayPath == pushKeys; }},
      {"simulation.step", "0.01", [](const SceneConfig& s) { return s.sim.step == 0.01; }},
      {"simulation.max_vehicle_substep", "0.002",
       [](const SceneConfig& s) { return s.sim.maxVehicleSubstep == 0.002; }},
      {"simulation.duration", "7", [](const SceneConfig& s) { return s.sim.duration == 7.0; }},
      {"simulation.fidelity", "\"hybrid\"",
       [](const SceneConfig& s) { return s.sim.fidelity == Fidelity::Hybrid; }},
      {"terrain.size_x", "30.0", [](const SceneConfig& s) { return s.terrain.sizeX == 30.0; }},
      {"terrain.size_y", "24.0", [](const SceneConfig& s) { return s.terrain.sizeY == 24.0; }},
      {"terrain.cell_size", "0.2", [](const SceneConfig& s) { return s.terrain.cellSize == 0.2; }},
      {"terrain.origin_x", "-12.0", [](const SceneConfig& s) { return s.terrain.originX == -12.0; }},
      {"terrain.origin_y", "-9.0", [](const SceneConfig& s) { return s.terrain.originY == -9.0; }},
      {"terrain.surface", "\"bank\"",
       [](const SceneConfig& s) { return s.terrain.surface == SurfaceKind::Bank; }},
      {"terrain.base_height", "1.5", [](const SceneConfig& s) { return s.terrain.baseHeight == 1.5; }},
      {"terrain.slope_x_deg", "10.0", [](const SceneConfig& s) { return s.terrain.slopeXDeg == 10.0; }},
      {"terrain.slope_y_deg", "-5.0", [](const SceneConfig& s) { return s.terrain.slopeYDeg == -5.0; }},
      {"terrain.heightmap", "\"maps/h.png\"",
       [](const SceneConfig& s) {
         return fs::path(s.terrain.heightmapPath) == fs::path(kScenesDir) / "maps/h.png";
       }},
      {"terrain.heightmap_min", "-1.0", [](const SceneConfig& s) { return s.terrain.heightmapMin == -1.0; }},
      {"terrain.surface_file", "\"prev/final.asc\"",
       [](const SceneConfig& s) {
         return fs::path(s.terrain.surfaceFilePath) == fs::path(kScenesDir) / "prev/final.asc";
       }},
      {"terrain.heightmap_max", "3.0", [](const SceneConfig& s) { return s.terrain.heightmapMax == 3.0; }},
      {"terrain.bank_x", "4.0", [](const SceneConfig& s) { return s.terrain.bankX == 4.0; }},
      {"terrain.bank_height", "2.5", [](const SceneConfig& s) { return s.terrain.bankHeight == 2.5; }},
      {"terrain.bank_angle_deg", "45.0", [](const SceneConfig& s) { return s.terrain.bankAngleDeg == 45.0; }},
      {"terrain.soil_depth", "3.0", [](const SceneConfig& s) { return s.terrain.soilDepth == 3.0; }},
      {"terrain.density", "1900.0", [](const SceneConfig& s) { return s.terrain.density == 1900.0; }},
      {"soil.material_preset", "\"../materials/thesis-sand.toml\"",
       [](const SceneConfig& s) { return s.particles.hybrid.solidFraction > 0.0; }},
      {"soil.avalanche_fraction", "0.1",
       [](const SceneConfig& s) { return s.soil.avalancheFraction == 0.1; }},
      {"soil.material.loose_density", "1700.0",
       [](const SceneConfig& s) { return s.soil.material.looseDensity == 1700.0; }},
      {"soil.material.max_density", "2200.0",
       [](const SceneConfig& s) { return s.soil.material.maxDensity == 2200.0; }},
      {"soil.material.young_modulus", "5e7",
       [](const SceneConfig& s) { return s.soil.material.youngModulus == 5e7; }},
      {"soil.material.poisson_ratio", "0.3",
       [](const SceneConfig& s) { return s.soil.material.poissonRatio == 0.3; }},
      {"soil.material.friction", "0.7",
       [](const SceneConfig& s) { return s.soil.material.frictionCoefficient == 0.7; }},
      {"soil.material.repose_angle_deg", "35.0",
       [](const SceneConfig& s) { return s.soil.material.reposeAngleDeg == 35.0; }},
      {"soil.bekker.n", "0.9", [](const SceneConfig& s) { return s.soil.bekker.n == 0.9; }},
      {"soil.bekker.kc", "2e3", [](const SceneConfig& s) { return s.soil.bekker.kc == 2e3; }},
      {"soil.bekker.kphi", "8e5", [](const SceneConfig& s) { return s.soil.bekker.kphi == 8e5; }},
      {"soil.bekker.cohesion", "500.0", [](const SceneConfig& s) { return s.soil.bekker.cohesion == 500.0; }},
      {"soil.bekker.friction_angle_deg", "31.0",
       [](const SceneConfig& s) { return s.soil.bekker.frictionAngleDeg == 31.0; }},
      {"soil.bekker.shear_modulus_k", "0.025",
       [](const SceneConfig& s) { return s.soil.bekker.shearModulusK == 0.025; }},
      {"soil.bekker.elastic_stiffness", "2e8",
       [](const SceneConfig& s) { return s.soil.bekker.elasticStiffness == 2e8; }},
      {"soil.bekker.damping", "1e4", [](const SceneConfig& s) { return s.soil.bekker.damping == 1e4; }},
      {"soil.excavation.margin_cells", "1.0",
       [](const SceneConfig& s) { return s.soil.excavation.marginCells == 1.0; }},
      {"soil.excavation.tool_friction_angle_deg", "22.0",
       [](const SceneConfig& s) { return s.soil.excavation.toolFrictionAngleDeg == 22.0; }},
      {"soil.excavation.passive_failure", "\"least\"",
       [](const SceneConfig& s) { return s.soil.excavation.passiveFailure == soil::PassiveFailure::Least; }},
      {"soil.excavation.push_speed_eps", "0.1",
       [](const SceneConfig& s) { return s.soil.excavation.pushSpeedEps == 0.1; }},
      {"particles.radius", "0.04",
       [](const SceneConfig& s) { return s.particles.hybrid.particleRadius == 0.04; }},
      {"particles.solid_fraction", "0.55",
       [](const SceneConfig& s) { return s.particles.hybrid.solidFraction == 0.55; }},
      {"particles.density", "1700",
       [](const SceneConfig& s) { return s.particles.dem.particleDensity == 1700.0; }},
      {"particles.young_modulus", "1e8",
       [](const SceneConfig& s) { return s.particles.dem.particle.youngModulus == 1e8; }},
      {"particles.poisson_ratio", "0.3",
       [](const SceneConfig& s) { return s.particles.dem.particle.poissonRatio == 0.3; }},
      {"particles.boundary_young_modulus", "2e8",
       [](const SceneConfig& s) { return s.particles.dem.boundary.youngModulus == 2e8; }},
      {"particles.boundary_poisson_ratio", "0.25",
       [](const SceneConfig& s) { return s.particles.dem.boundary.poissonRatio == 0.25; }},
      {"particles.friction", "0.5", [](const SceneConfig& s) { return s.particles.dem.friction == 0.5; }},
      {"particles.rolling_resistance", "0.3",
       [](const SceneConfig& s) { return s.particles.dem.rollingResistance == 0.3; }},
      {"particles.damping", "3", [](const SceneConfig& s) { return s.particles.dem.damping == 3.0; }},
      {"particles.restitution", "0.6",
       [](const SceneConfig& s) { return s.particles.restitution == 0.6 && s.particles.dem.substeps == 36; }},
      {"particles.iterations", "25", [](const SceneConfig& s) { return s.particles.dem.iterations == 25; }},
      {"particles.residual_tolerance", "1e-4",
       [](const SceneConfig& s) { return s.particles.dem.residualTolerance == 1e-4; }},
      {"particles.warm_start", "false", [](const SceneConfig& s) { return !s.particles.dem.warmStart; }},
      {"particles.sweep_order", "\"descending\"",
       [](const SceneConfig& s) { return s.particles.dem.sweepOrder == soil::DemSweepOrder::Descending; }},
      {"particles.twisting_friction", "true",
       [](const SceneConfig& s) { return s.particles.dem.twistingFriction; }},
      {"particles.skin", "2e-3", [](const SceneConfig& s) { return s.particles.dem.skin == 2e-3; }},
      {"particles.cap", "500", [](const SceneConfig& s) { return s.particles.hybrid.particleCap == 500; }},
      {"particles.budget_ms", "12.5",
       [](const SceneConfig& s) { return s.particles.hybrid.budgetMs == 12.5; }},
      {"particles.budget_particle_us", "0.4",
       [](const SceneConfig& s) { return s.particles.hybrid.budgetParticleUs == 0.4; }},
      {"particles.budget_contact_sweep_us", "0.03",
       [](const SceneConfig& s) { return s.particles.hybrid.budgetContactSweepUs == 0.03; }},
      {"particles.settle_speed", "0.02",
       [](const SceneConfig& s) { return s.particles.hybrid.settleSpeed == 0.02; }},
      {"particles.settle_time", "1.5",
       [](const SceneConfig& s) { return s.particles.hybrid.settleTime == 1.5; }},
      {"particles.tool_margin", "0.3",
       [](const SceneConfig& s) { return s.particles.hybrid.toolMargin == 0.3; }},
      {"soil.excavation.cascade_reach_blade_heights", "3",
       [](const SceneConfig& s) { return s.soil.excavation.cascadeReachBladeHeights == 3.0; }},
      {"vehicle.enabled", "false", [](const SceneConfig& s) { return !s.dozer.has_value(); }},
      {"vehicle.chassis_mass", "14000.0",
       [](const SceneConfig& s) { return s.dozer->chassisMass == 14000.0; }},
      {"vehicle.track_mass", "1700.0", [](const SceneConfig& s) { return s.dozer->trackMass == 1700.0; }},
      {"vehicle.blade_mass", "1300.0", [](const SceneConfig& s) { return s.dozer->bladeMass == 1300.0; }},
      {"vehicle.chassis_size", "[3.0, 1.6, 1.2]",
       [](const SceneConfig& s) { return s.dozer->chassisHalfExtents == Eigen::Vector3d(1.5, 0.8, 0.6); }},
      {"vehicle.chassis_height", "1.2", [](const SceneConfig& s) { return s.dozer->chassisHeight == 1.2; }},
      {"vehicle.com_forward_offset", "0.2",
       [](const SceneConfig& s) { return s.dozer->comForwardOffset == 0.2; }},
      {"vehicle.track_length", "2.5", [](const SceneConfig& s) { return s.dozer->trackLength == 2.5; }},
      {"vehicle.track_width", "0.6", [](const SceneConfig& s) { return s.dozer->trackWidth == 0.6; }},
      {"vehicle.track_height", "0.8", [](const SceneConfig& s) { return s.dozer->trackHeight == 0.8; }},
      {"vehicle.track_gauge", "2.0", [](const SceneConfig& s) { return s.dozer->trackGauge == 2.0; }},
      {"vehicle.blade_width", "3.0", [](const SceneConfig& s) { return s.dozer->bladeWidth == 3.0; }},
      {"vehicle.blade_height", "1.1", [](const SceneConfig& s) { return s.dozer->bladeHeight == 1.1; }},
      {"vehicle.blade_thickness", "0.25",
       [](const SceneConfig& s) { return s.dozer->bladeThickness == 0.25; }},
      {"vehicle.blade_forward_offset", "2.4",
       [](const SceneConfig& s) { return s.dozer->bladeForwardOffset == 2.4; }},
      {"vehicle.arm_pivot_forward_offset", "0.2",
       [](const SceneConfig& s) { return s.dozer->armPivotForwardOffset == 0.2; }},
      {"vehicle.arm_pivot_height", "0.5",
       [](const SceneConfig& s) { return s.dozer->armPivotHeight == 0.5; }},
      {"vehicle.blade_min_height", "-0.5",
       [](const SceneConfig& s) { return s.dozer->bladeMinHeight == -0.5; }},
      {"vehicle.blade_max_height", "1.2",
       [](const SceneConfig& s) { return s.dozer->bladeMaxHeight == 1.2; }},
      {"vehicle.blade_lift_speed", "0.3",
       [](const SceneConfig& s) { return s.dozer->bladeLiftSpeed == 0.3; }},
      {"vehicle.blade_lift_accel", "2.0",
       [](const SceneConfig& s) { return s.dozer->bladeLiftAccel == 2.0; }},
      {"vehicle.blade_lift_max_torque", "5e5",
       [](const SceneConfig& s) { return s.dozer->bladeLiftMaxTorque == 5e5; }},
      {"vehicle.max_speed", "2.5", [](const SceneConfig& s) { return s.dozer->maxBeltSpeed == 2.5; }},
      {"vehicle.max_reverse_speed", "3.0",
       [](const SceneConfig& s) { return s.dozer->maxReverseSpeed == 3.0; }},
      {"vehicle.engine_power", "150e3", [](const SceneConfig& s) { return s.dozer->enginePower == 150e3; }},
      {"vehicle.max_tractive_force", "180e3",
       [](const SceneConfig& s) { return s.dozer->maxTractiveForce == 180e3; }},
      {"vehicle.belt_inertia_mass", "1200.0",
       [](const SceneConfig& s) { return s.dozer->beltInertiaMass == 1200.0; }},
      {"vehicle.throttle_rate", "0.5", [](const SceneConfig& s) { return s.dozer->throttleRate == 0.5; }},
      {"vehicle.steer_rate", "1.5", [](const SceneConfig& s) { return s.dozer->steerRate == 1.5; }},
      {"vehicle.steer_ratio", "0.8", [](const SceneConfig& s) { return s.dozer->steerRatio == 0.8; }},
      {"vehicle.position", "[1.0, 2.0]",
       [](const SceneConfig& s) { return s.dozer->startPosition == Eigen::Vector3d(1.0, 2.0, 0.0); }},
      {"vehicle.heading_deg", "90.0", [](const SceneConfig& s) { return s.dozer->startHeadingDeg == 90.0; }},
      {"camera.mode", "\"fixed\"", [](const SceneConfig& s) { return s.camera.mode == CameraMode::Fixed; }},
      {"camera.position", "[1.0, 2.0, 3.0]",
       [](const SceneConfig& s) { return s.camera.position == Eigen::Vector3d(1, 2, 3); }},
      {"camera.target", "[4.0, 5.0, 6.0]",
       [](const SceneConfig& s) { return s.camera.target == Eigen::Vector3d(4, 5, 6); }},
      {"camera.follow_distance", "10.0",
       [](const SceneConfig& s) { return s.camera.followDistance == 10.0; }},
      {"camera.follow_height", "5.0", [](const SceneConfig& s) { return s.camera.followHeight == 5.0; }},
      {"camera.fov_deg", "60.0", [](const SceneConfig& s) { return s.camera.fovDeg == 60.0; }},
      {"output.width", "640", [](const SceneConfig& s) { return s.output.width == 640; }},
      {"output.height", "480", [](const SceneConfig& s) { return s.output.height == 480; }},
      {"output.fps", "24.0", [](const SceneConfig& s) { return s.output.fps == 24.0; }},
  };
  std::set<std::string> tested;
  for (const Row& r : rows) {
    SCOPED_TRACE(r.key);
    const SceneConfig s = parseScene(setKey(r.key, r.value), kScenesDir + "/keys.toml");
    EXPECT_TRUE(r.holds(s));
    tested.insert(r.key);
  }
  // Every key the loader accepts is tested here, and nothing else.
  const std::vector<std::string> keys = sceneKeys();
  EXPECT_EQ(std::set<std::string>(keys.begin(), keys.end()), tested);
  EXPECT_EQ(std::set<std::string>(keys.begin(), keys.end()).size(), keys.size()) << "duplicate keys";
}

TEST(SceneLoader, DocsDescribeEveryKeyInItsTable) {
  const std::string doc = readText(kSourceDir + "/docs/scene-format.md");
  ASSERT_FALSE(doc.empty());
  for (const std::string& key : sceneKeys()) {
    SCOPED_TRACE(key);
    const std::size_t dot = key.rfind('.');
    const std::string heading = dot == std::string::npos ? "## Top level" : "## [" + key.substr(0, dot) + "]";
    const std::string leaf = dot == std::string::npos ? key : key.substr(dot + 1);
    const std::size_t start = doc.find("\n" + heading + "\n");
    ASSERT_NE(start, std::string::npos) << "no section " << heading;
    const std::size_t end = doc.find("\n## ", start + 1);
    const std::string section = doc.substr(start, end == std::string::npos ? std::string::npos : end - start);
    EXPECT_NE(section.find("| `" + leaf + "` |"), std::string::npos) << "no row for " << leaf;
  }
}

TEST(SceneLoader, DocsExampleIsAValidScene) {
  const std::string doc = readText(kSourceDir + "/docs/scene-format.md");
  const std::size_t start = doc.find("```toml\n");
  ASSERT_NE(start, std::string::npos);
  const std::size_t end = doc.find("```", start + 8);
  ASSERT_NE(end, std::string::npos);
  const SceneConfig s = parseScene(doc.substr(start + 8, end - start - 8), kScenesDir + "/example.toml");
  EXPECT_EQ(s.name, "slope-push");
  EXPECT_EQ(s.terrain.surface, SurfaceKind::Sloped);
  EXPECT_EQ(s.camera.mode, CameraMode::Fixed);
  EXPECT_EQ(s.output.width, 960);
  const soil::HeightGrid g = buildGrid(s);
  EXPECT_EQ(g.nx(), 300);
  EXPECT_EQ(g.ny(), 160);
}

TEST(SceneLoader, AssetScenesLoadAndBuild) {
  for (const char* name : {"default", "slope", "heightmap", "bank", "softsoil"}) {
    SCOPED_TRACE(name);
    const SceneConfig s = loadScene(kScenesDir + "/" + name + ".toml");
    EXPECT_EQ(s.name, name);
    ASSERT_FALSE(s.replayPath.empty());
    EXPECT_GT(Replay::load(s.replayPath).events().size(), 0u);
    const soil::HeightGrid g = buildGrid(s);
    EXPECT_EQ(g.nx(), std::lround(s.terrain.sizeX / s.terrain.cellSize));
    EXPECT_EQ(g.ny(), std::lround(s.terrain.sizeY / s.terrain.cellSize));
    // Soil depth everywhere is soil_depth: mass = rho * depth * area.
    const double area = g.nx() * g.ny() * g.cellArea();
    EXPECT_NEAR(g.totalMass(), s.terrain.density * s.terrain.soilDepth * area,
                1e-9 * s.terrain.density * s.terrain.soilDepth * area);
  }
}

TEST(TerrainBuilder, FlatGridHeightsBedrockAndDensity) {
  const SceneConfig s = parseScene(
      "[terrain]\nsize_x = 4.0\nsize_y = 3.0\ncell_size = 0.25\norigin_x = -1.0\norigin_y = -1.5\n"
      "base_height = 0.7\nsoil_depth = 1.2\ndensity = 1900.0\n[vehicle]\nenabled = false\n",
      "flat.toml");
  const soil::HeightGrid g = buildGrid(s);
  ASSERT_EQ(g.nx(), 16);
  ASSERT_EQ(g.ny(), 12);
  EXPECT_EQ(g.spec().x0, -1.0);
  EXPECT_EQ(g.spec().y0, -1.5);
  for (int j = 0; j < g.ny(); ++j)
    for (int i = 0; i < g.nx(); ++i) {
      EXPECT_NEAR(g.height(i, j), 0.7, 1e-12);
      EXPECT_NEAR(g.bedrock(i, j), 0.7 - 1.2, 1e-12);
      EXPECT_EQ(g.density(i, j), 1900.0);
    }
  EXPECT_NEAR(g.totalMass(), 1900.0 * 1.2 * 4.0 * 3.0, 1e-9);
}

TEST(TerrainBuilder, FifteenDegreeSlopeHasGradientTan15) {
  const SceneConfig s = loadScene(kScenesDir + "/slope.toml");
  ASSERT_EQ(s.terrain.surface, SurfaceKind::Sloped);
  ASSERT_EQ(s.terrain.slopeXDeg, 15.0);
  const soil::HeightGrid g = buildGrid(s);
  const double tan15 = std::tan(15.0 * kPi / 180.0);
  double worst = 0.0;
  for (int j = 0; j < g.ny(); j += 7)
    for (int i = 0; i + 1 < g.nx(); ++i) {
      const double dzdx = (g.height(i + 1, j) - g.height(i, j)) / g.dx();
      worst = std::max(worst, std::fabs(dzdx - tan15));
      const Eigen::Vector2d c = g.cellCenter(i, j);
      EXPECT_NEAR(g.height(i, j), tan15 * c.x(), 1e-9);  // through base_height 0 at the origin
      EXPECT_NEAR(g.bedrock(i, j), g.height(i, j) - 2.0, 1e-9);
    }
  EXPECT_LT(worst, 1e-9) << "dz/dx deviates from tan 15 deg = " << tan15;
}

TEST(TerrainBuilder, TwoAxisSlopePassesThroughBaseHeightAtTheOrigin) {
  const SceneConfig s = parseScene(
      "[terrain]\nsurface = \"sloped\"\nsize_x = 6.0\nsize_y = 6.0\ncell_size = 0.5\norigin_x = -3.0\n"
      "origin_y = -3.0\nbase_height = 2.0\nslope_x_deg = 10.0\nslope_y_deg = -20.0\n"
      "[vehicle]\nenabled = false\n",
      "slope2.toml");
  const soil::HeightGrid g = buildGrid(s);
  const double tx = std::tan(10.0 * kPi / 180.0), ty = std::tan(-20.0 * kPi / 180.0);
  for (int j = 0; j < g.ny(); ++j)
    for (int i = 0; i < g.nx(); ++i) {
      const Eigen::Vector2d c = g.cellCenter(i, j);
      EXPECT_NEAR(g.height(i, j), 2.0 + tx * c.x() + ty * c.y(), 1e-12);
    }
  EXPECT_NEAR(g.surfaceHeightAt(0.0, 0.0), 2.0, 1e-12);
}

TEST(TerrainBuilder, BankIsFlatThenAFaceThenAPlateau) {
  const SceneConfig s = loadScene(kScenesDir + "/bank.toml");
  ASSERT_EQ(s.terrain.surface, SurfaceKind::Bank);
  const soil::HeightGrid g = buildGrid(s);
  const double t30 = std::tan(s.terrain.bankAngleDeg * kPi / 180.0);
  const double toe = s.terrain.bankX, top = toe + s.terrain.bankHeight / t30;
  int onFace = 0;
  for (int i = 0; i < g.nx(); ++i) {
    const double x = g.cellCenter(i, 5).x();
    const double z = g.height(i, 5);
    if (x <= toe)
      EXPECT_NEAR(z, 0.0, 1e-12) << x;
    else if (x >= top)
      EXPECT_NEAR(z, 1.5, 1e-12) << x;
    else {
      EXPECT_NEAR(z, (x - toe) * t30, 1e-12) << x;
      ++onFace;
    }
  }
  EXPECT_EQ(onFace, 26);  // the face is 1.5 / tan 30 = 2.598 m long: 26 cell centres at 0.1 m
}

TEST(Heightmap, Decodes16BitAnd8BitGrey) {
  const std::vector<unsigned> s16 = {0, 65535, 32768, 1000, 20000, 65534};
  const Heightmap h16 = decodeHeightmap(makePng(3, 2, 16, 1, s16), "a16.png");
  EXPECT_EQ(h16.bitDepth, 16);
  ASSERT_EQ(h16.width, 3);
  ASSERT_EQ(h16.height, 2);
  for (int k = 0; k < 6; ++k) EXPECT_EQ(h16.values[k], s16[k] / 65535.0);
  const std::vector<unsigned> s8 = {0, 255, 128, 17};
  const Heightmap h8 = decodeHeightmap(makePng(2, 2, 8, 1, s8), "a8.png");
  EXPECT_EQ(h8.bitDepth, 8);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(h8.values[k], s8[k] / 255.0);
}

TEST(Heightmap, RefusesColourAndNonPng) {
  const std::vector<unsigned> rgb(2 * 2 * 3, 100);
  try {
    decodeHeightmap(makePng(2, 2, 8, 3, rgb), "rgb.png");
    FAIL() << "an RGB heightmap was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("3 colour channels"), std::string::npos) << e.what();
  }
  const std::string jpeg = "\xff\xd8\xff\xe0 not really";
  try {
    decodeHeightmap(std::vector<unsigned char>(jpeg.begin(), jpeg.end()), "photo.png");
    FAIL() << "a JPEG was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("photo.png: not a PNG file (it is a JPEG)"), std::string::npos)
        << e.what();
  }
}

TEST(Heightmap, CommittedHillIsTheDocumentedGaussian) {
  const Heightmap h = loadHeightmap(kSourceDir + "/assets/heightmaps/hill.png");
  ASSERT_EQ(h.width, 64);
  ASSERT_EQ(h.height, 64);
  EXPECT_EQ(h.bitDepth, 16);
  double worst = 0.0;
  for (int py = 0; py < 64; ++py)
    for (int px = 0; px < 64; ++px) {
      const double r2 = (px - 31.5) * (px - 31.5) + (py - 31.5) * (py - 31.5);
      worst = std::max(worst, std::fabs(h.at(px, py) - std::exp(-r2 / (2.0 * 12.0 * 12.0))));
    }
  EXPECT_LE(worst, 0.5 / 65535.0 + 1e-12);  // 16-bit rounding only
}

// One pixel per cell: each cell centre is a pixel centre, so heights are the pixels exactly;
// the image's top row is the grid's +y edge.
TEST(TerrainBuilder, HeightmapOnePixelPerCellMapsRowsToY) {
  TempDir dir;
  const int w = 5, h = 4;
  std::vector<unsigned> px(w * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) px[y * w + x] = static_cast<unsigned>(1000 * x + 7000 * y);
  writeBytes(dir.path() / "map.png", makePng(w, h, 16, 1, px));
  writeText(dir.path() / "scene.toml",
            "[terrain]\nsurface = \"heightmap\"\nheightmap = \"map.png\"\nheightmap_min = -1.0\n"
            "heightmap_max = 4.0\nsize_x = 2.5\nsize_y = 2.0\ncell_size = 0.5\nsoil_depth = 1.5\n"
            "[vehicle]\nenabled = false\n");
  const SceneConfig s = loadScene((dir.path() / "scene.toml").string());
  EXPECT_EQ(fs::path(s.terrain.heightmapPath), dir.path() / "map.png");
  const soil::HeightGrid g = buildGrid(s);
  ASSERT_EQ(g.nx(), w);
  ASSERT_EQ(g.ny(), h);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const int row = h - 1 - j;  // grid row j = 0 is the image's bottom row
      const double expected = -1.0 + 5.0 * px[row * w + i] / 65535.0;
      EXPECT_NEAR(g.height(i, j), expected, 1e-12) << i << "," << j;
      EXPECT_NEAR(g.bedrock(i, j), expected - 1.5, 1e-12);
    }
}

// A ramp image (linear in x and y) is reproduced exactly by bilinear resampling anywhere inside
// its pixel centres, and held at the border value in the outer half pixel.
TEST(TerrainBuilder, HeightmapResamplesBilinearly) {
  const int w = 4, h = 3;
  std::vector<unsigned> px(w * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) px[y * w + x] = static_cast<unsigned>(60 * x + 10 * y);
  const Heightmap map = decodeHeightmap(makePng(w, h, 8, 1, px), "ramp.png");
  TerrainSettings t;
  t.surface = SurfaceKind::Heightmap;
  t.sizeX = 8.0;
  t.sizeY = 6.0;
  t.cellSize = 0.25;
  t.originX = 1.0;
  t.originY = -2.0;
  t.heightmapMin = 0.0;
  t.heightmapMax = 255.0;  // heights in grey levels
  const soil::GridSpec spec = gridSpec(t);
  ASSERT_EQ(spec.nx, 32);
  ASSERT_EQ(spec.ny, 24);
  const std::vector<double> z = resampleHeightmap(map, t, spec);
  for (int j = 0; j < spec.ny; ++j)
    for (int i = 0; i < spec.nx; ++i) {
      const double x = spec.x0 + (i + 0.5) * spec.dx, y = spec.y0 + (j + 0.5) * spec.dx;
      const double u = std::clamp((x - t.originX) / t.sizeX * w - 0.5, 0.0, w - 1.0);
      const double v = std::clamp((t.originY + t.sizeY - y) / t.sizeY * h - 0.5, 0.0, h - 1.0);
      EXPECT_NEAR(z[j * spec.nx + i], 60.0 * u + 10.0 * v, 1e-9) << i << "," << j;
    }
}

TEST(SceneLoader, VehicleDisabledMeansNoDozer) {
  const SceneConfig s = parseScene("[vehicle]\nenabled = false\nposition = [500.0, 0.0]\n", "novehicle.toml");
  EXPECT_FALSE(s.dozer.has_value());
}

TEST(SceneLoader, PathsResolveAgainstTheSceneFolder) {
  TempDir dir;
  fs::create_directories(dir.path() / "scenes");
  fs::create_directories(dir.path() / "replays");
  writeText(dir.path() / "replays" / "r.keys", "0.5 W down\n");
  writeText(dir.path() / "scenes" / "s.toml", "replay = \"../replays/r.keys\"\n");
  const SceneConfig s = loadScene((dir.path() / "scenes" / "s.toml").string());
  EXPECT_EQ(fs::path(s.replayPath), dir.path() / "replays" / "r.keys");
  EXPECT_EQ(Replay::load(s.replayPath).events().size(), 1u);
}

TEST(SceneLoader, IntegersAreAcceptedWhereNumbersAreExpected) {
  const SceneConfig s =
      parseScene("[terrain]\nsize_x = 12\nsize_y = 8\n[vehicle]\nenabled = false\n", "ints.toml");
  EXPECT_EQ(s.terrain.sizeX, 12.0);
  EXPECT_EQ(s.terrain.sizeY, 8.0);
}

namespace {

/// "1/30" or "0.2" (a leading number; what follows it is a comment).
double docNumber(const std::string& cell) {
  std::istringstream s(cell);
  double a = 0.0;
  s >> a;
  if (s.peek() == '/') {
    double b = 1.0;
    s.get();
    s >> b;
    return a / b;
  }
  return a;
}

std::vector<std::string> tableCells(const std::string& row) {
  std::vector<std::string> cells;
  std::size_t pos = row.find('|');
  while (pos != std::string::npos) {
    const std::size_t next = row.find('|', pos + 1);
    if (next == std::string::npos) break;
    std::string c = row.substr(pos + 1, next - pos - 1);
    c.erase(0, c.find_first_not_of(" `"));
    c.erase(c.find_last_not_of(" `") + 1);
    cells.push_back(c);
    pos = next;
  }
  return cells;
}

}  // namespace

// The preset table in docs/scene-format.md is what a scene naming the preset gets: mode, step,
// vehicle substep, PGS sweeps, particle radius (as used: 0 is half the cell) and cell size.
TEST(SceneLoader, PresetsSetTheDocumentedKnobs) {
  const std::string doc = readText(kSourceDir + "/docs/scene-format.md");
  const std::size_t start = doc.find("\n### Fidelity presets\n");
  ASSERT_NE(start, std::string::npos);
  std::istringstream lines(doc.substr(start, doc.find("\n## ", start + 1) - start));
  std::set<std::string> seen;
  for (std::string line; std::getline(lines, line);) {
    const std::vector<std::string> c = tableCells(line);
    if (c.size() != 7 || !presetNamed(c[0])) continue;
    SCOPED_TRACE(c[0]);
    seen.insert(c[0]);
    const SceneConfig s = parseScene("[simulation]\nfidelity = \"" + c[0] + "\"\n", "preset.toml");
    EXPECT_EQ(s.sim.preset, *presetNamed(c[0]));
    EXPECT_EQ(s.sim.fidelity, c[1] == "hybrid" ? Fidelity::Hybrid : Fidelity::Grid);
    EXPECT_DOUBLE_EQ(s.sim.step, docNumber(c[2]));
    EXPECT_DOUBLE_EQ(s.sim.maxVehicleSubstep, docNumber(c[3]));
    EXPECT_EQ(s.particles.dem.iterations, static_cast<int>(docNumber(c[4])));
    const double radius = s.particles.hybrid.particleRadius > 0.0 ? s.particles.hybrid.particleRadius
                                                                  : 0.5 * s.terrain.cellSize;
    EXPECT_DOUBLE_EQ(radius, docNumber(c[5]));
    EXPECT_DOUBLE_EQ(s.terrain.cellSize, docNumber(c[6]));
    // The same preset applied after loading (the command line's --fidelity) sets the same knobs.
    SceneConfig later = parseScene("", "plain.toml");
    applyPreset(later, *presetNamed(c[0]));
    EXPECT_EQ(later.sim.fidelity, s.sim.fidelity);
    EXPECT_EQ(later.sim.step, s.sim.step);
    EXPECT_EQ(later.sim.maxVehicleSubstep, s.sim.maxVehicleSubstep);
    EXPECT_EQ(later.particles.dem.iterations, s.particles.dem.iterations);
    EXPECT_EQ(later.particles.hybrid.particleRadius, s.particles.hybrid.particleRadius);
    EXPECT_EQ(later.terrain.cellSize, s.terrain.cellSize);
  }
  EXPECT_EQ(seen, (std::set<std::string>{"grid", "fast", "balanced", "accurate"}));
}

// "hybrid" is balanced; "grid" and balanced keep the knobs scenes had before the presets (the
// struct defaults), so older scenes and the regression goldens run as they did.
TEST(SceneLoader, HybridIsBalancedAndBothKeepTheOldKnobs) {
  const SceneConfig hybrid = parseScene("[simulation]\nfidelity = \"hybrid\"\n", "h.toml");
  const SceneConfig balanced = parseScene("[simulation]\nfidelity = \"balanced\"\n", "b.toml");
  EXPECT_EQ(hybrid.sim.preset, Preset::Balanced);
  EXPECT_EQ(hybrid.sim.fidelity, Fidelity::Hybrid);
  expectSameSettings(hybrid, balanced);
  const SceneConfig defaults;
  SceneConfig grid = parseScene("[simulation]\nfidelity = \"grid\"\n", "g.toml");
  expectSameSettings(grid, defaults);
  EXPECT_EQ(grid.particles.dem.iterations, defaults.particles.dem.iterations);
  EXPECT_EQ(grid.particles.hybrid.particleRadius, defaults.particles.hybrid.particleRadius);
  grid.sim.fidelity = Fidelity::Hybrid;
  expectSameSettings(grid, balanced);
}

// A knob the scene sets wins over its preset, whether the key comes before or after the
// preset's, and survives a preset applied later; the knobs it leaves out follow the preset.
TEST(SceneLoader, ExplicitKnobsWinOverThePresetInAnyOrder) {
  const std::string knobs = "[terrain]\ncell_size = 0.25\n[particles]\niterations = 7\n";
  const std::string fast = "[simulation]\nfidelity = \"fast\"\n";
  const std::string stepKey = "step = 0.01\n";
  for (const std::string& text :
       {fast + stepKey + knobs, knobs + "[simulation]\n" + stepKey + "fidelity = \"fast\"\n"}) {
    SCOPED_TRACE(text);
    SceneConfig s = parseScene(text, "own.toml");
    const PresetKnobs f = presetKnobs(Preset::Fast);
    EXPECT_EQ(s.sim.preset, Preset::Fast);
    EXPECT_EQ(s.sim.step, 0.01);
    EXPECT_EQ(s.terrain.cellSize, 0.25);
    EXPECT_EQ(s.particles.dem.iterations, 7);
    EXPECT_EQ(s.sim.maxVehicleSubstep, f.maxVehicleSubstep);
    EXPECT_EQ(s.particles.hybrid.particleRadius, f.particleRadius);
    for (Preset p : {Preset::Accurate, Preset::Grid, Preset::Balanced}) {
      SCOPED_TRACE(presetName(p));
      applyPreset(s, p);
      const PresetKnobs k = presetKnobs(p);
      EXPECT_EQ(s.sim.fidelity, k.fidelity);
      EXPECT_EQ(s.sim.step, 0.01);
      EXPECT_EQ(s.terrain.cellSize, 0.25);
      EXPECT_EQ(s.particles.dem.iterations, 7);
      EXPECT_EQ(s.sim.maxVehicleSubstep, k.maxVehicleSubstep);
    }
  }
}

// A preset applied after loading that would make the grid too large or too small is an input
// error naming the option.
TEST(SceneLoader, PresetThatBreaksTheGridIsAnInputError) {
  // 0.26 m across: 3 cells at 0.1 m, 1 at fast's 0.2 m.
  SceneConfig s =
      parseScene("[terrain]\nsize_x = 0.26\nsize_y = 0.26\n[vehicle]\nenabled = false\n", "tiny.toml");
  try {
    applyPreset(s, Preset::Fast);
    FAIL() << "a 1 x 1 grid was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "--fidelity");
    EXPECT_NE(std::string(e.what()).find(
                  "preset 'fast': a terrain of 0.26 x 0.26 m at cell_size 0.2 m has 1 x 1 cells"),
              std::string::npos)
        << e.what();
  }
}

// One material: the spheres are made of the scene's soil unless [particles] says otherwise.
TEST(SceneLoader, ParticlesTakeTheSoilMaterialUnlessTheySetTheirOwn) {
  const SceneConfig s =
      parseScene("[soil.material]\nfriction = 0.6\nyoung_modulus = 5e7\npoisson_ratio = 0.25\n", "soil.toml");
  EXPECT_EQ(s.particles.dem.friction, 0.6);
  EXPECT_EQ(s.particles.dem.particle.youngModulus, 5e7);
  EXPECT_EQ(s.particles.dem.particle.poissonRatio, 0.25);
  const SceneConfig own = parseScene(
      "[soil.material]\nfriction = 0.6\n[particles]\nfriction = 0.4\nyoung_modulus = 9e7\n", "own.toml");
  EXPECT_EQ(own.particles.dem.friction, 0.4);
  EXPECT_EQ(own.particles.dem.particle.youngModulus, 9e7);
  EXPECT_EQ(own.particles.dem.particle.poissonRatio, 0.33);
}

// One definition of each parameter: the loader and the library's validate() refuse the same
// values with the same range, because both read it from the parameter (soil/detail/Parameter.h).
TEST(SceneLoader, LoaderAndValidateShareEachParametersRange) {
  {
    soil::SoilSettings s;
    s.material.reposeAngleDeg = 89.5;
    const std::string problem = soil::validate(s);
    EXPECT_NE(problem.find(soil::params::kReposeAngle.range.describe()), std::string::npos) << problem;
    try {
      parseScene("[soil.material]\nrepose_angle_deg = 89.5\n", "r.toml");
      ADD_FAILURE() << "accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(soil::params::kReposeAngle.range.describe()), std::string::npos);
    }
  }
  {
    vehicle::DozerSettings d;
    d.steerRatio = 2.5;
    EXPECT_NE(vehicle::validate(d).find(vehicle::params::kSteerRatio.range.describe()), std::string::npos);
    try {
      parseScene("[vehicle]\nsteer_ratio = 2.5\n", "v.toml");
      ADD_FAILURE() << "accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(vehicle::params::kSteerRatio.range.describe()), std::string::npos);
    }
  }
  {
    soil::HybridSettings h;
    h.settleSpeed = 0.0;
    EXPECT_NE(soil::validate(h).find("particles.settle_speed"), std::string::npos);
    EXPECT_THROW(parseScene("[particles]\nsettle_speed = 0.0\n", "p.toml"), InputError);
  }
  // A budget, when given, must be positive: 0, a negative or a string is refused at its line.
  for (const char* bad : {"0", "-3", "\"fast\"", "nan"}) {
    try {
      parseScene(std::string("[particles]\ncap = 100\nbudget_ms = ") + bad + "\n", "b.toml");
      ADD_FAILURE() << "accepted budget_ms = " << bad;
    } catch (const InputError& e) {
      EXPECT_EQ(e.line(), 3) << e.what();
      EXPECT_NE(std::string(e.what()).find("budget_ms"), std::string::npos) << e.what();
    }
  }
}

// --set: a key set over the file's reads as if the file held it (the oracle: the same scene
// written with the key in it), a missing table is created, and a bad key or value is refused
// as the file's own would be.
TEST(SceneLoader, SettingsReadAsIfTheFileHeldThem) {
  const std::string text = defaultSceneText();
  const SceneConfig set =
      parseScene(text, kBuiltinSceneName,
                 {"simulation.step=0.005", "soil.bekker.kphi=2e6", "simulation.fidelity=balanced"});
  std::string edited = text;
  const std::string fidelity = "fidelity = \"grid\"";
  edited.replace(edited.find(fidelity), fidelity.size(), "step = 0.005\nfidelity = \"balanced\"\n#");
  edited.replace(edited.find("kphi = 1528.43e3"), 16, "kphi = 2e6");
  const SceneConfig file = parseScene(edited, kBuiltinSceneName);
  EXPECT_EQ(set.sim.step, 0.005);
  EXPECT_EQ(set.sim.step, file.sim.step);
  EXPECT_EQ(set.soil.bekker.kphi, 2e6);
  EXPECT_EQ(set.soil.bekker.kphi, file.soil.bekker.kphi);
  EXPECT_EQ(set.sim.fidelity, Fidelity::Hybrid);
  EXPECT_EQ(set.sim.preset, file.sim.preset);
  // A table the scene lacks is created ([particles] is not in the default scene).
  ASSERT_EQ(text.find("[particles]"), std::string::npos);
  EXPECT_EQ(parseScene(text, kBuiltinSceneName, {"particles.iterations=7"}).particles.dem.iterations, 7);
  const auto refused = [&](const std::string& setting, const std::string& message) {
    try {
      parseScene(text, kBuiltinSceneName, {setting});
      ADD_FAILURE() << setting << " was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
  };
  refused("simulation.stepp=0.01", "did you mean 'step'?");
  refused("simulation.step=-1", "expected a number in [1e-06, 1]");
  refused("simulation.step=fast", "simulation");
  refused("name.x=1", "name is not a table of the scene");
  refused("simulation.step", "expected KEY=VALUE");
  refused("=1", "expected KEY=VALUE");
}

// A wall's material keys reach soil::Wall; the ones a wall leaves out stay unset (inherited).
TEST(SceneLoader, WallMaterialKeysAreOptional) {
  const SceneConfig s = parseScene(
      "[vehicle]\nenabled = false\n"
      "[[particles.wall]]\nkind = \"plane\"\nfriction = 0.3\nrolling_resistance = 0.6\n"
      "young_modulus = 2e8\npoisson_ratio = 0.2\n"
      "[[particles.wall]]\nkind = \"plane\"\nfriction = 0.4\n",
      "walls.toml");
  ASSERT_EQ(s.particles.walls.size(), 2u);
  const soil::Wall& a = s.particles.walls[0];
  const soil::Wall& b = s.particles.walls[1];
  EXPECT_EQ(a.friction, 0.3);
  EXPECT_EQ(a.rollingResistance, 0.6);
  EXPECT_EQ(a.youngModulus, 2e8);
  EXPECT_EQ(a.poissonRatio, 0.2);
  EXPECT_EQ(b.friction, 0.4);
  EXPECT_FALSE(b.rollingResistance || b.youngModulus || b.poissonRatio);
}

// [particles] restitution sets the damping and the substeps that soil::mapRestitution gives at the
// scene's step and particle radius (here cell_size / 2 = 0.05 m), and again when a preset changes
// the step; unset, the damping and the single substep stay.
TEST(SceneLoader, RestitutionIsMappedAtTheScenesStep) {
  SceneConfig s = parseScene("[particles]\nrestitution = 0.6\n", "e.toml");
  const soil::RestitutionMap at60 = soil::mapRestitution(0.6, soil::DemSettings{}, 0.05, 1.0 / 60.0);
  EXPECT_EQ(s.particles.dem.damping, at60.damping);
  EXPECT_EQ(s.particles.dem.substeps, at60.substeps);
  applyPreset(s, Preset::Accurate);  // h = 1/120
  const soil::RestitutionMap at120 = soil::mapRestitution(0.6, soil::DemSettings{}, 0.05, 1.0 / 120.0);
  EXPECT_EQ(s.particles.dem.substeps, at120.substeps);
  EXPECT_EQ(at120.substeps * 2, at60.substeps);
  const SceneConfig plain = parseScene("", "plain.toml");
  EXPECT_EQ(plain.particles.dem.damping, 2.0);
  EXPECT_EQ(plain.particles.dem.substeps, 1);
}
