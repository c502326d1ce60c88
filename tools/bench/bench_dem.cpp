// DEM benchmarks: PGS throughput on a settled pile of 10,000 spheres, the same pile in
// plain Bullet (btDiscreteDynamicsWorld, btSphereShape bodies on a static plane inside four static
// btBoxShape sides, same h and
// iteration count), and the cost per step against N. Results go to docs/dem.md with the machine.
//
// Every pile is the same scene for both engines: a hexagonal close packed block (5% jitter,
// fixed seed, soil/detail/dem/ParticleBlocks.h) about ten layers deep standing in a square bin (four
// vertical walls on a flat floor) that just holds it. Each is settled for kSettleSteps steps
// untimed, and each timed batch starts from the settled state (restored before the batch).
#include <benchmark/benchmark.h>
#include <btBulletDynamicsCommon.h>

#include <cmath>
#include <map>
#include <memory>
#include <vector>

#include "soil/detail/HeightGrid.h"
#include "soil/detail/dem/DemWorld.h"
#include "soil/detail/dem/ParticleBlocks.h"

namespace {

using Eigen::Vector3d;
constexpr double kR = 0.05;        // m, docs/design.md default particle radius (dx / 2)
constexpr double kH = 1.0 / 60.0;  // s, docs/design.md default step
constexpr int kIterations = 10;    // docs/reference.md's Bullet comparison
constexpr int kSettleSteps = 150;  // 2.5 s: the block has come to rest in its bin
// Sweeps while settling: at 10 sweeps and d = 2 a ten-layer pile at h = 1/60 never comes to
// rest (docs/dem.md, stability envelope); a converged solve brings it to rest, and the timed
// steps then run at kIterations from that state.
constexpr int kSettleIterations = 40;
constexpr double kJitter = 0.05;
constexpr double kMass = 1800.0 * 4.0 / 3.0 * M_PI * kR * kR * kR;  // kg, thesis sand

// Half the inner width of the bin for n spheres in about ten HCP layers (a layer holds
// 2 / (sqrt(3) s^2) spheres per m^2 at spacing s).
double binHalfWidth(int n) {
  const double s = 2.0 * kR * (1.0 + kJitter);
  return 0.5 * (std::sqrt(n / 10.0 * std::sqrt(3.0) / 2.0) * s + s);
}

// The first n sites of the block, bottom layer first; the floor is z = 0.
std::vector<Vector3d> pileBlock(int n) {
  const double half = binHalfWidth(n);
  auto x = soil::latticeBlock(soil::BlockRegion::box(Vector3d(-half, -half, 0.0), Vector3d(half, half, 3.0)),
                              kR, soil::Lattice::HexagonalClosePacked, kJitter, 1234);
  x.resize(n);
  return x;
}

std::unique_ptr<soil::HeightGrid> flatGrid(int n) {
  soil::GridSpec spec;
  spec.dx = 0.1;
  spec.nx = spec.ny = static_cast<int>(std::ceil((2.0 * binHalfWidth(n) + 1.0) / spec.dx));
  spec.x0 = spec.y0 = -0.5 * spec.nx * spec.dx;
  const std::size_t cells = static_cast<std::size_t>(spec.nx) * spec.ny;
  return std::make_unique<soil::HeightGrid>(spec, std::vector<double>(cells, 0.0),
                                            std::vector<double>(cells, -1.0), 1800.0);
}

struct Overlaps {
  double mean = 0.0, max = 0.0;  // over touching pairs and ground contacts, / diameter
};

Overlaps measureOverlaps(const std::vector<Vector3d>& x, double half) {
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
  for (const auto& p : x) {
    add(kR - p.z());
    add(kR - (half - std::abs(p.x())));
    add(kR - (half - std::abs(p.y())));
  }
  if (count) o.mean /= count;
  return o;
}

double maxSpeed(const std::vector<Vector3d>& v) {
  double m = 0.0;
  for (const Vector3d& x : v) m = std::max(m, x.norm());
  return m;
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
  const double half = binHalfWidth(n);
  const soil::Wall bin = soil::Wall::box(Vector3d(0.0, 0.0, 2.5), Vector3d(half, half, 2.5), true);
  soil::DemSettings s;
  s.iterations = kSettleIterations;
  soil::DemWorld settling(s);
  settling.addWall(bin);
  for (const Vector3d& x : pileBlock(n)) settling.addParticle(x, kR, kMass);
  for (int k = 0; k < kSettleSteps; ++k) settling.step(kH, p.grid.get());
  p.settled = settling.state();
  s.iterations = kIterations;
  p.world = std::make_unique<soil::DemWorld>(s);
  p.world->addWall(bin);
  p.world->restoreState(p.settled);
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
  const Overlaps o = measureOverlaps(pile.world->state().position, binHalfWidth(n));
  state.counters["settled_max_speed"] = maxSpeed(pile.settled.velocity);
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
BENCHMARK(BM_DemStep)
    ->Arg(1000)
    ->Arg(4000)
    ->Arg(16000)
    ->Arg(64000)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2.0);

// Plain Bullet, as a user would set it up.
struct BulletPile {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};
  btStaticPlaneShape plane{btVector3(0, 0, 1), 0};
  std::vector<std::unique_ptr<btBoxShape>> sides;
  std::vector<std::unique_ptr<btDefaultMotionState>> sideMotions;
  std::vector<std::unique_ptr<btRigidBody>> walls;
  btSphereShape sphere{kR};
  std::vector<std::unique_ptr<btDefaultMotionState>> motions;
  std::vector<std::unique_ptr<btRigidBody>> bodies;
  std::unique_ptr<btRigidBody> ground;
  std::vector<btTransform> settledPose;
  std::vector<btVector3> settledV, settledW;

  explicit BulletPile(int n) {
    world.setGravity(btVector3(0, 0, -9.81));
    world.getSolverInfo().m_numIterations = kSettleIterations;
    ground = std::make_unique<btRigidBody>(0.0, nullptr, &plane);
    ground->setFriction(0.91);
    world.addRigidBody(ground.get());
    // The bin's sides as static boxes 0.5 m thick (a static plane's infinite bounds would pair
    // every sphere with every side in Bullet's broadphase).
    const double half = binHalfWidth(n), thick = 0.25, tall = 2.5;
    const btVector3 sideCentres[4] = {btVector3(-half - thick, 0, tall), btVector3(half + thick, 0, tall),
                                      btVector3(0, -half - thick, tall), btVector3(0, half + thick, tall)};
    for (int k = 0; k < 4; ++k) {
      const btVector3 he =
          k < 2 ? btVector3(thick, half + 2 * thick, tall) : btVector3(half + 2 * thick, thick, tall);
      sides.push_back(std::make_unique<btBoxShape>(he));
      btTransform t;
      t.setIdentity();
      t.setOrigin(sideCentres[k]);
      sideMotions.push_back(std::make_unique<btDefaultMotionState>(t));
      walls.push_back(std::make_unique<btRigidBody>(0.0, sideMotions.back().get(), sides.back().get()));
      walls.back()->setFriction(0.91);
      world.addRigidBody(walls.back().get());
    }
    btVector3 inertia;
    sphere.calculateLocalInertia(kMass, inertia);
    for (const Vector3d& x : pileBlock(n)) {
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
    world.getSolverInfo().m_numIterations = kIterations;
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
  const Overlaps o = measureOverlaps(pile.positions(), binHalfWidth(10000));
  double settled = 0.0;
  for (const btVector3& v : pile.settledV) settled = std::max(settled, static_cast<double>(v.length()));
  state.counters["settled_max_speed"] = settled;
  state.counters["mean_overlap_pct"] = 100.0 * o.mean;
  state.counters["max_overlap_pct"] = 100.0 * o.max;
}
BENCHMARK(BM_BulletPile10k)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
