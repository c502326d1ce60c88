// The soilbox command line: run, check, regress. Exit codes: 0 done, 1 internal error, 2 bad
// input or usage, 3 the simulation diverged, 4 a regression case fell outside its tolerance,
// 5 an output could not be written, 130 stopped by SIGINT or SIGTERM (outputs whole).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "src/InputError.h"
#include "src/MemoryEstimate.h"
#include "src/OutputFile.h"
#include "src/Regress.h"
#include "src/Runner.h"
#include "src/SceneLoader.h"
#include "src/Simulation.h"
#include "src/TerrainBuilder.h"

using namespace soilbox;

namespace {

// The scene named on the command line, or the built-in default; and its replay.
struct LoadedInput {
  SceneConfig scene;
  Replay replay;
  std::string replayName;
};

LoadedInput loadInput(const std::string& scenePath, const std::string& replayPath,
                      const std::vector<std::string>& settings) {
  LoadedInput in{scenePath.empty() ? defaultScene(settings) : loadScene(scenePath, settings), Replay{}, {}};
  in.replayName = !replayPath.empty() ? replayPath : in.scene.replayPath;
  if (!in.replayName.empty()) {
    in.replay = Replay::load(in.replayName);
  } else if (scenePath.empty()) {
    in.replayName = "<builtin push>";
    in.replay = Replay::parse(builtinPushReplay(), in.replayName);
  }
  return in;
}

// One side of WxH: decimal digits only, range-checked (no overflow into a small number).
int parseSide(const std::string& text, const std::string& size) {
  int v = 0;
  const char* end = text.data() + text.size();
  const auto r = std::from_chars(text.data(), end, v);
  if (text.empty() || text[0] == '-' || text[0] == '+' || r.ec != std::errc() || r.ptr != end)
    throw InputError("--size", 0, "expected WxH in pixels (for example 1280x720), got '" + size + "'");
  return v;
}

void parseSize(const std::string& size, RunOptions& o) {
  const std::size_t x = size.find_first_of("xX");
  if (x == std::string::npos)
    throw InputError("--size", 0, "expected WxH in pixels (for example 1280x720), got '" + size + "'");
  o.width = parseSide(size.substr(0, x), size);
  o.height = parseSide(size.substr(x + 1), size);
}

// A usage error as one line on stderr: CLI11's message, with its line breaks folded.
int usageError(const CLI::ParseError& e) {
  std::string what = e.what();
  for (char& c : what)
    if (c == '\n' || c == '\r') c = ' ';
  while (!what.empty() && what.back() == ' ') what.pop_back();
  std::fprintf(stderr, "soilbox: error: %s (see soilbox --help)\n", what.c_str());
  return 2;
}

void parseCheckpoint(const std::vector<std::string>& args, RunOptions& o) {
  char* end = nullptr;
  const double t = std::strtod(args[0].c_str(), &end);
  if (end == args[0].c_str() || *end != '\0')
    throw InputError("--checkpoint-at", 0, "expected a time in seconds and a file, got '" + args[0] + "'");
  o.checkpointAt = t;
  o.checkpointPath = args[1];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Soilbox: a tracked dozer cutting and pushing deformable soil, headless"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("soilbox ") + SOILBOX_VERSION);

  std::string scenePath, replayPath, fidelity, size, casesPath, junit;
  RunOptions options;
  double duration = -1.0, fps = -1.0;
  bool quiet = false, update = false;

  CLI::App* run = app.add_subcommand("run", "Run a scene (the built-in default without one)");
  run->add_option("scene", scenePath, "Scene TOML file");
  run->add_option("--replay", replayPath, "Keyboard replay (.keys), overrides the scene's");
  std::vector<std::string> settings;
  run->add_option("--set", settings,
                  "KEY=VALUE: a scene key over the scene's (simulation.step=0.01); repeat for more")
      ->expected(1)
      ->take_all();
  run->add_option("--duration", duration, "Simulated seconds, overrides the scene's");
  run->add_option("--fidelity", fidelity,
                  "Preset: grid, fast, balanced (= hybrid) or accurate; the scene's own knobs stay")
      ->check(CLI::IsMember({"grid", "fast", "balanced", "accurate", "hybrid"}));
  run->add_option("--frames", options.framesDir, "Write PNG frames into this folder");
  run->add_option("--fps", fps, "Frames per simulated second (default 30)");
  run->add_option("--size", size, "Frame size WxH (default 1280x720)");
  run->add_option("--metrics", options.metricsPath, "Write one CSV row per step here");
  run->add_option("--summary", options.summaryPath, "Write the summary JSON here");
  run->add_option("--terrain-out", options.terrainOutPath,
                  "Write the final grid here: ESRI ASCII, or PNG16 + FILE.png.json for a .png name");
  run->add_option("--particles-out", options.particlesOutDir,
                  "Write particle snapshots (legacy VTK, and XML .vtp indexed by particles.pvd) into this "
                  "folder at the frame rate and at the end");
  std::vector<std::string> checkpointArgs;
  run->add_option("--checkpoint-at", checkpointArgs,
                  "T FILE: write the whole state to FILE when the simulated time reaches T s")
      ->expected(2);
  run->add_option("--resume", options.resumePath,
                  "Go on from a checkpoint written by the same scene, replay and options");
  run->add_option(
      "--terrain-series", options.terrainSeriesDir,
      "Write the height field (XML .vti, indexed by terrain.pvd) into this folder at the frame rate");
  run->add_option(
      "--video", options.videoPath,
      "Write the frames as a video (.mp4: H.264, .gif) through ffmpeg; PNGs only with --frames too");
  std::string camera;
  run->add_option("--camera", camera, "Camera: follow (default), side, blade, top or fixed (the scene's)")
      ->check(CLI::IsMember({"follow", "side", "blade", "top", "fixed"}));
  run->add_flag("--readout", options.readout,
                "Write time, speed, slip, blade force and live particles in the frames' corner");
  bool noAa = false;
  run->add_flag("--no-aa", noAa, "Frames without 4x multisample anti-aliasing (about half the render cost)");
  run->add_flag("-q,--quiet", quiet, "No progress lines");
  run->add_flag("-v,--verbose", options.verbose,
                "Progress lines add blade force, live particles, mass drift and speed");
  options.threads = static_cast<int>(
      std::clamp(std::thread::hardware_concurrency(), 1u, static_cast<unsigned>(RunOptions::kMaxThreads)));
  run->add_option("--threads", options.threads,
                  "Threads to use (default: the hardware's); outputs do not depend on it");

  CLI::App* check = app.add_subcommand("check", "Validate a scene and replay without running");
  check->add_option("scene", scenePath, "Scene TOML file")->required();
  check->add_option("--replay", replayPath, "Keyboard replay (.keys)");
  check->add_option("--set", settings, "KEY=VALUE: a scene key over the scene's; repeat for more")
      ->expected(1)
      ->take_all();

  CLI::App* regress = app.add_subcommand("regress", "Run regression cases and compare final volumes");
  regress->add_option("cases", casesPath, "Cases TOML file")->required();
  regress->add_flag("--update", update, "Rewrite the expected volumes with this build's results");
  regress->add_option("--junit", junit, "Write JUnit XML here");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    return usageError(e);
  }

  try {
    if (*run) {
      if (duration >= 0.0 || run->count("--duration")) options.duration = duration;
      if (run->count("--fps")) options.fps = fps;
      if (!size.empty()) parseSize(size, options);
      if (!checkpointArgs.empty()) parseCheckpoint(checkpointArgs, options);
      options.progress = !quiet;
      options.antialias = !noAa;
      if (!camera.empty()) {
        static const std::pair<const char*, CameraMode> kModes[] = {{"follow", CameraMode::Follow},
                                                                    {"side", CameraMode::Side},
                                                                    {"blade", CameraMode::Blade},
                                                                    {"top", CameraMode::Top},
                                                                    {"fixed", CameraMode::Fixed}};
        for (const auto& [name, mode] : kModes)
          if (camera == name) options.camera = mode;
      }
      LoadedInput in = loadInput(scenePath, replayPath, settings);
      if (!fidelity.empty()) applyPreset(in.scene, *presetNamed(fidelity));
      const SceneConfig scene = applyOverrides(in.scene, options);
      const nlohmann::json s = runScene(scene, in.replay, in.replayName, options, std::cerr);
      if (s.value("ended", "") == "interrupted") {
        std::fprintf(stderr, "soilbox: interrupted after %ld steps; outputs closed whole\n",
                     s["steps"].get<long>());
        return 130;
      }
      std::printf(
          "soilbox: %ld steps, %.3f s simulated in %.3f s (real-time factor %.2f), final "
          "terrain volume %.6f m^3, mass drift %.2e\n",
          s["steps"].get<long>(), s["sim_time_s"].get<double>(), s["wall_time_s"].get<double>(),
          s["real_time_factor"].get<double>(), s["final_terrain_volume_m3"].get<double>(),
          s["mass_drift_rel"].get<double>());
      return 0;
    }
    if (*check) {
      LoadedInput in = loadInput(scenePath, replayPath, settings);
      checkMemory(in.scene, false);
      const soil::HeightGrid grid = buildGrid(in.scene);  // heightmaps and sizes are checked here
      std::printf("%s: ok (%d x %d cells, %s, replay %s with %zu events; memory %s)\n", scenePath.c_str(),
                  grid.nx(), grid.ny(), in.scene.dozer ? "one dozer" : "no vehicle",
                  in.replayName.empty() ? "none" : in.replayName.c_str(), in.replay.events().size(),
                  estimateMemory(in.scene, false).describe().c_str());
      return 0;
    }
    if (*regress) {
      RegressOptions o;
      o.update = update;
      o.junitPath = junit;
      return runRegress(casesPath, o, std::cout);
    }
  } catch (const InputError& e) {
    std::fprintf(stderr, "soilbox: error: %s\n", e.what());
    return 2;
  } catch (const DivergenceError& e) {
    std::fprintf(stderr, "soilbox: %s\n", e.what());
    return 3;
  } catch (const OutputError& e) {
    std::fprintf(stderr, "soilbox: error: cannot write an output: %s\n", e.what());
    return 5;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "soilbox: internal error: %s\n", e.what());
    return 1;
  }
  return 1;
}
