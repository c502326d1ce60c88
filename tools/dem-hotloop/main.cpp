// The DEM step's cost on bench_dem's pile, for same-run comparisons of two builds of soil/
// (docs/benchmarks.md, "DEM hot loop"). Uses only DemWorld's long-standing interface, so the same
// file compiles against an older soil/ tree as the baseline.
// Usage: dem-hotloop [N=10000] [K=20] [SETTLE=150] [consecutive]
//   N spheres of r = 0.05 m (HCP, 5% jitter, ten layers in a bin), settled SETTLE steps at 40
//   sweeps; then K timed steps at 10 sweeps, each from the settled state (as bench_dem), or with
//   a fourth argument K consecutive steps from it. Prints the CPU time per step, contact-
//   iterations per second, the heap allocations a timed step makes after the first (counted by
//   the operator new below) and the hash after 5 more steps from the settled state (equal
//   hashes: the two builds compute the same bits). Under valgrind --tool=callgrind
//   --collect-atstart=no --toggle-collect='timedStep*' it counts the timed steps' instructions.
#include <time.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <new>
#include "soil/detail/HeightGrid.h"
#include "soil/detail/dem/DemWorld.h"
#include "soil/detail/dem/ParticleBlocks.h"
using Eigen::Vector3d;
static long allocations = 0;
void* operator new(std::size_t bytes) {
  ++allocations;
  if (void* p = std::malloc(bytes ? bytes : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void* operator new(std::size_t bytes, std::align_val_t align) {
  ++allocations;
  const std::size_t a = static_cast<std::size_t>(align);
  if (void* p = std::aligned_alloc(a, (bytes + a - 1) / a * a)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
static double cpu() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}
[[gnu::noinline]] soil::DemStepStats timedStep(soil::DemWorld& w, const soil::HeightGrid& g) {
  return w.step(1.0 / 60.0, &g);
}
int main(int argc, char** argv) {
  const int n = argc > 1 ? std::atoi(argv[1]) : 10000;
  const int k = argc > 2 ? std::atoi(argv[2]) : 20;
  const int settleSteps = argc > 3 ? std::atoi(argv[3]) : 150;
  constexpr double kR = 0.05, kJ = 0.05, kH = 1.0 / 60.0;
  const double mass = 1800.0 * 4.0 / 3.0 * M_PI * kR * kR * kR;
  const double s = 2.0 * kR * (1.0 + kJ);
  const double half = 0.5 * (std::sqrt(n / 10.0 * std::sqrt(3.0) / 2.0) * s + s);
  auto x = soil::latticeBlock(soil::BlockRegion::box(Vector3d(-half, -half, 0.0), Vector3d(half, half, 3.0)),
                              kR, soil::Lattice::HexagonalClosePacked, kJ, 1234);
  x.resize(n);
  soil::GridSpec spec;
  spec.dx = 0.1;
  spec.nx = spec.ny = static_cast<int>(std::ceil((2.0 * half + 1.0) / spec.dx));
  spec.x0 = spec.y0 = -0.5 * spec.nx * spec.dx;
  const std::size_t cells = static_cast<std::size_t>(spec.nx) * spec.ny;
  soil::HeightGrid grid(spec, std::vector<double>(cells, 0.0), std::vector<double>(cells, -1.0), 1800.0);
  const soil::Wall bin = soil::Wall::box(Vector3d(0.0, 0.0, 2.5), Vector3d(half, half, 2.5), true);
  soil::DemSettings st;
  st.iterations = 40;
  soil::DemWorld settling(st);
  settling.addWall(bin);
  for (const auto& p : x) settling.addParticle(p, kR, mass);
  for (int i = 0; i < settleSteps; ++i) settling.step(kH, &grid);
  st.iterations = 10;
  soil::DemWorld w(st);
  w.addWall(bin);
  const soil::DemState settled = settling.state();
  double t = 0, ci = 0;
  long allocationsAfterFirst = 0;
  const bool cont = argc > 4;  // consecutive steps from the state reached, no restore
  w.restoreState(settled);
  for (int i = 0; i < k; ++i) {
    if (!cont) w.restoreState(settled);
    const long a0 = allocations;
    const double t0 = cpu();
    const auto r = timedStep(w, grid);
    t += cpu() - t0;
    if (i > 0) allocationsAfterFirst += allocations - a0;
    ci += double(r.contacts) * r.iterations;
  }
  // A few consecutive steps for the hash (moves, warm start).
  w.restoreState(settled);
  for (int i = 0; i < 5; ++i) w.step(kH, &grid);
  std::printf(
      "n=%d steps=%d cpu_ms_per_step=%.3f contact_iterations_per_s=%.4g allocations_per_step=%.4g "
      "hash=%016llx\n",
      n, k, 1e3 * t / k, ci / t, k > 1 ? double(allocationsAfterFirst) / (k - 1) : 0.0,
      (unsigned long long)w.hash());
}
