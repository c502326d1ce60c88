// scaling-probe: runs scenes side by side in one process and measures what each
// costs, for tools/bench-site and tools/scaling (docs/scaling.md).
//
//   scaling-probe [--duration S] [--block STEPS] SCENE.toml...
//
// Each scene is built in turn (the resident memory it adds is its setup
// memory), then the simulations advance round robin, a block of steps each,
// until each has run its duration, so that a change in the machine's load falls
// on all of them alike. Per block: wall time (steady clock) and the process's
// CPU time; the resident memory a block adds counts to the scene that ran it.
// Rendering and outputs are off: this is the cost of the simulation itself.
// Prints one CSV row per scene on stdout; exits 2 on bad input, 3 when a
// simulation diverges.
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "soil/detail/dem/ContactSolver.h"
#include "soil/detail/dem/Narrowphase.h"
#include "src/Soilbox.h"

using namespace soilbox;

namespace {

// Resident set size of this process (bytes), from /proc/self/status.
long residentBytes() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::atol(line.c_str() + 6) * 1024L;
  return 0;
}

double cpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

double wallSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Probe {
  std::string path;
  std::unique_ptr<Simulation> sim;
  long totalSteps = 0;
  double setupSeconds = 0.0;               // s, building the scene
  double firstWall = 0.0, firstCpu = 0.0;  // s, the first step
  double wall = 0.0, cpu = 0.0;            // s, the other steps
  long setupBytes = 0, runBytes = 0;
  int peakContacts = 0;
};

int usage(const char* why) {
  std::fprintf(stderr,
               "scaling-probe: %s\nusage: scaling-probe [--duration S] "
               "[--block STEPS] SCENE.toml...\n",
               why);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  double duration = -1.0;  // the scene's own
  long block = 60;
  std::vector<Probe> probes;
  try {
    for (int a = 1; a < argc; ++a) {
      const std::string arg = argv[a];
      if ((arg == "--duration" || arg == "--block") && a + 1 < argc) {
        char* end = nullptr;
        const double v = std::strtod(argv[++a], &end);
        if (*end != '\0' || !(v > 0.0)) return usage(("expected a positive number after " + arg).c_str());
        if (arg == "--duration")
          duration = v;
        else
          block = static_cast<long>(v);
        if (block < 1) return usage("--block needs at least one step");
      } else if (!arg.empty() && arg[0] == '-') {
        return usage(("unknown option " + arg).c_str());
      } else {
        probes.push_back({arg, nullptr});
      }
    }
    if (probes.empty()) return usage("expected at least one scene");
    for (Probe& p : probes) {
      const SceneConfig scene = loadScene(p.path);
      const Replay replay = scene.replayPath.empty() ? Replay{} : Replay::load(scene.replayPath);
      const long before = residentBytes();
      const double start = wallSeconds();
      p.sim = std::make_unique<Simulation>(scene, replay);
      p.setupSeconds = wallSeconds() - start;
      p.setupBytes = residentBytes() - before;
      p.totalSteps = std::lround((duration > 0.0 ? duration : scene.sim.duration) / scene.sim.step);
    }
  } catch (const InputError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }

  try {
    for (bool running = true; running;) {
      running = false;
      for (Probe& p : probes) {
        if (p.sim->steps() >= p.totalSteps) continue;
        running = true;
        const long rss0 = residentBytes();
        const double w0 = wallSeconds(), c0 = cpuSeconds();
        // The first step is timed alone: the lazy allocations of the stages land in it.
        const long n = p.sim->steps() == 0 ? 1 : std::min(block, p.totalSteps - p.sim->steps());
        for (long k = 0; k < n; ++k) {
          p.sim->step();
          p.peakContacts = std::max(p.peakContacts, p.sim->lastStep().dem.contacts);
        }
        (p.sim->steps() == 1 ? p.firstWall : p.wall) += wallSeconds() - w0;
        (p.sim->steps() == 1 ? p.firstCpu : p.cpu) += cpuSeconds() - c0;
        p.runBytes += std::max(0L, residentBytes() - rss0);
      }
    }
  } catch (const DivergenceError& e) {
    std::fprintf(stderr, "scaling-probe: %s\n", e.what());
    return 3;
  }

  std::printf(
      "# sizeof: Contact %zu, ContactRows %zu + RowImpulse %zu, SolverBody %zu, CachedImpulse %zu bytes\n",
      sizeof(soil::Contact), sizeof(soil::ContactRows), sizeof(soil::RowImpulse), sizeof(soil::SolverBody),
      sizeof(soil::DemState::CachedImpulse));
  // Per-step figures are over the steps after the first, which is reported on its own.
  std::printf(
      "scene,cells,peak_particles,peak_contacts,steps,sim_s,wall_us_per_step,cpu_us_per_step,"
      "wall_s_per_sim_s,cpu_s_per_sim_s,first_step_wall_s,first_step_cpu_s,setup_s,"
      "setup_bytes,run_bytes");
  for (const char* stage : kStageNames) std::printf(",%s_us_per_step", stage);
  std::printf(",dozer_hash,state_hash\n");
  for (const Probe& p : probes) {
    const Simulation& s = *p.sim;
    const double steps = static_cast<double>(std::max(1L, s.steps() - 1));
    const double simTime = steps * s.scene().sim.step;
    std::printf("%s,%lld,%d,%d,%ld,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%ld,%ld", p.path.c_str(),
                static_cast<long long>(s.grid().nx()) * s.grid().ny(), s.peakParticles(), p.peakContacts,
                s.steps(), s.time(), 1e6 * p.wall / steps, 1e6 * p.cpu / steps, p.wall / simTime,
                p.cpu / simTime, p.firstWall, p.firstCpu, p.setupSeconds, p.setupBytes, p.runBytes);
    // The stage profile covers every step, the first included.
    for (double t : s.profile().total) std::printf(",%.6g", 1e6 * t / static_cast<double>(s.steps()));
    const unsigned long long dozer = s.dozer() ? s.dozer()->stateHash() : 0ull;
    std::printf(",%016llx,%016llx\n", dozer, static_cast<unsigned long long>(s.stateHash()));
  }
  return 0;
}
