#include "src/Runner.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <exception>
#include <memory>
#include <optional>
#include <ostream>

#include "src/InputError.h"
#include "src/Outputs.h"
#include "src/MemoryEstimate.h"
#include "src/OutputFile.h"
#include "src/Simulation.h"
#include "src/StopSignal.h"
#include "src/Watchdog.h"
#include "src/render/Camera.h"
#include "src/render/FrameWriter.h"

namespace soilbox {

namespace {

namespace fs = std::filesystem;

Eigen::Vector3f partColor(vehicle::BodyBox::Part part) {
  switch (part) {
    case vehicle::BodyBox::Part::Chassis: return {0.93f, 0.70f, 0.10f};  // dozer yellow
    case vehicle::BodyBox::Part::Track: return {0.18f, 0.18f, 0.20f};
    case vehicle::BodyBox::Part::Blade: return {0.85f, 0.62f, 0.08f};
    case vehicle::BodyBox::Part::Arm: return {0.40f, 0.40f, 0.42f};
  }
  return {1.0f, 1.0f, 1.0f};
}

// Loose soil tone of the particles (the renderer shades them).
const Eigen::Vector3f kParticleColor{0.72f, 0.58f, 0.40f};

// The times of periodic outputs: k / rate for k = 0, 1, ...
class Cadence {
 public:
  explicit Cadence(double rate) : period_(1.0 / rate) {}
  bool due(double t) const { return t + 1e-9 >= static_cast<double>(next_) * period_; }
  long take() { return next_++; }

 private:
  double period_;
  long next_ = 0;
};

// Frames: a frame writer, a camera and the next frame's time. write() copies what the frame
// shows; with more than one thread it is drawn and encoded beside the next steps.
class FrameSink {
 public:
  FrameSink(const SceneConfig& scene, const std::string& dir, int threads)
      : dir_(dir),
        writer_(scene.output.width, scene.output.height, threads),
        follow_(scene.camera.followDistance, scene.camera.followHeight, scene.camera.fovDeg),
        camera_(scene.camera),
        cadence_(scene.output.fps) {}

  bool due(double t) const { return cadence_.due(t); }

  void write(const Simulation& sim, double dt) {
    FrameScene& scene = writer_.next();
    scene.boxes.clear();
    if (const vehicle::Dozer* dozer = sim.dozer()) {
      for (const vehicle::BodyBox& b : dozer->bodyBoxes())
        scene.boxes.push_back({b.pose, b.halfExtents, partColor(b.part)});
    }
    if (camera_.mode == CameraMode::Follow && sim.dozer()) {
      const vehicle::DozerTelemetry d = sim.dozer()->telemetry();
      scene.view = follow_.update(d.position, d.heading, dt);
    } else {
      scene.view.up = Eigen::Vector3d::UnitZ();
      scene.view.eye = camera_.position;
      scene.view.target = camera_.target;
      scene.view.fovDeg = camera_.fovDeg;
    }
    scene.spheres.clear();
    if (const soil::DemWorld* dem = sim.dem()) {
      const soil::DemState& s = dem->state();
      for (std::size_t i = 0; i < s.position.size(); ++i)
        scene.spheres.push_back({s.position[i], s.radius[i], kParticleColor});
    }
    scene.terrain.capture(sim.grid());
    char name[32];
    std::snprintf(name, sizeof name, "frame_%06ld.png", cadence_.take());
    scene.path = (fs::path(dir_) / name).string();
    writer_.submit();
  }
  /// Waits for the frames still being drawn or written; rethrows a writer's error.
  void finish() { writer_.finish(); }

 private:
  std::string dir_;
  FrameWriter writer_;
  FollowCamera follow_;
  CameraSettings camera_;
  Cadence cadence_;
};

// Particle snapshots: particles_NNNNNN.vtk at the frame rate and particles_final.vtk at the end.
class ParticleSink {
 public:
  ParticleSink(const std::string& dir, double fps) : dir_(dir), cadence_(fps) {}
  bool due(double t) const { return cadence_.due(t); }
  void write(const Simulation& sim) {
    char name[40];
    std::snprintf(name, sizeof name, "particles_%06ld.vtk", cadence_.take());
    writeFinal(sim, name);
  }
  void writeFinal(const Simulation& sim, const char* name = "particles_final.vtk") const {
    static const soil::DemState kNone;
    const soil::DemState& s = sim.dem() ? sim.dem()->state() : kNone;
    writeTextFile((fs::path(dir_) / name).string(), particlesVtk(s, sim.time()));
  }

 private:
  std::string dir_;
  Cadence cadence_;
};

}  // namespace

SceneConfig applyOverrides(SceneConfig scene, const RunOptions& o) {
  if (o.duration) {
    if (!std::isfinite(*o.duration) || *o.duration < 0.0)
      throw InputError("--duration", 0, "expected a duration in seconds >= 0");
    scene.sim.duration = *o.duration;
  }
  if (o.fps) {
    if (!std::isfinite(*o.fps) || *o.fps <= 0.0)
      throw InputError("--fps", 0, "expected a positive number of frames per simulated second");
    scene.output.fps = *o.fps;
  }
  if (o.width) scene.output.width = *o.width;
  if (o.height) scene.output.height = *o.height;
  if (scene.output.width < 16 || scene.output.height < 16 || scene.output.width > 8192 ||
      scene.output.height > 8192)
    throw InputError("--size", 0, "expected WxH with each side between 16 and 8192 pixels");
  return scene;
}

nlohmann::json runScene(const SceneConfig& scene, const Replay& replay,
                        const std::string& replayName, const RunOptions& options, std::ostream& log) {
  using Clock = std::chrono::steady_clock;
  if (options.threads < 1 || options.threads > RunOptions::kMaxThreads)
    throw InputError("--threads", 0,
                     "expected a thread count from 1 to " + std::to_string(RunOptions::kMaxThreads));
  // duration / step, range-checked before it becomes a step count.
  const double stepRatio = scene.sim.duration / scene.sim.step;
  if (!(stepRatio <= static_cast<double>(RunOptions::kMaxSteps)))
    throw InputError(options.duration ? "--duration" : scene.sourcePath, 0,
                     "the duration is " + std::to_string(stepRatio) + " steps of " +
                         std::to_string(scene.sim.step) + " s; expected at most " +
                         std::to_string(RunOptions::kMaxSteps) + " steps");
  const long totalSteps = static_cast<long>(std::llround(stepRatio));
  checkMemory(scene, !options.framesDir.empty());  // before anything large is allocated
  Simulation sim(scene, replay);  // builds the grid: input errors surface before any output

  // Every output location is checked and opened before the first step (OutputFile's rule).
  std::unique_ptr<OutputFile> summaryFile, terrainFile;
  if (!options.summaryPath.empty()) summaryFile = std::make_unique<OutputFile>(options.summaryPath, true);
  if (!options.terrainOutPath.empty()) terrainFile = std::make_unique<OutputFile>(options.terrainOutPath, true);
  std::unique_ptr<MetricsWriter> metrics;
  if (!options.metricsPath.empty()) metrics = std::make_unique<MetricsWriter>(options.metricsPath);
  std::unique_ptr<FrameSink> frames;
  if (!options.framesDir.empty()) {
    OutputFile::prepareFolder(options.framesDir);
    frames = std::make_unique<FrameSink>(scene, options.framesDir, options.threads);
  }
  std::unique_ptr<ParticleSink> particles;
  if (!options.particlesOutDir.empty()) {
    OutputFile::prepareFolder(options.particlesOutDir);
    particles = std::make_unique<ParticleSink>(options.particlesOutDir, scene.output.fps);
  }
  // A frame writer's error is a failed write of the frames folder.
  const auto framesDo = [&](const auto& what) {
    try {
      what();
    } catch (const OutputError&) {
      throw;
    } catch (const std::runtime_error& e) {
      throw OutputError(options.framesDir, e.what());
    }
  };

  const StopSignal stop;
  const auto start = Clock::now();
  auto lastReport = start;
  const auto wall = [&start] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  std::string ended = "done";
  std::exception_ptr failure;  // a divergence or a failed write, rethrown once the outputs are closed
  try {
    if (frames) {
      StageTimer timer(sim.profile(), Stage::Render);
      framesDo([&] { frames->write(sim, 0.0); });
    }
    if (particles) particles->write(sim);
    while (sim.steps() < totalSteps) {
      sim.step();
      if (metrics) {  // a run without --metrics pays nothing here, not even the clock
        StageTimer timer(sim.profile(), Stage::Metrics);
        metrics->write(sim);
      }
      // After the metrics row, so that the row of a breached step shows what broke.
      if (const std::optional<WatchdogBreach> breach = checkState(sim))
        throw DivergenceError(sim.steps(), sim.time(), breach->stage, breach->what);
      if (frames && frames->due(sim.time())) {
        StageTimer timer(sim.profile(), Stage::Render);
        framesDo([&] { frames->write(sim, 1.0 / scene.output.fps); });
      }
      if (particles && particles->due(sim.time())) {
        StageTimer timer(sim.profile(), Stage::Metrics);
        particles->write(sim);
      }
      if (stop.requested()) {
        ended = "interrupted";
        log << "soilbox: signal " << stop.signal() << ": stopping after step " << sim.steps()
            << " (t = " << sim.time() << " s)" << std::endl;
        break;
      }
      if (options.progress && Clock::now() - lastReport > std::chrono::seconds(2)) {
        lastReport = Clock::now();
        const double w = wall();
        log << "soilbox: t = " << sim.time() << " / " << scene.sim.duration << " s ("
            << (100 * sim.steps() / std::max(1L, totalSteps)) << "%), real-time factor "
            << (w > 0 ? sim.time() / w : 0.0) << std::endl;
      }
    }
    if (frames) {
      StageTimer timer(sim.profile(), Stage::Render);
      framesDo([&] { frames->finish(); });
    }
  } catch (const DivergenceError& e) {
    ended = std::string("diverged: ") + e.what();
    failure = std::current_exception();
  } catch (const OutputError& e) {
    ended = std::string("write failed: ") + e.what();
    failure = std::current_exception();
  }
  // Close what was written whole. After a failure a second error must not hide the first; a
  // failure while closing (a full disk at the terrain) is itself the run's end.
  const auto close = [&](const auto& what) {
    if (failure) {
      try {
        what();
      } catch (const std::exception&) {
      }
      return;
    }
    try {
      what();
    } catch (const OutputError& e) {
      ended = std::string("write failed: ") + e.what();
      failure = std::current_exception();
    }
  };
  if (failure) close([&] { if (frames) frames->finish(); });
  close([&] { if (metrics) metrics->commit(); });
  close([&] { if (particles) particles->writeFinal(sim); });
  close([&] {
    if (terrainFile) {
      terrainFile->write(esriAsciiGrid(sim.grid()));
      terrainFile->commit();
    }
  });
  nlohmann::json summary = makeSummary(sim, wall(), replayName);
  summary["ended"] = ended;
  close([&] {
    if (summaryFile) {
      summaryFile->write(summary.dump(2) + "\n");
      summaryFile->commit();
    }
  });
  if (failure) std::rethrow_exception(failure);
  return summary;
}

}  // namespace soilbox
