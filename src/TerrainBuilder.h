#pragma once
// Builds a scene's initial soil grid: the surface (flat, sloped, a bank, or a heightmap PNG
// resampled bilinearly), bedrock soil_depth below it, and the initial bulk density.
//
// Design note. The grid covers the terrain's extent rounded to whole cells (nx = round(size_x /
// cell_size)), with heights sampled at cell centres, which is where HeightGrid keeps them. The
// analytic surfaces are evaluated in world coordinates, so a slope "about the origin" passes
// through base_height at (0, 0) whatever the grid's corner. The heightmap is stretched over the
// grid's whole extent, its top row at the +y edge, its pixel centres at the matching fractions
// of the extent, and is clamped (not extrapolated) in the half pixel next to the border.
#include <vector>

#include "soil/SoilWorld.h"
#include "src/Heightmap.h"
#include "src/Scene.h"

namespace soilbox {

/// Estimated memory per grid cell (bytes): HeightGrid's five doubles and a flag, the builder's
/// two temporary arrays, and the renderer's and avalanche's per-cell buffers, rounded up.
inline constexpr long long kGridBytesPerCell = 64;
/// Largest grid accepted (cells): 2^27, about 8 GiB at kGridBytesPerCell. Fixed, not read from
/// the machine, so that a scene is accepted or refused the same way everywhere.
inline constexpr long long kMaxGridCells = 1LL << 27;

/// Grid extent and resolution of the terrain settings (nx, ny rounded to whole cells).
soil::GridSpec gridSpec(const TerrainSettings& terrain);

/// Surface height (m) of the flat, sloped or bank surface at world (x, y).
double analyticSurfaceHeight(const TerrainSettings& terrain, double x, double y);

/// The heightmap resampled bilinearly at the centres of `spec`'s cells, scaled so that black is
/// terrain.heightmapMin and white heightmapMax: [ny * nx] heights (m), row-major.
std::vector<double> resampleHeightmap(const Heightmap& map, const TerrainSettings& terrain,
                                      const soil::GridSpec& spec);

/// Initial surface heights (m) at cell centres, [ny * nx], row-major. Reads the heightmap file
/// for a heightmap surface (throws InputError when it cannot).
std::vector<double> initialSurface(const TerrainSettings& terrain, const soil::GridSpec& spec);

/// The scene's initial grid. Throws InputError when the heightmap cannot be read.
soil::HeightGrid buildGrid(const SceneConfig& scene);

}  // namespace soilbox
