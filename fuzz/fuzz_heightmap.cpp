// The heightmap reader on arbitrary bytes: a decoded map whose size matches the probe, or an
// InputError.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "src/Heightmap.h"
#include "src/InputError.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::vector<unsigned char> bytes(data, data + size);
  try {
    const soilbox::HeightmapInfo info = soilbox::probeHeightmap(bytes, "fuzz.png");
    const soilbox::Heightmap map = soilbox::decodeHeightmap(bytes, "fuzz.png");
    if (map.width != info.width || map.height != info.height) std::abort();
  } catch (const soilbox::InputError&) {}
  return 0;
}
