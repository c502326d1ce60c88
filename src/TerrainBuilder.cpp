#include "src/TerrainBuilder.h"

#include <algorithm>
#include <cmath>

#include "soil/SoilWorld.h"
#include "src/SurfaceFile.h"

namespace soilbox {

namespace {

double tanDeg(double deg) { return std::tan(soil::degToRad(deg)); }

}  // namespace

soil::GridSpec gridSpec(const TerrainSettings& terrain) {
  soil::GridSpec spec;
  spec.nx = static_cast<int>(std::lround(terrain.sizeX / terrain.cellSize));
  spec.ny = static_cast<int>(std::lround(terrain.sizeY / terrain.cellSize));
  spec.dx = terrain.cellSize;
  spec.x0 = terrain.originX;
  spec.y0 = terrain.originY;
  return spec;
}

double analyticSurfaceHeight(const TerrainSettings& terrain, double x, double y) {
  switch (terrain.surface) {
    case SurfaceKind::Sloped:
      return terrain.baseHeight + tanDeg(terrain.slopeXDeg) * x + tanDeg(terrain.slopeYDeg) * y;
    case SurfaceKind::Bank: {
      // Flat up to the toe, a straight face at bankAngleDeg, a plateau bankHeight higher.
      const double rise =
          std::clamp((x - terrain.bankX) * tanDeg(terrain.bankAngleDeg), 0.0, terrain.bankHeight);
      return terrain.baseHeight + rise;
    }
    case SurfaceKind::Flat:
    case SurfaceKind::Heightmap:
    case SurfaceKind::File:
      break;
  }
  return terrain.baseHeight;
}

std::vector<double> resampleHeightmap(const Heightmap& map, const TerrainSettings& terrain,
                                      const soil::GridSpec& spec) {
  const double sizeX = spec.nx * spec.dx;
  const double sizeY = spec.ny * spec.dx;
  const double range = terrain.heightmapMax - terrain.heightmapMin;
  std::vector<double> z(static_cast<std::size_t>(spec.nx) * spec.ny);
  for (int j = 0; j < spec.ny; ++j) {
    // Pixel coordinates of the cell centre; pixel centres sit at integer coordinates.
    const double yFromTop = sizeY - (j + 0.5) * spec.dx;
    const double v = std::clamp(yFromTop / sizeY * map.height - 0.5, 0.0, map.height - 1.0);
    const int py0 = std::min(static_cast<int>(v), std::max(map.height - 2, 0));
    const int py1 = std::min(py0 + 1, map.height - 1);
    const double fy = v - py0;
    for (int i = 0; i < spec.nx; ++i) {
      const double u = std::clamp((i + 0.5) * spec.dx / sizeX * map.width - 0.5, 0.0, map.width - 1.0);
      const int px0 = std::min(static_cast<int>(u), std::max(map.width - 2, 0));
      const int px1 = std::min(px0 + 1, map.width - 1);
      const double fx = u - px0;
      const double top = map.at(px0, py0) * (1.0 - fx) + map.at(px1, py0) * fx;
      const double bottom = map.at(px0, py1) * (1.0 - fx) + map.at(px1, py1) * fx;
      const double value = top * (1.0 - fy) + bottom * fy;
      z[static_cast<std::size_t>(j) * spec.nx + i] = terrain.heightmapMin + range * value;
    }
  }
  return z;
}

std::vector<double> initialSurface(const TerrainSettings& terrain, const soil::GridSpec& spec) {
  if (terrain.surface == SurfaceKind::Heightmap)
    return resampleHeightmap(loadHeightmap(terrain.heightmapPath), terrain, spec);
  if (terrain.surface == SurfaceKind::File) return loadSurfaceFile(terrain.surfaceFilePath, spec);
  std::vector<double> z(static_cast<std::size_t>(spec.nx) * spec.ny);
  for (int j = 0; j < spec.ny; ++j)
    for (int i = 0; i < spec.nx; ++i) {
      const double x = spec.x0 + (i + 0.5) * spec.dx;
      const double y = spec.y0 + (j + 0.5) * spec.dx;
      z[static_cast<std::size_t>(j) * spec.nx + i] = analyticSurfaceHeight(terrain, x, y);
    }
  return z;
}

soil::HeightGrid buildGrid(const SceneConfig& scene) {
  const soil::GridSpec spec = gridSpec(scene.terrain);
  const std::vector<double> surface = initialSurface(scene.terrain, spec);
  std::vector<double> bedrock(surface.size());
  for (std::size_t k = 0; k < surface.size(); ++k) bedrock[k] = surface[k] - scene.terrain.soilDepth;
  return soil::HeightGrid(spec, surface, bedrock, scene.terrain.density);
}

}  // namespace soilbox
