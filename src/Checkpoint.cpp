#include "src/Checkpoint.h"

#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <vector>

#include "soil/SoilWorld.h"
#include "src/InputError.h"
#include "src/Simulation.h"

namespace soilbox {

namespace {
constexpr char kMagic[] = "SOILBOX CHECKPOINT\n";
constexpr std::uint32_t kFormatVersion = 2;

std::string buildName() { return std::string("soilbox ") + SOILBOX_VERSION; }

template <class T>
void append(std::string& out, const T& v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof v);
}
}  // namespace

std::string checkpointBytes(const Simulation& sim) {
  const std::vector<unsigned char> state = sim.save();
  soil::Fnv1a digest;
  digest.mix(state);
  std::string out(kMagic);
  append(out, kFormatVersion);
  const std::string build = buildName();
  append(out, static_cast<std::uint32_t>(build.size()));
  out += build;
  append(out, static_cast<std::uint64_t>(state.size()));
  out.append(reinterpret_cast<const char*>(state.data()), state.size());
  append(out, digest.value());
  return out;
}

void readCheckpoint(const std::string& path, Simulation& sim) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, 0, "cannot open the checkpoint");
  const std::vector<unsigned char> file((std::istreambuf_iterator<char>(f)),
                                        std::istreambuf_iterator<char>());
  soil::StateReader in(file);
  const auto fail = [&path](const std::string& what) { throw InputError(path, 0, what); };
  try {
    const std::size_t magic = sizeof kMagic - 1;
    if (file.size() < magic || std::memcmp(file.data(), kMagic, magic) != 0)
      fail("not a Soilbox checkpoint (expected a file written by soilbox run --checkpoint-at)");
    char skipped = 0;
    for (std::size_t k = 0; k < magic; ++k) in.get(skipped);
    std::uint32_t version = 0, nameLength = 0;
    in.get(version);
    if (version != kFormatVersion)
      fail("checkpoint format " + std::to_string(version) + ", expected " + std::to_string(kFormatVersion));
    in.get(nameLength);
    std::string build(nameLength, '\0');
    for (char& c : build) in.get(c);
    if (build != buildName()) fail("written by " + build + ", expected " + buildName());
    std::vector<unsigned char> state;
    in.get(state);
    std::uint64_t expected = 0;
    in.get(expected);
    soil::Fnv1a digest;
    digest.mix(state);
    if (digest.value() != expected || !in.atEnd())
      fail("the checkpoint is damaged (its digest does not match)");
    sim.restore(state);
  } catch (const std::runtime_error& e) {
    if (dynamic_cast<const InputError*>(&e)) throw;
    fail(std::string("the checkpoint does not fit this scene: ") + e.what());
  }
}

}  // namespace soilbox
