// The scene loader on arbitrary text: a SceneConfig, or an InputError. Only parsing: a scene that
// loads is not built (an accepted 2^27-cell grid would take the fuzzer's memory, not find a bug).
#include <cstddef>
#include <cstdint>
#include <string>

#include "src/InputError.h"
#include "src/MemoryEstimate.h"
#include "src/SceneLoader.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const soilbox::SceneConfig scene = soilbox::parseScene(text, "fuzz.toml");
    (void)soilbox::estimateMemory(scene, true);
  } catch (const soilbox::InputError&) {}
  return 0;
}
