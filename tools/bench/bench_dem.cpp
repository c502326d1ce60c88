// DEM benchmarks (issue 3): PGS throughput on a settled pile of 10,000 spheres, the same pile in
// plain Bullet (btDiscreteDynamicsWorld, btSphereShape bodies on a static plane, same h and
// iteration count), and the cost per step against N. Results go to docs/dem.md with the machine.
//
// Every pile starts from the same jittered lattice (fixed seed), is settled for kSettleSteps
// steps untimed, and each timed batch starts from the settled state (restored before the batch).
#include <benchmark/benchmark.h>
#include <btBulletDynamicsCommon.h>

#include <cmath>
#include <map>
#include <memory>
#include <random>
#include <vector>

#include "soil/HeightGrid.h"
#include "soil/dem/DemWorld.h"

namespace {

using Eigen::Vector3d;
constexpr double kR = 0.05;                   // m, DESIGN.md default particle radius (dx / 2)
constexpr double kH = 1.0 / 60.0;             // s, DESIGN.md default step
constexpr int kIterations = 10;               // REFERENCE.md's Bullet comparison
constexpr int kSettleSteps = 90;
constexpr double kMass = 1800.0 * 4.0 / 3.0 * M_PI * kR * kR * kR;  // kg, thesis sand

// n spheres in ten layers on a square footprint, 1 mm gaps, +-0.5 mm jitter.
std::vector<Vector3d> pileLattice(int n) {
  const int layers = 10;
  const int side = static_cast<int>(std::ceil(std::sqrt(n / static_cast<double>(layers))));
  std::mt19937 rng(1234);
  std::uniform_real_distribution<double> u(-5e-4, 5e-4);
  std::vector<Vector3d> x;
  const double pitch = 2.0 * kR + 1e-3;
  for (int k = 0; static_cast<int>(x.size()) < n; ++k)
    for (int j = 0; j < side && static_cast<int>(x.size()) < n; ++j)
      for (int i = 0; i < side && static_cast<int>(x.size()) < n; ++i)
        x.emplace_back((i - 0.5 * side) * pitch + u(rng), (j - 0.5 * side) * pitch + u(rng),
                       kR + 5e-4 + k * pitch);
  return x;
}

std::unique_ptr<soil::HeightGrid> flatGrid(int n) {
  const int layers = 10;
  const double side = std::ceil(std::sqrt(n / static_cast<double>(layers))) * 2.0 * kR;
  soil::GridSpec spec;
  spec.dx = 0.1;
  spec.nx = spec.ny = static_cast<int>(std::ceil((side + 6.0) / spec.dx));
  spec.x0 = spec.y0 = -0.5 * spec.nx * spec.dx;
  const std::size_t cells = static_cast<std::size_t>(spec.nx) * spec.ny;
  return std::make_unique<soil::HeightGrid>(spec, std::vector<double>(cells, 0.0),
                                            std::vector<double>(cells, -1.0), 1800.0);
}

struct Overlaps {
  double mean = 0.0, max = 0.0;  // over touching pairs and ground contacts, / diameter
};

Overlaps measureOverlaps(const std::vector<Vector3d>& x) {
  soil::Broadphase bp;
  std::vector<std::pair<int, int>> pairs;
  bp.findPairs(x, std::vector<double>(x.size(), kR), 0.0, pairs);
  Overlaps o;
  int count = 0;
  auto add = [&](double overlap) {
    if (overlap <= 0.0) return;
    o.mean += overlap / (2.0 * kR);
    o.max = std::max(o.max, overlap / (2.0 * kR));
    ++count;
  };
  for (const auto& p : pairs) add(2.0 * kR - (x[p.first] - x[p.second]).norm());
  for (const auto& p : x) add(kR - p.z());
  if (count) o.mean /= count;
  return o;
}

struct DemPile {
  std::unique_ptr<soil::HeightGrid> grid;
  std::unique_ptr<soil::DemWorld> world;
  soil::DemState settled;
};

DemPile& demPile(int n) {
  static std::map<int, DemPile> cache;
  auto it = cache.find(n);
  if (it != cache.end()) return it->second;
  DemPile& p = cache[n];
  p.grid = flatGrid(n);
  soil::DemSettings s;
  s.iterations = kIterations;
  p.world = std::make_unique<soil::DemWorld>(s);
  for (const Vector3d& x : pileLattice(n)) p.world->addParticle(x, kR, kMass);
  for (int k = 0; k < kSettleSteps; ++k) p.world->step(kH, p.grid.get());
  p.settled = p.world->state();
  return p;
}

void runDem(benchmark::State& state, int n) {
  DemPile& pile = demPile(n);
  double contactIterations = 0.0;
  soil::DemStepStats last;
  for (auto _ : state) {
    state.PauseTiming();
    pile.world->restoreState(pile.settled);
    state.ResumeTiming();
    last = pile.world->step(kH, pile.grid.get());
    contactIterations += static_cast<double>(last.contacts) * last.iterations;
  }
  const Overlaps o = measureOverlaps(pile.world->state().position);
  state.counters["contacts"] = last.contacts;
  state.counters["contact_iterations_per_s"] =
      benchmark::Counter(contactIterations, benchmark::Counter::kIsRate);
  state.counters["mean_overlap_pct"] = 100.0 * o.mean;
  state.counters["max_overlap_pct"] = 100.0 * o.max;
  state.counters["residual"] = last.residual;
}

void BM_DemPile10k(benchmark::State& state) { runDem(state, 10000); }
BENCHMARK(BM_DemPile10k)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_DemStep(benchmark::State& state) { runDem(state, static_cast<int>(state.range(0))); }
BENCHMARK(BM_DemStep)->Arg(1000)->Arg(4000)->Arg(16000)->Arg(64000)->Unit(benchmark::kMillisecond);

// Plain Bullet, as a user would set it up.
struct BulletPile {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};
  btStaticPlaneShape plane{btVector3(0, 0, 1), 0};
  btSphereShape sphere{kR};
  std::vector<std::unique_ptr<btDefaultMotionState>> motions;
  std::vector<std::unique_ptr<btRigidBody>> bodies;
  std::unique_ptr<btRigidBody> ground;
  std::vector<btTransform> settledPose;
  std::vector<btVector3> settledV, settledW;

  explicit BulletPile(int n) {
    world.setGravity(btVector3(0, 0, -9.81));
    world.getSolverInfo().m_numIterations = kIterations;
    ground = std::make_unique<btRigidBody>(0.0, nullptr, &plane);
    ground->setFriction(0.91);
    world.addRigidBody(ground.get());
    btVector3 inertia;
    sphere.calculateLocalInertia(kMass, inertia);
    for (const Vector3d& x : pileLattice(n)) {
      btTransform t;
      t.setIdentity();
      t.setOrigin(btVector3(x.x(), x.y(), x.z()));
      motions.push_back(std::make_unique<btDefaultMotionState>(t));
      btRigidBody::btRigidBodyConstructionInfo info(kMass, motions.back().get(), &sphere, inertia);
      info.m_friction = 0.91;  // thesis sand, as for the DEM
      bodies.push_back(std::make_unique<btRigidBody>(info));
      bodies.back()->setActivationState(DISABLE_DEACTIVATION);  // no sleeping: equal work
      world.addRigidBody(bodies.back().get());
    }
    for (int k = 0; k < kSettleSteps; ++k) world.stepSimulation(kH, 0);
    for (const auto& b : bodies) {
      settledPose.push_back(b->getWorldTransform());
      settledV.push_back(b->getLinearVelocity());
      settledW.push_back(b->getAngularVelocity());
    }
  }
  void restore() {
    for (std::size_t i = 0; i < bodies.size(); ++i) {
      bodies[i]->setWorldTransform(settledPose[i]);
      bodies[i]->setLinearVelocity(settledV[i]);
      bodies[i]->setAngularVelocity(settledW[i]);
    }
  }
  std::vector<Vector3d> positions() const {
    std::vector<Vector3d> x;
    for (const auto& b : bodies) {
      const btVector3& p = b->getWorldTransform().getOrigin();
      x.emplace_back(p.x(), p.y(), p.z());
    }
    return x;
  }
};

void BM_BulletPile10k(benchmark::State& state) {
  static BulletPile pile(10000);
  for (auto _ : state) {
    state.PauseTiming();
    pile.restore();
    state.ResumeTiming();
    pile.world.stepSimulation(kH, 0);
  }
  const Overlaps o = measureOverlaps(pile.positions());
  state.counters["mean_overlap_pct"] = 100.0 * o.mean;
  state.counters["max_overlap_pct"] = 100.0 * o.max;
}
BENCHMARK(BM_BulletPile10k)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
