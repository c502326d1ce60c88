#include "src/Heightmap.h"

#include <climits>
#include <cstring>
#include <fstream>
#include <iterator>
#include <memory>

#include "src/InputError.h"

// stb_image's implementation lives here and nowhere else. Only its PNG decoder is compiled: the
// heightmap is the one image Soilbox reads. Its code is not ours, so its warnings are silenced.
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#define STBI_NO_STDIO
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wall"
#pragma GCC diagnostic ignored "-Wextra"
#pragma GCC diagnostic ignored "-Wpedantic"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#include <stb_image.h>
#pragma GCC diagnostic pop

namespace soilbox {

namespace {

constexpr unsigned char kPngSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};

std::string describeStart(const std::vector<unsigned char>& bytes) {
  if (bytes.empty()) return "the file is empty";
  if (bytes.size() >= 3 && bytes[0] == 0xff && bytes[1] == 0xd8 && bytes[2] == 0xff) return "it is a JPEG";
  if (bytes.size() >= 2 && bytes[0] == 'B' && bytes[1] == 'M') return "it looks like a BMP";
  if (bytes.size() >= 4 &&
      (std::memcmp(bytes.data(), "II*", 4) == 0 || std::memcmp(bytes.data(), "MM\0*", 4) == 0))
    return "it is a TIFF";
  return "it does not start with the PNG signature";
}

struct StbFree {
  void operator()(void* p) const { stbi_image_free(p); }
};

std::vector<unsigned char> readFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, 0, "cannot open the heightmap file (expected an 8- or 16-bit grey PNG)");
  return std::vector<unsigned char>(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

}  // namespace

bool hasPngSignature(const unsigned char* bytes, std::size_t size) {
  return size >= sizeof kPngSignature && std::memcmp(bytes, kPngSignature, sizeof kPngSignature) == 0;
}

HeightmapInfo probeHeightmap(const std::vector<unsigned char>& bytes, const std::string& name) {
  if (!hasPngSignature(bytes.data(), bytes.size()))
    throw InputError(
        name, 0,
        "not a PNG file (" + describeStart(bytes) + "); expected an 8- or 16-bit grey PNG heightmap");
  if (bytes.size() > static_cast<std::size_t>(INT_MAX))
    throw InputError(name, 0, "heightmap file larger than 2 GiB");
  const int len = static_cast<int>(bytes.size());
  int w = 0, h = 0, channels = 0;
  if (!stbi_info_from_memory(bytes.data(), len, &w, &h, &channels))
    throw InputError(name, 0,
                     std::string("unreadable PNG header (") + stbi_failure_reason() +
                         "); expected an 8- or 16-bit grey PNG heightmap");
  if (channels != 1 && channels != 2)
    throw InputError(name, 0,
                     "PNG has " + std::to_string(channels) +
                         " colour channels; expected a grey PNG (one channel, optionally "
                         "with alpha), 8 or 16 bits");
  if (static_cast<long long>(w) * h > kMaxHeightmapPixels)
    throw InputError(name, 0,
                     "heightmap of " + std::to_string(w) + " x " + std::to_string(h) +
                         " pixels is larger than the limit of " + std::to_string(kMaxHeightmapPixels) +
                         " pixels");
  // Every chunk must fit in the file (stb's decoder adds a chunk's declared length to its read
  // pointer before comparing), and no IDAT chunk may be empty (stb then copies 0 bytes into a
  // null buffer): both undefined behaviour in stb, the second found by fuzz_heightmap.
  for (std::size_t at = 8; at + 8 <= bytes.size();) {
    const std::size_t n = (static_cast<std::size_t>(bytes[at]) << 24) |
                          (static_cast<std::size_t>(bytes[at + 1]) << 16) |
                          (static_cast<std::size_t>(bytes[at + 2]) << 8) | bytes[at + 3];
    if (n > bytes.size() - at - 8)
      throw InputError(name, 0,
                       "corrupt PNG: the chunk at byte " + std::to_string(at) + " declares " +
                           std::to_string(n) + " bytes, the file has " +
                           std::to_string(bytes.size() - at - 8) +
                           " left; expected an 8- or 16-bit grey PNG heightmap");
    if (n == 0 && std::memcmp(&bytes[at + 4], "IDAT", 4) == 0)
      throw InputError(name, 0,
                       "corrupt PNG: the IDAT chunk at byte " + std::to_string(at) +
                           " is empty; expected an 8- or 16-bit grey PNG heightmap");
    if (std::memcmp(&bytes[at + 4], "IEND", 4) == 0) break;
    at += 12 + n;  // length, type, data, CRC
  }
  HeightmapInfo info;
  info.width = w;
  info.height = h;
  info.bitDepth = stbi_is_16_bit_from_memory(bytes.data(), len) ? 16 : 8;
  return info;
}

Heightmap decodeHeightmap(const std::vector<unsigned char>& bytes, const std::string& name) {
  const HeightmapInfo info = probeHeightmap(bytes, name);
  const int len = static_cast<int>(bytes.size());
  Heightmap map;
  map.bitDepth = info.bitDepth;
  int w = 0, h = 0, channels = 0;
  if (info.bitDepth == 16) {
    std::unique_ptr<stbi_us, StbFree> px(stbi_load_16_from_memory(bytes.data(), len, &w, &h, &channels, 1));
    if (!px) throw InputError(name, 0, std::string("cannot decode the PNG (") + stbi_failure_reason() + ")");
    map.values.resize(static_cast<std::size_t>(w) * h);
    for (std::size_t k = 0; k < map.values.size(); ++k) map.values[k] = px.get()[k] / 65535.0;
  } else {
    std::unique_ptr<stbi_uc, StbFree> px(stbi_load_from_memory(bytes.data(), len, &w, &h, &channels, 1));
    if (!px) throw InputError(name, 0, std::string("cannot decode the PNG (") + stbi_failure_reason() + ")");
    map.values.resize(static_cast<std::size_t>(w) * h);
    for (std::size_t k = 0; k < map.values.size(); ++k) map.values[k] = px.get()[k] / 255.0;
  }
  map.width = w;
  map.height = h;
  return map;
}

HeightmapInfo probeHeightmapFile(const std::string& path) { return probeHeightmap(readFile(path), path); }

Heightmap loadHeightmap(const std::string& path) { return decodeHeightmap(readFile(path), path); }

}  // namespace soilbox
