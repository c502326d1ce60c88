// The replay parser on arbitrary text: events, or an InputError; every event's time finite and
// never decreasing.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "src/InputError.h"
#include "src/Replay.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const soilbox::Replay r = soilbox::Replay::parse(text, "fuzz.keys");
    double last = 0.0;
    for (const soilbox::KeyEvent& e : r.events()) {
      if (!std::isfinite(e.time) || e.time < last) std::abort();
      last = e.time;
    }
  } catch (const soilbox::InputError&) {}
  return 0;
}
