#pragma once
// A terrain surface in a file, out and back in, so a run's final terrain can be the next run's
// initial surface ([terrain] surface = "file", surface_file = PATH; --terrain-out FILE).
//
//  - ESRI ASCII grid (.asc): the header keys ncols, nrows, xllcorner, yllcorner, cellsize and an
//    optional NODATA_value (cells with it are refused), then nrows rows from +y down to -y.
//    Heights are written with 6 decimals: a round trip is exact to 0.5 um.
//  - PNG16 (.png): a 16-bit grey PNG, row 0 the +y edge, and a sidecar FILE.png.json with the
//    height range and the grid: {"format": "soilbox-png16", "min_m", "max_m", "nx", "ny",
//    "cell_size_m", "origin_x_m", "origin_y_m"}. A pixel value v stands for min + v / 65535 *
//    (max - min): a round trip is exact to half a quantum, (max - min) / 131070.
//
// A file is read onto the scene's grid as is: its columns, rows, cell size and origin must be
// the scene's [terrain] ones (within 1e-9 of a cell), or the scene is refused with a message
// that names the values to set.
#include <string>
#include <vector>

#include "soil/SoilWorld.h"

namespace soilbox {

/// The grid a surface file describes.
struct SurfaceFileInfo {
  int nx = 0, ny = 0;
  double cellSize = 0.0;                ///< m
  double originX = 0.0, originY = 0.0;  ///< m, lower-left corner of the grid
};

/// True for a path ending in .png (any case): PNG16 with a sidecar; anything else is ESRI ASCII.
bool isPng16Path(const std::string& path);

/// Reads a surface file's header (ESRI) or sidecar (PNG16). Throws InputError (file:line: what).
SurfaceFileInfo probeSurfaceFile(const std::string& path);
/// The heights, [ny][nx] m, of a surface file whose grid is `spec`. Throws InputError.
std::vector<double> loadSurfaceFile(const std::string& path, const soil::GridSpec& spec);

/// The grid's heights as a 16-bit grey PNG (the bytes) and its sidecar JSON (the text).
struct Png16Surface {
  std::vector<unsigned char> png;
  std::string sidecar;
};
Png16Surface png16Surface(const soil::HeightGrid& grid);

}  // namespace soilbox
