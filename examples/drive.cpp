// Drives the dozer from code, with no replay: full throttle from the start and, from 1 s on, the
// blade's depth hold at 0.1 m, then prints the soil's horizontal force on the blade twice a
// simulated second and the state's digest at the end. examples/drive.keys is the same drive as a
// replay file: `soilbox run --replay examples/drive.keys` reaches the same state hash.
//
//   drive [SCENE.toml] [DURATION_S]      (default: the built-in default scene, 4 s)
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "src/Soilbox.h"

int main(int argc, char** argv) {
  try {
    soilbox::SceneConfig scene =
        argc > 1 && std::string(argv[1]) != "-" ? soilbox::loadScene(argv[1]) : soilbox::defaultScene();
    const double duration = argc > 2 ? std::atof(argv[2]) : 4.0;
    soilbox::Simulation sim(scene, soilbox::Replay{});
    // As the command line counts them: duration / step, rounded.
    const long steps = std::lround(duration / scene.sim.step);
    const long printEvery = std::lround(0.5 / scene.sim.step);
    while (sim.steps() < steps) {
      soilbox::InputOverride in;
      in.throttle = 1.0;
      if (sim.time() >= 1.0) in.holdDepth = 0.1;
      sim.setInput(in);
      sim.step();
      if (sim.steps() % printEvery == 0) {
        const Eigen::Vector3d& f = sim.lastStep().bladeLoad.force;
        std::printf("t %.2f s  blade force %.1f N  (x %.1f, y %.1f, z %.1f)\n", sim.time(),
                    std::hypot(f.x(), f.y()), f.x(), f.y(), f.z());
      }
    }
    std::printf("state_hash %016" PRIx64 "\n", sim.stateHash());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "drive: %s\n", e.what());
    return 2;
  }
}
