#include "src/Runner.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <memory>
#include <optional>
#include <ostream>

#include "src/Checkpoint.h"
#include "src/InputError.h"
#include "src/MemoryEstimate.h"
#include "src/OutputFile.h"
#include "src/Outputs.h"
#include "src/Simulation.h"
#include "src/StopSignal.h"
#include "src/SurfaceFile.h"
#include "src/VtkSeries.h"
#include "src/Watchdog.h"
#include "src/render/Camera.h"
#include "src/render/FrameWriter.h"
#include "src/render/Machine.h"
#include "src/render/Video.h"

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

// Loose soil tone of the particles (the renderer shades them); each particle's tone is
// varied by up to +-8 % by its id, so neighbours are told apart and the pile has grain.
const Eigen::Vector3f kParticleColor{0.74f, 0.58f, 0.38f};
float particleShade(std::uint32_t id) {
  std::uint32_t h = id * 2654435761u;
  h ^= h >> 15;
  return 0.92f + 0.16f * static_cast<float>(h & 0xffff) / 65535.0f;
}
const Eigen::Vector3f kWallColor{0.70f, 0.82f, 0.95f};
// Bare steel of a soil bin's tools.
const Eigen::Vector3f kToolColor{0.55f, 0.57f, 0.60f};
constexpr float kWallAlpha = 0.22f;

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

// Frames (and the video): a frame writer, a camera and the next frame's time. write() copies what
// the frame shows, reading the simulation through sim.grid(), sim.dozer(), sim.dem() and
// sim.lastStep() here only; with more than one thread it is drawn and encoded beside the next
// steps.
class FrameSink {
 public:
  FrameSink(const SceneConfig& scene, const std::string& dir, VideoPipe* video, int threads, bool readout,
            bool antialias, const soil::HeightGrid& initialGrid)
      : dir_(dir),
        writer_(scene.output.width, scene.output.height, threads, video),
        camera_(scene.camera),
        readout_(readout),
        antialias_(antialias),
        cadence_(scene.output.fps) {
    if (camera_.mode != CameraMode::Fixed && scene.dozer)
      rig_.emplace(preset(camera_.mode), camera_.followDistance, camera_.followHeight, camera_.fovDeg);
    TerrainSnapshot first;
    first.capture(initialGrid);
    initial_ = std::make_shared<const std::vector<double>>(std::move(first.height));
  }

  bool due(double t) const { return cadence_.due(t); }
  void skipTo(double t) { cadence_.skipTo(t); }
  void write(const Simulation& sim, double dt) {
    FrameScene& scene = writer_.next();
    scene.boxes.clear();
    std::optional<RigTarget> target;
    if (const vehicle::Dozer* dozer = sim.dozer()) {
      const std::vector<vehicle::BodyBox> parts = dozer->bodyBoxes();
      appendMachine(parts, scene.boxes);
      for (const vehicle::BodyBox& b : parts)
        if (b.part == vehicle::BodyBox::Part::Blade) {
          RigTarget t;
          t.bladeCenter = b.pose.translation();
          t.bladeEdge = b.pose * Eigen::Vector3d(0.0, 0.0, -b.halfExtents.z());
          t.heading = dozer->telemetry().heading;
          target = t;
        }
    }
    for (const soil::NamedTool& tool : sceneToolShapes(sim.scene().tools, sim.time())) {
      RenderBox b;
      b.pose = tool.shape.pose;
      b.halfExtents = tool.shape.halfExtents;
      b.color = kToolColor;
      scene.boxes.push_back(b);
    }
    if (rig_ && target) {
      scene.view = rig_->update(*target, dt);
    } else {
      scene.view.up = Eigen::Vector3d::UnitZ();
      scene.view.orthographic = false;
      scene.view.eye = camera_.position;
      scene.view.target = camera_.target;
      scene.view.fovDeg = camera_.fovDeg;
    }
    scene.spheres.clear();
    if (const soil::DemWorld* dem = sim.dem()) {
      const soil::DemState& s = dem->state();
      for (std::size_t i = 0; i < s.position.size(); ++i)
        scene.spheres.push_back({s.position[i], s.radius[i], kParticleColor * particleShade(s.id[i])});
      appendWalls(*dem, sim.grid(), scene.boxes);
    }
    scene.terrain.capture(sim.grid());
    scene.options.initialSurface = initial_;
    scene.options.gridLines = true;
    scene.options.antialias = antialias_;
    scene.options.readout = readout_ ? readoutText(sim) : std::string();
    const long k = cadence_.take();
    scene.path.clear();
    if (!dir_.empty()) {
      char name[32];
      std::snprintf(name, sizeof name, "frame_%06ld.png", k);
      scene.path = (fs::path(dir_) / name).string();
    }
    writer_.submit();
  }
  /// Waits for the frames still being drawn or written; rethrows a writer's error.
  void finish() { writer_.finish(); }

 private:
  static CameraPreset preset(CameraMode m) {
    switch (m) {
      case CameraMode::Side:
        return CameraPreset::Side;
      case CameraMode::Blade:
        return CameraPreset::Blade;
      case CameraMode::Top:
        return CameraPreset::Top;
      default:
        return CameraPreset::Follow;
    }
  }

  // Standing walls, see-through; a plane is drawn as a thin slab over the site's extent.
  static void appendWalls(const soil::DemWorld& dem, const soil::HeightGrid& grid,
                          std::vector<RenderBox>& out) {
    const std::vector<soil::Wall>& walls = dem.walls();
    const std::vector<std::uint8_t>& active = dem.state().wallActive;
    for (std::size_t w = 0; w < walls.size(); ++w) {
      if (w < active.size() && !active[w]) continue;
      const soil::Wall& wall = walls[w];
      RenderBox b;
      b.pose = Eigen::Isometry3d::Identity();
      b.pose.translation() = wall.center;
      b.color = kWallColor;
      b.alpha = kWallAlpha;
      if (wall.kind == soil::WallKind::Box) {
        b.pose.linear() = wall.rotation;
        b.halfExtents = wall.halfExtents;
      } else if (wall.kind == soil::WallKind::Cylinder) {
        b.shape = RenderBox::Shape::Cylinder;
        b.pose.linear() =
            Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitY(), wall.axis).toRotationMatrix();
        b.halfExtents = Eigen::Vector3d(wall.radius, wall.halfHeight, wall.radius);
      } else {
        // The slab's z is the plane's normal; it spans the site, centred where the normal through
        // the site's centre meets the plane.
        const soil::GridSpec& g = grid.spec();
        const Eigen::Vector3d n = wall.axis.normalized();
        const Eigen::Vector3d mid(g.x0 + 0.5 * g.nx * g.dx, g.y0 + 0.5 * g.ny * g.dx, wall.center.z());
        b.pose.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), n).toRotationMatrix();
        b.pose.translation() = mid - n * n.dot(mid - wall.center);
        // Across the site horizontally; a standing plane reaches 1 m above and below its point.
        const double half = 0.5 * std::hypot(g.nx * g.dx, g.ny * g.dx);
        b.halfExtents = Eigen::Vector3d(half, half, 0.01);
        for (int k = 0; k < 2; ++k)
          if (std::fabs(b.pose.linear().col(k).z()) > 0.5) b.halfExtents[k] = 1.0;
      }
      out.push_back(b);
    }
  }

  // The corner readout: simulated figures only, so frames stay deterministic.
  static std::string readoutText(const Simulation& sim) {
    char text[256];
    int n = std::snprintf(text, sizeof text, "t %6.2f s", sim.time());
    if (const vehicle::Dozer* dozer = sim.dozer()) {
      const vehicle::DozerTelemetry d = dozer->telemetry();
      const Eigen::Vector3d& f = sim.lastStep().bladeLoad.force;
      n +=
          std::snprintf(text + n, sizeof text - n, "\nspeed %5.2f m/s\nslip L %4.2f  R %4.2f\nblade %6.1f kN",
                        d.forwardSpeed, d.tracks[0].slip, d.tracks[1].slip, 1e-3 * std::hypot(f.x(), f.y()));
    }
    if (const soil::DemWorld* dem = sim.dem())
      std::snprintf(text + n, sizeof text - n, "\nparticles %d", static_cast<int>(dem->particleCount()));
    return text;
  }

  std::string dir_;
  FrameWriter writer_;
  std::optional<CameraRig> rig_;
  CameraSettings camera_;
  bool readout_;
  bool antialias_;
  Cadence cadence_;
  std::shared_ptr<const std::vector<double>> initial_;
};

// Particle snapshots: particles_NNNNNN.vtk at the frame rate and particles_final.vtk at the end;
// beside each numbered one particles_NNNNNN.vtp, indexed with its time in particles.pvd.
class ParticleSink {
 public:
  ParticleSink(const std::string& dir, double fps, double settleSpeed)
      : dir_(dir),
        cadence_(fps),
        settleSpeed_(settleSpeed),
        index_((fs::path(dir) / "particles.pvd").string()) {}
  bool due(double t) const { return cadence_.due(t); }
  void skipTo(double t) { cadence_.skipTo(t); }
  void write(const Simulation& sim) {
    const long k = cadence_.take();
    char name[40];
    std::snprintf(name, sizeof name, "particles_%06ld.vtk", k);
    writeFinal(sim, name);
    static const soil::DemState kNone;
    const soil::DemState& s = sim.dem() ? sim.dem()->state() : kNone;
    std::snprintf(name, sizeof name, "particles_%06ld.vtp", k);
    writeTextFile((fs::path(dir_) / name).string(), particlesVtp(s, sim.time(), newAbove_, settleSpeed_));
    index_.add(sim.time(), name);
    // Ids grow along the arrays: the last is the newest, and the next snapshot's new ones lie above it.
    if (!s.id.empty()) newAbove_ = std::max<std::int64_t>(newAbove_, s.id.back());
  }
  void writeFinal(const Simulation& sim, const char* name = "particles_final.vtk") const {
    static const soil::DemState kNone;
    const soil::DemState& s = sim.dem() ? sim.dem()->state() : kNone;
    writeTextFile((fs::path(dir_) / name).string(), particlesVtk(s, sim.time()));
  }

 private:
  std::string dir_;
  Cadence cadence_;
  double settleSpeed_;
  PvdIndex index_;
  std::int64_t newAbove_ = -1;  // the newest id of the last snapshot (-1: none yet, all are new)
};

// The height field at the frame rate: terrain_NNNNNN.vti, indexed in terrain.pvd.
class TerrainSeriesSink {
 public:
  TerrainSeriesSink(const std::string& dir, double fps, const soil::HeightGrid& initial)
      : dir_(dir), cadence_(fps), index_((fs::path(dir) / "terrain.pvd").string()) {
    TerrainSnapshot t;
    t.capture(initial);
    initial_ = std::move(t.height);
  }
  bool due(double t) const { return cadence_.due(t); }
  void skipTo(double t) { cadence_.skipTo(t); }
  void write(const Simulation& sim) {
    char name[40];
    std::snprintf(name, sizeof name, "terrain_%06ld.vti", cadence_.take());
    writeTextFile((fs::path(dir_) / name).string(), terrainVti(sim.grid(), initial_, sim.time()));
    index_.add(sim.time(), name);
  }

 private:
  std::string dir_;
  Cadence cadence_;
  PvdIndex index_;
  std::vector<double> initial_;
};

// m:ss, or h:mm:ss from an hour on.
std::string wallClock(double seconds) {
  const long s = std::lround(std::max(0.0, seconds));
  char buf[32];
  if (s >= 3600)
    std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", s / 3600, s / 60 % 60, s % 60);
  else
    std::snprintf(buf, sizeof buf, "%ld:%02ld", s / 60, s % 60);
  return buf;
}

}  // namespace

std::string progressLine(const Simulation& sim, double duration, long totalSteps, double wallSeconds,
                         bool verbose) {
  const double done = totalSteps > 0 ? static_cast<double>(sim.steps()) / totalSteps : 1.0;
  const double eta = done > 0.0 ? wallSeconds * (1.0 - done) / done : 0.0;
  char buf[256];
  int n =
      std::snprintf(buf, sizeof buf, "soilbox: t %.1f / %.1f s (%.0f%%), elapsed %s, ETA %s, %.2fx real time",
                    sim.time(), duration, 100.0 * done, wallClock(wallSeconds).c_str(),
                    wallClock(eta).c_str(), wallSeconds > 0.0 ? sim.time() / wallSeconds : 0.0);
  if (verbose) {
    const Eigen::Vector3d& f = sim.lastStep().bladeLoad.force;
    n += std::snprintf(buf + n, sizeof buf - n, ", blade %.1f kN, particles %d, mass drift %.1e",
                       1e-3 * std::hypot(f.x(), f.y()), sim.dem() ? sim.dem()->particleCount() : 0,
                       sim.lastStep().massDrift);
    if (const vehicle::Dozer* d = sim.dozer())
      std::snprintf(buf + n, sizeof buf - n, ", speed %.2f m/s", d->telemetry().forwardSpeed);
  }
  return buf;
}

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
  if (o.camera) scene.camera.mode = *o.camera;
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

nlohmann::json runScene(const SceneConfig& scene, const Replay& replay, const std::string& replayName,
                        const RunOptions& options, std::ostream& log) {
  using Clock = std::chrono::steady_clock;
  if (options.threads < 1 || options.threads > RunOptions::kMaxThreads)
    throw InputError("--threads", 0,
                     "expected a thread count from 1 to " + std::to_string(RunOptions::kMaxThreads));
  // duration / step, range-checked before it becomes a step count.
  const double duration = runDuration(scene, replay);
  const double stepRatio = duration / scene.sim.step;
  if (!(stepRatio <= static_cast<double>(RunOptions::kMaxSteps)))
    throw InputError(options.duration ? "--duration" : scene.sourcePath, 0,
                     "the duration is " + std::to_string(stepRatio) + " steps of " +
                         std::to_string(scene.sim.step) + " s; expected at most " +
                         std::to_string(RunOptions::kMaxSteps) + " steps");
  const long totalSteps = static_cast<long>(std::llround(stepRatio));
  const bool drawsFrames = !options.framesDir.empty() || !options.videoPath.empty();
  checkMemory(scene, drawsFrames);  // before anything large is allocated
  Simulation sim(scene, replay);    // builds the grid: input errors surface before any output
  // The scene's initial grid is the reference of the frames' colours and of the terrain series, in
  // a run resumed from a checkpoint too (a copy, taken only then: its grid is the checkpoint's).
  std::optional<soil::HeightGrid> initialCopy;
  if (!options.resumePath.empty() && (drawsFrames || !options.terrainSeriesDir.empty()))
    initialCopy.emplace(sim.grid());
  if (!options.resumePath.empty()) readCheckpoint(options.resumePath, sim);
  const soil::HeightGrid& initialGrid = initialCopy ? *initialCopy : sim.grid();
  long checkpointStep = -1;
  std::unique_ptr<OutputFile> checkpointFile;  // its location is checked now, like every output's
  if (options.checkpointAt) {
    if (!std::isfinite(*options.checkpointAt) || *options.checkpointAt < sim.time() ||
        *options.checkpointAt > duration)
      throw InputError("--checkpoint-at", 0,
                       "expected a time in seconds between the run's start and its end (" +
                           std::to_string(duration) + " s)");
    checkpointStep = static_cast<long>(std::llround(*options.checkpointAt / scene.sim.step));
    checkpointFile = std::make_unique<OutputFile>(options.checkpointPath, true);
  }

  // Every output location is checked and opened before the first step (OutputFile's rule).
  std::unique_ptr<OutputFile> summaryFile, terrainFile, terrainSidecar;
  if (!options.summaryPath.empty()) summaryFile = std::make_unique<OutputFile>(options.summaryPath, true);
  if (!options.terrainOutPath.empty()) {
    terrainFile = std::make_unique<OutputFile>(options.terrainOutPath, true);
    if (isPng16Path(options.terrainOutPath))  // PNG16 and its sidecar (src/SurfaceFile.h)
      terrainSidecar = std::make_unique<OutputFile>(options.terrainOutPath + ".json", true);
  }
  std::unique_ptr<MetricsWriter> metrics;
  if (!options.metricsPath.empty())
    metrics = std::make_unique<MetricsWriter>(options.metricsPath, scene.tools);
  std::unique_ptr<VideoPipe> video;
  if (!options.videoPath.empty()) {
    if (!VideoPipe::supportedPath(options.videoPath))
      throw InputError(options.videoPath, 0, "expected a video file ending in .mp4 or .gif");
    const std::string ffmpeg = VideoPipe::findFfmpeg();
    if (ffmpeg.empty())
      throw InputError("--video", 0,
                       "ffmpeg was not found on PATH; install it (Debian: apt-get install ffmpeg) or "
                       "leave out --video");
    prepareParent(options.videoPath);
    video = std::make_unique<VideoPipe>(ffmpeg, options.videoPath, scene.output.width, scene.output.height,
                                        scene.output.fps);
  }
  std::unique_ptr<FrameSink> frames;
  if (drawsFrames) {
    if (!options.framesDir.empty()) OutputFile::prepareFolder(options.framesDir);
    frames = std::make_unique<FrameSink>(scene, options.framesDir, video.get(), options.threads,
                                         options.readout, options.antialias, initialGrid);
  }
  std::unique_ptr<ParticleSink> particles;
  if (!options.particlesOutDir.empty()) {
    OutputFile::prepareFolder(options.particlesOutDir);
    particles = std::make_unique<ParticleSink>(options.particlesOutDir, scene.output.fps,
                                               scene.particles.hybrid.settleSpeed);
  }
  std::unique_ptr<TerrainSeriesSink> terrainSeries;
  if (!options.terrainSeriesDir.empty()) {
    OutputFile::prepareFolder(options.terrainSeriesDir);
    terrainSeries =
        std::make_unique<TerrainSeriesSink>(options.terrainSeriesDir, scene.output.fps, initialGrid);
  }
  // A frame writer's error is a failed write of the frames (the folder, or the video).
  const std::string framesName = !options.framesDir.empty() ? options.framesDir : options.videoPath;
  const auto framesDo = [&](const auto& what) {
    try {
      what();
    } catch (const OutputError&) {
      throw;
    } catch (const std::runtime_error& e) {
      throw OutputError(framesName, e.what());
    }
  };
  const auto saveCheckpoint = [&] {
    checkpointFile->write(checkpointBytes(sim));
    checkpointFile->commit();
  };

  const StopSignal stop;
  const auto start = Clock::now();
  auto lastReport = start;
  const auto wall = [&start] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  std::string ended = "done";
  std::exception_ptr failure;  // a divergence or a failed write, rethrown once the outputs are closed
  try {
    if (options.resumePath.empty()) {
      if (frames) {
        StageTimer timer(sim.profile(), Stage::Render);
        framesDo([&] { frames->write(sim, 0.0); });
      }
      if (particles) particles->write(sim);
      if (terrainSeries) terrainSeries->write(sim);
    } else {
      if (frames) frames->skipTo(sim.time());
      if (particles) particles->skipTo(sim.time());
      if (terrainSeries) terrainSeries->skipTo(sim.time());
    }
    while (sim.steps() < totalSteps) {
      if (sim.steps() == checkpointStep) saveCheckpoint();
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
      if (terrainSeries && terrainSeries->due(sim.time())) {
        StageTimer timer(sim.profile(), Stage::Metrics);
        terrainSeries->write(sim);
      }
      if (stop.requested()) {
        ended = "interrupted";
        log << "soilbox: signal " << stop.signal() << ": stopping after step " << sim.steps()
            << " (t = " << sim.time() << " s)" << std::endl;
        break;
      }
      if (options.progress && Clock::now() - lastReport > std::chrono::seconds(2)) {
        lastReport = Clock::now();
        log << progressLine(sim, duration, totalSteps, wall(), options.verbose) << std::endl;
      }
    }
    if (sim.steps() == checkpointStep) saveCheckpoint();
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
      } catch (const std::exception&) {}
      return;
    }
    try {
      what();
    } catch (const OutputError& e) {
      ended = std::string("write failed: ") + e.what();
      failure = std::current_exception();
    }
  };
  if (failure)
    close([&] {
      if (frames) frames->finish();
    });
  close([&] { frames.reset(); });
  close([&] {
    if (video) video->close();
  });
  close([&] {
    if (metrics) metrics->commit();
  });
  close([&] {
    if (particles) particles->writeFinal(sim);
  });
  close([&] {
    if (!terrainFile) return;
    if (terrainSidecar) {
      const Png16Surface png = png16Surface(sim.grid());
      terrainSidecar->write(png.sidecar);
      terrainSidecar->commit();
      terrainFile->write(std::string(png.png.begin(), png.png.end()));
    } else {
      terrainFile->write(esriAsciiGrid(sim.grid()));
    }
    terrainFile->commit();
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
