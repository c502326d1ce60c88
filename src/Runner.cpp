#include "src/Runner.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <ostream>

#include "src/Checkpoint.h"
#include "src/InputError.h"
#include "src/Outputs.h"
#include "src/Simulation.h"
#include "src/render/Camera.h"
#include "src/render/FrameWriter.h"

namespace soilbox {

namespace {

namespace fs = std::filesystem;

// Creates the folder that will hold `path` (a file) so that outputs can be opened.
void prepareParent(const std::string& path) {
  const fs::path parent = fs::path(path).parent_path();
  std::error_code ec;
  if (!parent.empty()) fs::create_directories(parent, ec);
  if (ec) throw InputError(path, 0, "cannot create the folder " + parent.string() + ": " + ec.message());
}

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
  /// Passes the times up to t (a resumed run: the run that saved the state wrote those).
  void skipTo(double t) {
    while (due(t)) take();
  }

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
  void skipTo(double t) { cadence_.skipTo(t); }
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
  void skipTo(double t) { cadence_.skipTo(t); }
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
    scene.sim.durationSet = true;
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

double runDuration(const SceneConfig& scene, const Replay& replay) {
  if (scene.sim.durationSet || replay.events().empty()) return scene.sim.duration;
  return replay.endTime() + kReplaySettle;
}

nlohmann::json runScene(const SceneConfig& scene, const Replay& replay,
                        const std::string& replayName, const RunOptions& options, std::ostream& log) {
  using Clock = std::chrono::steady_clock;
  if (options.threads < 1 || options.threads > RunOptions::kMaxThreads)
    throw InputError("--threads", 0,
                     "expected a thread count from 1 to " + std::to_string(RunOptions::kMaxThreads));
  Simulation sim(scene, replay);  // builds the grid: input errors surface before any output
  if (!options.resumePath.empty()) readCheckpoint(options.resumePath, sim);
  long checkpointStep = -1;
  if (options.checkpointAt) {
    if (!std::isfinite(*options.checkpointAt) || *options.checkpointAt < sim.time() ||
        *options.checkpointAt > scene.sim.duration)
      throw InputError("--checkpoint-at", 0,
                       "expected a time in seconds between the run's start and its end (" +
                           std::to_string(scene.sim.duration) + " s)");
    checkpointStep = static_cast<long>(std::llround(*options.checkpointAt / scene.sim.step));
    prepareParent(options.checkpointPath);
  }

  for (const std::string* p : {&options.metricsPath, &options.summaryPath, &options.terrainOutPath})
    if (!p->empty()) prepareParent(*p);
  std::unique_ptr<FrameSink> frames;
  if (!options.framesDir.empty()) {
    std::error_code ec;
    fs::create_directories(options.framesDir, ec);
    if (ec) throw InputError(options.framesDir, 0, "cannot create the frames folder: " + ec.message());
    frames = std::make_unique<FrameSink>(scene, options.framesDir, options.threads);
  }
  std::unique_ptr<ParticleSink> particles;
  if (!options.particlesOutDir.empty()) {
    std::error_code ec;
    fs::create_directories(options.particlesOutDir, ec);
    if (ec)
      throw InputError(options.particlesOutDir, 0, "cannot create the particles folder: " + ec.message());
    particles = std::make_unique<ParticleSink>(options.particlesOutDir, scene.output.fps);
  }
  std::unique_ptr<MetricsWriter> metrics;
  if (!options.metricsPath.empty()) metrics = std::make_unique<MetricsWriter>(options.metricsPath, scene.tools);

  const double duration = runDuration(scene, replay);
  const long totalSteps = static_cast<long>(std::llround(duration / scene.sim.step));
  const auto start = Clock::now();
  auto lastReport = start;
  const auto wall = [&start] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  try {
    if (options.resumePath.empty()) {
      if (frames) {
        StageTimer timer(sim.profile(), Stage::Render);
        frames->write(sim, 0.0);
      }
      if (particles) particles->write(sim);
    } else {
      if (frames) frames->skipTo(sim.time());
      if (particles) particles->skipTo(sim.time());
    }
    while (sim.steps() < totalSteps) {
      if (sim.steps() == checkpointStep) writeCheckpoint(options.checkpointPath, sim);
      sim.step();
      if (metrics) {  // a run without --metrics pays nothing here, not even the clock
        StageTimer timer(sim.profile(), Stage::Metrics);
        metrics->write(sim);
      }
      if (frames && frames->due(sim.time())) {
        StageTimer timer(sim.profile(), Stage::Render);
        frames->write(sim, 1.0 / scene.output.fps);
      }
      if (particles && particles->due(sim.time())) {
        StageTimer timer(sim.profile(), Stage::Metrics);
        particles->write(sim);
      }
      if (options.progress && Clock::now() - lastReport > std::chrono::seconds(2)) {
        lastReport = Clock::now();
        const double w = wall();
        log << "soilbox: t = " << sim.time() << " / " << duration << " s ("
            << (100 * sim.steps() / std::max(1L, totalSteps)) << "%), real-time factor "
            << (w > 0 ? sim.time() / w : 0.0) << std::endl;
      }
    }
    if (sim.steps() == checkpointStep) writeCheckpoint(options.checkpointPath, sim);
    if (frames) {
      StageTimer timer(sim.profile(), Stage::Render);
      frames->finish();
    }
  } catch (const DivergenceError&) {
    if (metrics) metrics->flush();
    // Keep the frames up to the divergence; a frame error now must not hide the divergence.
    try {
      if (frames) frames->finish();
    } catch (const std::exception&) {
    }
    throw;
  }
  metrics.reset();
  if (particles) particles->writeFinal(sim);
  nlohmann::json summary = makeSummary(sim, wall(), replayName);
  if (!options.terrainOutPath.empty())
    writeTextFile(options.terrainOutPath, esriAsciiGrid(sim.grid()));
  if (!options.summaryPath.empty()) writeTextFile(options.summaryPath, summary.dump(2) + "\n");
  return summary;
}

}  // namespace soilbox
