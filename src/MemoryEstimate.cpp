#include "src/MemoryEstimate.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>

#include "src/InputError.h"

namespace soilbox {

namespace {

std::string gib(double bytes) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g GiB", bytes / (1024.0 * 1024.0 * 1024.0));
  return buf;
}

std::string count(double n) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", n);
  return buf;
}

}  // namespace

std::string MemoryEstimate::describe() const {
  return "about " + gib(bytes()) + " (" + count(cells) + " cells x 64 B = " + gib(cells * kBytesPerCell) +
         ", " + count(particles) + " particles x 5.8 kB = " + gib(particles * kBytesPerParticle) +
         ", frames " + gib(frameBytes) + ")";
}

MemoryEstimate estimateMemory(const SceneConfig& scene, bool frames) {
  MemoryEstimate m;
  const TerrainSettings& t = scene.terrain;
  m.cells = std::round(t.sizeX / t.cellSize) * std::round(t.sizeY / t.cellSize);
  const ParticleSettings& p = scene.particles;
  if (p.any(scene.sim.fidelity)) {
    const double r = p.hybrid.particleRadius > 0.0 ? p.hybrid.particleRadius : 0.5 * t.cellSize;
    const double sphere = 4.0 / 3.0 * soil::kPi * r * r * r;
    // pi / (3 sqrt 2) = 0.7405: the densest packing, an upper bound for every packing.
    for (const ParticleBlock& b : p.blocks) m.particles += b.region.volume() * 0.7405 / sphere;
    for (const ParticleFile& f : p.files) m.particles += static_cast<double>(f.centres.size());
    if (scene.sim.fidelity == Fidelity::Hybrid) m.particles += p.hybrid.particleCap;
  }
  if (frames) m.frameBytes = MemoryEstimate::kFrameBytes;
  return m;
}

double memoryBudget() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), size = ::sysconf(_SC_PAGE_SIZE);
  return pages > 0 && size > 0 ? static_cast<double>(pages) * static_cast<double>(size) : 8.0 * (1LL << 30);
}

void checkMemory(const SceneConfig& scene, bool frames) {
  const MemoryEstimate m = estimateMemory(scene, frames);
  const double budget = memoryBudget();
  if (!(m.bytes() <= budget))
    throw InputError(scene.sourcePath, 0,
                     "the scene needs " + m.describe() + "; this machine has " + gib(budget) +
                         ": expected a scene that fits (fewer or "
                         "larger particles, larger cells, a smaller site)");
}

}  // namespace soilbox
