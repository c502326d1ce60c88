#pragma once
// How much memory a scene needs, estimated before anything is allocated, so that a scene that
// cannot fit is refused (exit code 2, with the estimate) instead of ending in bad_alloc. The
// per-item figures are docs/scaling.md's accounted sizes: 64 bytes per grid cell (49 measured,
// and the initial surface the spoil is measured against adds 8),
// 5.8 kB per particle with its contacts (5.2 kB measured).
#include <string>

#include "src/Scene.h"

namespace soilbox {

struct MemoryEstimate {
  static constexpr double kBytesPerCell = 64.0;
  static constexpr double kBytesPerParticle = 5800.0;
  /// Frames in flight: the frame writer keeps at most 256 MB of frame copies (FrameWriter.h).
  static constexpr double kFrameBytes = 256.0 * 1024 * 1024;

  double cells = 0.0;      ///< grid cells
  double particles = 0.0;  ///< the blocks' spheres (at the densest packing) plus hybrid mode's cap
  double frameBytes = 0.0;
  double bytes() const { return cells * kBytesPerCell + particles * kBytesPerParticle + frameBytes; }
  /// One line: the total and its parts.
  std::string describe() const;
};

/// The estimate for a scene (presets and overrides applied); frames: whether frames are written.
MemoryEstimate estimateMemory(const SceneConfig& scene, bool frames);

/// Bytes this machine has (physical memory), the budget a scene must fit.
double memoryBudget();

/// Throws InputError (naming the scene file) when the estimate exceeds the budget.
void checkMemory(const SceneConfig& scene, bool frames);

}  // namespace soilbox
