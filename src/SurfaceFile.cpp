#include "src/SurfaceFile.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <sstream>

#include "src/Heightmap.h"
#include "src/InputError.h"

namespace soilbox {
namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

// ---- ESRI ASCII -------------------------------------------------------------------------------

struct Esri {
  SurfaceFileInfo info;
  bool hasNodata = false;
  double nodata = -9999.0;
  int headerLines = 0;
};

Esri readEsriHeader(std::istream& in, const std::string& path) {
  Esri e;
  bool seen[5] = {};
  static const char* kKeys[5] = {"ncols", "nrows", "xllcorner", "yllcorner", "cellsize"};
  for (;;) {
    const std::streampos at = in.tellg();
    std::string line;
    if (!std::getline(in, line)) break;
    std::istringstream words(line);
    std::string key;
    if (!(words >> key)) {
      ++e.headerLines;
      continue;
    }
    if (std::isdigit(static_cast<unsigned char>(key[0])) || key[0] == '-' || key[0] == '+' || key[0] == '.') {
      in.clear();
      in.seekg(at);
      break;  // the first row of heights
    }
    ++e.headerLines;
    const std::string k = lower(key);
    double value = 0.0;
    if (!(words >> value) || !std::isfinite(value))
      throw InputError(path, e.headerLines, "expected a number after '" + key + "'");
    if (k == "nodata_value") {
      e.hasNodata = true;
      e.nodata = value;
      continue;
    }
    if (k == "xllcenter" || k == "yllcenter")
      throw InputError(path, e.headerLines, "expected xllcorner/yllcorner (the grid's corner), got " + key);
    const auto found = std::find(std::begin(kKeys), std::end(kKeys), k);
    if (found == std::end(kKeys))
      throw InputError(path, e.headerLines,
                       "expected an ESRI ASCII grid header key (ncols, nrows, xllcorner, yllcorner, "
                       "cellsize, NODATA_value), got '" +
                           key + "'");
    const int idx = static_cast<int>(found - std::begin(kKeys));
    seen[idx] = true;
    switch (idx) {
      case 0:
      case 1:
        if (value < 2 || value != std::floor(value) || value > 1e6)
          throw InputError(path, e.headerLines, "expected " + k + " to be a whole number from 2 to 1000000");
        (idx == 0 ? e.info.nx : e.info.ny) = static_cast<int>(value);
        break;
      case 2:
        e.info.originX = value;
        break;
      case 3:
        e.info.originY = value;
        break;
      default:
        if (!(value > 0.0)) throw InputError(path, e.headerLines, "expected cellsize > 0 m");
        e.info.cellSize = value;
        break;
    }
  }
  for (int k = 0; k < 5; ++k)
    if (!seen[k])
      throw InputError(path, e.headerLines,
                       std::string("expected the ESRI ASCII header key '") + kKeys[k] + "'");
  return e;
}

std::ifstream openText(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, "cannot open the surface file");
  return in;
}

// ---- PNG16 ------------------------------------------------------------------------------------

nlohmann::json readSidecar(const std::string& png) {
  const std::string path = png + ".json";
  std::ifstream in(path);
  if (!in)
    throw InputError(path, 0,
                     "expected the PNG16 surface's sidecar JSON beside it (the height range and "
                     "the grid, written by --terrain-out FILE.png)");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, 0, std::string("expected JSON: ") + e.what());
  }
  if (!j.is_object() || j.value("format", "") != "soilbox-png16")
    throw InputError(path, 0, "expected a soilbox PNG16 sidecar ({\"format\": \"soilbox-png16\", ...})");
  for (const char* key : {"min_m", "max_m", "cell_size_m", "origin_x_m", "origin_y_m", "nx", "ny"})
    if (!j.contains(key) || !j[key].is_number())
      throw InputError(path, 0, std::string("expected the number '") + key + "'");
  if (!(j["max_m"].get<double>() >= j["min_m"].get<double>()) || !(j["cell_size_m"].get<double>() > 0.0))
    throw InputError(path, 0, "expected max_m >= min_m and cell_size_m > 0");
  return j;
}

std::uint32_t crc32(const unsigned char* data, std::size_t n, std::uint32_t crc = 0) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t k = 0; k < 256; ++k) {
      std::uint32_t c = k;
      for (int b = 0; b < 8; ++b) c = c & 1 ? 0xedb88320u ^ (c >> 1) : c >> 1;
      t[k] = c;
    }
    return t;
  }();
  crc = ~crc;
  for (std::size_t k = 0; k < n; ++k) crc = table[(crc ^ data[k]) & 0xff] ^ (crc >> 8);
  return ~crc;
}

void put32(std::vector<unsigned char>& out, std::uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) out.push_back(static_cast<unsigned char>(v >> s));
}

void chunk(std::vector<unsigned char>& out, const char* type, const std::vector<unsigned char>& data) {
  put32(out, static_cast<std::uint32_t>(data.size()));
  const std::size_t start = out.size();
  out.insert(out.end(), type, type + 4);
  out.insert(out.end(), data.begin(), data.end());
  put32(out, crc32(out.data() + start, out.size() - start));
}

// A zlib stream of stored (uncompressed) DEFLATE blocks: a height field hardly compresses, and
// this keeps the writer a few lines.
std::vector<unsigned char> zlibStored(const std::vector<unsigned char>& raw) {
  std::vector<unsigned char> z = {0x78, 0x01};
  std::size_t at = 0;
  do {
    const std::size_t n = std::min<std::size_t>(65535, raw.size() - at);
    z.push_back(at + n == raw.size() ? 1 : 0);
    z.push_back(static_cast<unsigned char>(n));
    z.push_back(static_cast<unsigned char>(n >> 8));
    z.push_back(static_cast<unsigned char>(~n));
    z.push_back(static_cast<unsigned char>(~n >> 8));
    z.insert(z.end(), raw.begin() + static_cast<long>(at), raw.begin() + static_cast<long>(at + n));
    at += n;
  } while (at < raw.size());
  std::uint32_t a = 1, b = 0;
  for (unsigned char c : raw) {
    a = (a + c) % 65521u;
    b = (b + a) % 65521u;
  }
  put32(z, (b << 16) | a);
  return z;
}

}  // namespace

bool isPng16Path(const std::string& path) {
  const std::string p = lower(path);
  return p.size() >= 4 && p.compare(p.size() - 4, 4, ".png") == 0;
}

SurfaceFileInfo probeSurfaceFile(const std::string& path) {
  if (isPng16Path(path)) {
    const HeightmapInfo png = probeHeightmapFile(path);
    const nlohmann::json j = readSidecar(path);
    SurfaceFileInfo info;
    info.nx = j["nx"].get<int>();
    info.ny = j["ny"].get<int>();
    info.cellSize = j["cell_size_m"].get<double>();
    info.originX = j["origin_x_m"].get<double>();
    info.originY = j["origin_y_m"].get<double>();
    if (png.bitDepth != 16 || png.width != info.nx || png.height != info.ny)
      throw InputError(path, 0,
                       "expected a 16-bit grey PNG of " + std::to_string(info.nx) + " x " +
                           std::to_string(info.ny) + " pixels (its sidecar's nx x ny), got " +
                           std::to_string(png.bitDepth) + "-bit " + std::to_string(png.width) + " x " +
                           std::to_string(png.height));
    return info;
  }
  std::ifstream in = openText(path);
  return readEsriHeader(in, path).info;
}

std::vector<double> loadSurfaceFile(const std::string& path, const soil::GridSpec& spec) {
  const SurfaceFileInfo info = probeSurfaceFile(path);
  if (info.nx != spec.nx || info.ny != spec.ny || std::abs(info.cellSize - spec.dx) > 1e-9 * spec.dx ||
      std::abs(info.originX - spec.x0) > 1e-9 * spec.dx || std::abs(info.originY - spec.y0) > 1e-9 * spec.dx)
    throw InputError(
        path, 0,
        "expected the scene's grid (" + std::to_string(spec.nx) + " x " + std::to_string(spec.ny) +
            " cells of " + fmt(spec.dx) + " m from (" + fmt(spec.x0) + ", " + fmt(spec.y0) +
            ") m), the file has " + std::to_string(info.nx) + " x " + std::to_string(info.ny) + " of " +
            fmt(info.cellSize) + " m from (" + fmt(info.originX) + ", " + fmt(info.originY) +
            ") m: set [terrain] size_x = " + fmt(info.nx * info.cellSize) +
            ", size_y = " + fmt(info.ny * info.cellSize) + ", cell_size = " + fmt(info.cellSize) +
            ", origin_x = " + fmt(info.originX) + ", origin_y = " + fmt(info.originY));
  std::vector<double> z(static_cast<std::size_t>(spec.nx) * spec.ny);
  if (isPng16Path(path)) {
    const nlohmann::json j = readSidecar(path);
    const double lo = j["min_m"].get<double>(), hi = j["max_m"].get<double>();
    const Heightmap map = loadHeightmap(path);
    for (int j2 = 0; j2 < spec.ny; ++j2)
      for (int i = 0; i < spec.nx; ++i)
        z[static_cast<std::size_t>(j2) * spec.nx + i] = lo + (hi - lo) * map.at(i, spec.ny - 1 - j2);
    return z;
  }
  std::ifstream in = openText(path);
  const Esri e = readEsriHeader(in, path);
  std::string line;
  int lineNo = e.headerLines;
  for (int row = 0; row < spec.ny; ++row) {
    if (!std::getline(in, line))
      throw InputError(
          path, lineNo + 1,
          "expected " + std::to_string(spec.ny) + " rows of heights, found " + std::to_string(row));
    ++lineNo;
    std::istringstream values(line);
    const int j = spec.ny - 1 - row;  // the first row is the +y edge
    for (int i = 0; i < spec.nx; ++i) {
      double h;
      if (!(values >> h) || !std::isfinite(h))
        throw InputError(path, lineNo,
                         "expected " + std::to_string(spec.nx) + " heights in m, found " + std::to_string(i));
      if (e.hasNodata && h == e.nodata)
        throw InputError(path, lineNo,
                         "expected a height in every cell, found NODATA in column " + std::to_string(i + 1));
      z[static_cast<std::size_t>(j) * spec.nx + i] = h;
    }
    std::string extra;
    if (values >> extra)
      throw InputError(path, lineNo, "expected " + std::to_string(spec.nx) + " heights, found more");
  }
  return z;
}

Png16Surface png16Surface(const soil::HeightGrid& grid) {
  const soil::GridSpec& s = grid.spec();
  double lo = grid.height(0, 0), hi = lo;
  for (int j = 0; j < s.ny; ++j)
    for (int i = 0; i < s.nx; ++i) {
      lo = std::min(lo, grid.height(i, j));
      hi = std::max(hi, grid.height(i, j));
    }
  const double range = hi - lo;
  // Rows top (+y) first, a filter byte (0: none) each, 16-bit big-endian samples.
  std::vector<unsigned char> raw;
  raw.reserve(static_cast<std::size_t>(s.ny) * (2 * s.nx + 1));
  for (int j = s.ny - 1; j >= 0; --j) {
    raw.push_back(0);
    for (int i = 0; i < s.nx; ++i) {
      const long v = range > 0.0 ? std::lround((grid.height(i, j) - lo) / range * 65535.0) : 0;
      raw.push_back(static_cast<unsigned char>(v >> 8));
      raw.push_back(static_cast<unsigned char>(v & 0xff));
    }
  }
  Png16Surface out;
  const unsigned char signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  out.png.assign(signature, signature + 8);
  std::vector<unsigned char> ihdr;
  put32(ihdr, static_cast<std::uint32_t>(s.nx));
  put32(ihdr, static_cast<std::uint32_t>(s.ny));
  ihdr.insert(ihdr.end(), {16, 0, 0, 0, 0});  // 16-bit grey, deflate, adaptive filter, no interlace
  chunk(out.png, "IHDR", ihdr);
  chunk(out.png, "IDAT", zlibStored(raw));
  chunk(out.png, "IEND", {});
  nlohmann::json j;
  j["format"] = "soilbox-png16";
  j["min_m"] = lo;
  j["max_m"] = hi;
  j["nx"] = s.nx;
  j["ny"] = s.ny;
  j["cell_size_m"] = s.dx;
  j["origin_x_m"] = s.x0;
  j["origin_y_m"] = s.y0;
  j["quantum_m"] = range / 65535.0;
  out.sidecar = j.dump(2) + "\n";
  return out;
}

}  // namespace soilbox
