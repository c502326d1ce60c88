#pragma once
// Heightmap images: 8- or 16-bit grey PNGs, read with stb_image and normalised to [0, 1] (black 0,
// white 1). The terrain builder scales them to heights and resamples them onto the grid.
//
// Design note. The PNG signature is checked before stb_image sees the bytes, so that a JPEG, a
// text file or a truncated download gets a message that says what the file is not, rather than
// stb's terse failure reason. Colour and palette images are refused: an RGB heightmap often
// encodes height across channels (terrain-RGB), and reading it as luminance would be silently
// wrong. Alpha, if present, is ignored. Errors are InputError naming the image file (no line).
#include <cstddef>
#include <string>
#include <vector>

namespace soilbox {

/// Largest heightmap accepted (pixels): 2^26, 512 MiB once normalised to doubles.
inline constexpr long long kMaxHeightmapPixels = 1LL << 26;

/// What the PNG header says.
struct HeightmapInfo {
  int width = 0;     ///< px
  int height = 0;    ///< px
  int bitDepth = 8;  ///< 8 or 16 bits per sample
};

/// A decoded heightmap. Row 0 is the image's top row, which the terrain builder puts at the
/// grid's +y edge (north up, as a map is read).
struct Heightmap {
  int width = 0;               ///< px
  int height = 0;              ///< px
  int bitDepth = 8;            ///< 8 or 16
  std::vector<double> values;  ///< [height * width], row-major, in [0, 1]
  double at(int px, int py) const { return values[static_cast<std::size_t>(py) * width + px]; }
};

/// True when the bytes start with the 8-byte PNG signature.
bool hasPngSignature(const unsigned char* bytes, std::size_t size);

/// Checks the header only (signature, grey, size). Throws InputError naming `name`.
HeightmapInfo probeHeightmap(const std::vector<unsigned char>& bytes, const std::string& name);
/// Decodes the image. Throws InputError naming `name`.
Heightmap decodeHeightmap(const std::vector<unsigned char>& bytes, const std::string& name);

/// Reads a PNG file and checks its header. Throws InputError (missing file, not a PNG, ...).
HeightmapInfo probeHeightmapFile(const std::string& path);
/// Reads and decodes a PNG file. Throws InputError.
Heightmap loadHeightmap(const std::string& path);

}  // namespace soilbox
