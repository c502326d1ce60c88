#pragma once
// Runs a scene to its end with the outputs a user asked for: frames, metrics, summary and the
// final terrain. Input problems, bad output locations included, surface as InputError before any
// output is started. A diverging simulation (the step's own checks or the watchdog,
// src/Watchdog.h) stops with DivergenceError and a failed write with OutputError, each after
// closing whole what was written, summary included ("ended" says why). SIGINT or SIGTERM stops
// the run after the current step, outputs whole, "ended": "interrupted".
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "src/Replay.h"
#include "src/Scene.h"

namespace soilbox {

struct RunOptions {
  std::optional<double> duration;     ///< s, overrides the scene's simulation.duration
  std::string framesDir;              ///< empty: no frames
  std::optional<double> fps;          ///< frames per simulated second, overrides the scene
  std::optional<int> width, height;   ///< px, override the scene
  std::string metricsPath;            ///< empty: no metrics CSV
  std::string summaryPath;            ///< empty: no summary JSON
  std::string terrainOutPath;         ///< empty: no ESRI ASCII grid
  std::string particlesOutDir;        ///< empty: no particle snapshots (legacy VTK at the frame rate)
  bool progress = true;               ///< progress lines on the log stream
  /// Threads the run may use, >= 1: 1 runs everything on the calling thread; more draw and write
  /// frames beside the simulation (src/render/FrameWriter.h). Outputs do not depend on it.
  int threads = 1;
  static constexpr int kMaxThreads = 64;
  /// The most steps a run may take (1e12: 31 years of simulated time at 1 ms steps); a duration
  /// over it is refused before it becomes an integer step count.
  static constexpr long kMaxSteps = 1000000000000L;
};

/// Applies the command-line overrides to the scene and checks them. Throws InputError.
SceneConfig applyOverrides(SceneConfig scene, const RunOptions& options);

/// Runs `scene` (overrides already applied) with `replay` and returns the summary JSON.
/// replayName is what the summary records as the replay's source.
nlohmann::json runScene(const SceneConfig& scene, const Replay& replay,
                        const std::string& replayName, const RunOptions& options, std::ostream& log);

}  // namespace soilbox
