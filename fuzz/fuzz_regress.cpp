// The regression-case reader on arbitrary text: cases, or an InputError.
#include <cstddef>
#include <cstdint>
#include <string>

#include "src/InputError.h"
#include "src/Regress.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    (void)soilbox::parseRegressCases(text, "fuzz-cases.toml");
  } catch (const soilbox::InputError&) {}
  return 0;
}
