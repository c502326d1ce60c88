#pragma once
// A scene: everything a run reads, gathered from the scene TOML (or the built-in default) and the
// command line. See docs/scene-format.md for every key, its unit and its default.
#include <Eigen/Core>
#include <optional>
#include <string>

#include "soil/SoilSettings.h"
#include "vehicle/DozerSettings.h"

namespace soilbox {

enum class Fidelity { Grid, Hybrid };
enum class SurfaceKind { Flat, Sloped, Heightmap, Bank };
enum class CameraMode { Follow, Fixed };

struct SimulationSettings {
  double step = 1.0 / 60.0;           ///< s, fixed step h
  double maxVehicleSubstep = 1.0 / 240.0;  ///< s, upper bound of the vehicle substep h_v
  double duration = 20.0;             ///< s, simulated time when the command line gives none
  Fidelity fidelity = Fidelity::Grid;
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
  double bankX = 6.0;                 ///< m, bank surface: x of the bank's toe (flat at base_height before it)
  double bankHeight = 1.5;            ///< m, bank surface: rise from the toe to the plateau on top
  double bankAngleDeg = 30.0;         ///< deg, bank surface: face angle, below the repose angle so it stands
  double soilDepth = 2.0;             ///< m, bedrock lies this far below the initial surface
  double density = 1800.0;            ///< kg/m^3, initial bulk density of every column
};

struct CameraSettings {
  CameraMode mode = CameraMode::Follow;
  Eigen::Vector3d position{-8.0, -12.0, 8.0};  ///< m, fixed camera position
  Eigen::Vector3d target{4.0, 0.0, 0.0};       ///< m, fixed camera target
  double followDistance = 14.0;       ///< m, follow camera: distance behind-beside the dozer
  double followHeight = 7.0;          ///< m, follow camera: height above the dozer
  double fovDeg = 50.0;               ///< deg, vertical field of view
};

struct OutputSettings {
  int width = 1280;                   ///< px
  int height = 720;                   ///< px
  double fps = 30.0;                  ///< frames per simulated second
};

struct SceneConfig {
  std::string sourcePath;             ///< scene file, or "<default>" for the built-in scene
  std::string name = "default";
  SimulationSettings sim;
  TerrainSettings terrain;
  soil::SoilSettings soil;
  std::optional<vehicle::DozerSettings> dozer = vehicle::DozerSettings{};  ///< none: no vehicle
  std::string replayPath;             ///< replay named by the scene, resolved against it; may be empty
  CameraSettings camera;
  OutputSettings output;
};

}  // namespace soilbox
