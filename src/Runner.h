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
  std::optional<double> duration;    ///< s, overrides the scene's simulation.duration
  std::string framesDir;             ///< empty: no frames
  std::optional<double> fps;         ///< frames per simulated second, overrides the scene
  std::optional<int> width, height;  ///< px, override the scene
  std::string metricsPath;           ///< empty: no metrics CSV
  std::string summaryPath;           ///< empty: no summary JSON
  std::string terrainOutPath;        ///< empty: no ESRI ASCII grid
  std::string
      particlesOutDir;  ///< empty: no particle snapshots (legacy VTK and .vtp + .pvd at the frame rate)
  std::string terrainSeriesDir;      ///< empty: no height-field series (.vti + .pvd at the frame rate)
  std::string videoPath;             ///< empty: no video (.mp4 or .gif through ffmpeg)
  std::optional<CameraMode> camera;  ///< overrides the scene's camera mode (--camera)
  bool readout = false;              ///< time, speed, slip, blade force, particles on each frame
  bool antialias = true;             ///< 4x multisampling (--no-aa: about half the render cost)
  bool progress = true;              ///< progress lines on the log stream
  /// s, write the whole state to checkpointPath once the simulated time reaches this (the run goes on)
  std::optional<double> checkpointAt;
  std::string checkpointPath;
  /// Start from this checkpoint (written by the same build, scene, replay and options) instead of
  /// the scene's initial state; outputs cover the time from the checkpoint on.
  std::string resumePath;
  bool verbose = false;  ///< progress lines add blade force, particles, mass drift, speed
  /// Threads the run may use, >= 1: 1 runs everything on the calling thread; more draw and write
  /// frames beside the simulation (src/render/FrameWriter.h). Outputs do not depend on it.
  int threads = 1;
  static constexpr int kMaxThreads = 64;
  /// The most steps a run may take (1e12: 31 years of simulated time at 1 ms steps); a duration
  /// over it is refused before it becomes an integer step count.
  static constexpr long kMaxSteps = 1000000000000L;
};

/// s, simulated time a run goes on after its replay's last event when neither the scene nor
/// --duration sets a duration: long enough for a released machine to stop and the soil it moved
/// to settle (the avalanche at the default step relaxes a berm's slope within about 2 s).
inline constexpr double kReplaySettle = 5.0;

/// Simulated time of a run: the scene's (or --duration's) duration when one of them set it, else
/// the replay's last event plus kReplaySettle (a scene without a replay: the scene's default).
double runDuration(const SceneConfig& scene, const Replay& replay);
class Simulation;
/// The progress line: simulated time of the run's duration (s, one decimal), share done,
/// elapsed wall time and the ETA at the rate so far (m:ss), the real-time factor; verbose adds
/// the blade force, live particles, mass drift and forward speed.
std::string progressLine(const Simulation& sim, double duration, long totalSteps, double wallSeconds,
                         bool verbose);

/// Applies the command-line overrides to the scene and checks them. Throws InputError.
SceneConfig applyOverrides(SceneConfig scene, const RunOptions& options);

/// Runs `scene` (overrides already applied) with `replay` and returns the summary JSON.
/// replayName is what the summary records as the replay's source.
nlohmann::json runScene(const SceneConfig& scene, const Replay& replay, const std::string& replayName,
                        const RunOptions& options, std::ostream& log);

}  // namespace soilbox
