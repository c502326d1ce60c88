#pragma once
// A scene: everything a run reads, gathered from the scene TOML (or the built-in default) and the
// command line. See docs/scene-format.md for every key, its unit and its default.
#include <Eigen/Core>
#include <optional>
#include <cstdint>
#include <string>
#include <vector>

#include "soil/HybridSoil.h"
#include "soil/SoilSettings.h"
#include "soil/dem/DemSettings.h"
#include "soil/dem/DemState.h"
#include "soil/dem/ParticleBlocks.h"
#include "vehicle/DozerSettings.h"

namespace soilbox {

enum class Fidelity { Grid, Hybrid };
/// A named set of the numerical knobs (step, vehicle substep, PGS sweeps, particle radius, cell
/// size): grid mode, or hybrid mode at three prices. Values and their measurements:
/// docs/scene-format.md, docs/accuracy.md; presetKnobs() in SceneLoader.h holds them.
enum class Preset { Grid, Fast, Balanced, Accurate };
enum class SurfaceKind { Flat, Sloped, Heightmap, Bank, File };
enum class CameraMode { Follow, Side, Blade, Top, Fixed };  ///< docs/cli.md, --camera

struct SimulationSettings {
  double step = 1.0 / 60.0;           ///< s, fixed step h
  double maxVehicleSubstep = 1.0 / 240.0;  ///< s, upper bound of the vehicle substep h_v
  double duration = 20.0;             ///< s, simulated time when the command line gives none
  Fidelity fidelity = Fidelity::Grid;
  Preset preset = Preset::Grid;       ///< the preset the knobs the scene leaves out come from
};

/// Which of the preset's knobs the scene set itself: a preset applied later (--fidelity) keeps them.
struct SceneKnobs {
  bool step = false;
  bool maxVehicleSubstep = false;
  bool iterations = false;
  bool particleRadius = false;
  bool cellSize = false;
};

struct TerrainSettings {
  double sizeX = 40.0;                ///< m, extent along x
  double sizeY = 20.0;                ///< m, extent along y
  double cellSize = 0.1;              ///< m, dx
  double originX = -10.0;             ///< m, x of the lower corner
  double originY = -10.0;             ///< m, y of the lower corner
  SurfaceKind surface = SurfaceKind::Flat;
  double baseHeight = 0.0;            ///< m, surface height at the origin (flat and sloped)
  double slopeXDeg = 0.0;             ///< deg, sloped surface: rise along +x
  double slopeYDeg = 0.0;             ///< deg, sloped surface: rise along +y
  std::string heightmapPath;          ///< heightmap surface: 8- or 16-bit grey PNG, resolved against the scene file
  double heightmapMin = 0.0;          ///< m, height of a black pixel
  double heightmapMax = 2.0;          ///< m, height of a white pixel
  std::string surfaceFilePath;        ///< file surface: ESRI ASCII grid or PNG16 + sidecar (src/SurfaceFile.h), resolved against the scene file
  double bankX = 6.0;                 ///< m, bank surface: x of the bank's toe (flat at base_height before it)
  double bankHeight = 1.5;            ///< m, bank surface: rise from the toe to the plateau on top
  double bankAngleDeg = 30.0;         ///< deg, bank surface: face angle, below the repose angle so it stands
  double soilDepth = 2.0;             ///< m, bedrock lies this far below the initial surface
  double density = 1800.0;            ///< kg/m^3, initial bulk density of every column
};

struct CameraSettings {
  CameraMode mode = CameraMode::Follow;  ///< follow, side, blade and top move with the dozer
  Eigen::Vector3d position{-8.0, -12.0, 8.0};  ///< m, fixed camera position
  Eigen::Vector3d target{4.0, 0.0, 0.0};       ///< m, fixed camera target
  double followDistance = 10.0;       ///< m, follow camera: horizontal distance from its look-at point
  double followHeight = 4.5;          ///< m, follow camera: height above its look-at point
  double fovDeg = 50.0;               ///< deg, vertical field of view
};

struct OutputSettings {
  int width = 1280;                   ///< px
  int height = 720;                   ///< px
  double fps = 30.0;                  ///< frames per simulated second
};

/// An initial block of particles (particle scenes): a region filled by a packing.
struct ParticleBlock {
  enum class Packing { Hcp, Cubic, Random };
  soil::BlockRegion region;
  Packing packing = Packing::Hcp;
  double jitter = 0.05;               ///< -, lattice packings: site jitter as a share of the radius
  std::uint64_t seed = 1;             ///< random packing and jitter seed
  int line = 0;                       ///< line of the block's table in the scene, for messages
};

/// The DEM particles: their contact law and solver (DEM core), hybrid mode's spawning and merging,
/// and the initial blocks and walls of particle scenes.
struct ParticleSettings {
  soil::DemSettings dem;
  soil::HybridSettings hybrid;        ///< its particleRadius is the radius of every particle
  std::vector<ParticleBlock> blocks;
  std::vector<soil::Wall> walls;
  /// True when the scene uses the DEM at all (blocks, walls or hybrid fidelity).
  bool any(Fidelity f) const { return f == Fidelity::Hybrid || !blocks.empty() || !walls.empty(); }
};

struct SceneConfig {
  std::string sourcePath;             ///< scene file, or "<default>" for the built-in scene
  std::string name = "default";
  SimulationSettings sim;
  SceneKnobs sceneKnobs;
  TerrainSettings terrain;
  soil::SoilSettings soil;
  ParticleSettings particles;
  std::optional<vehicle::DozerSettings> dozer = vehicle::DozerSettings{};  ///< none: no vehicle
  std::string replayPath;             ///< replay named by the scene, resolved against it; may be empty
  CameraSettings camera;
  OutputSettings output;
};

}  // namespace soilbox
