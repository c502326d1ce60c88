#include "src/Simulation.h"

#include <cmath>
#include <algorithm>
#include <sstream>

#include "src/InputError.h"
#include "src/TerrainBuilder.h"

namespace soilbox {

namespace {
std::string divergenceMessage(long step, double time, const std::string& stage,
                              const std::string& what) {
  std::ostringstream s;
  s << "simulation diverged at step " << step << " (t = " << time << " s) in stage '" << stage
    << "': " << what;
  return s.str();
}
}  // namespace

DivergenceError::DivergenceError(long step, double time, const std::string& stage,
                                 const std::string& what)
    : std::runtime_error(divergenceMessage(step, time, stage, what)), step_(step) {}

Simulation::Simulation(const SceneConfig& scene, Replay replay)
    : scene_(scene),
      replay_(std::move(replay)),
      grid_(buildGrid(scene)),
      excavator_(scene.soil),
      avalanche_(scene.soil) {
  const ParticleSettings& p = scene_.particles;
  if (p.any(scene_.sim.fidelity)) {
    dem_ = std::make_unique<soil::DemWorld>(p.dem);
    const double radius = p.hybrid.particleRadius > 0.0 ? p.hybrid.particleRadius : 0.5 * grid_.dx();
    for (const ParticleBlock& b : p.blocks) {
      const std::vector<Eigen::Vector3d> centres =
          b.packing == ParticleBlock::Packing::Random
              ? soil::randomLoosePacking(b.region, radius, b.seed)
              : soil::latticeBlock(b.region, radius,
                                   b.packing == ParticleBlock::Packing::Hcp ? soil::Lattice::HexagonalClosePacked
                                                                            : soil::Lattice::SimpleCubic,
                                   b.jitter, b.seed);
      if (centres.empty())
        throw InputError(scene_.sourcePath, b.line,
                         "[[particles.block]]: the region holds no sphere of radius " +
                             std::to_string(radius) + " m; expected a region larger than a particle");
      for (const Eigen::Vector3d& c : centres) dem_->addParticleOfDensity(c, radius);
    }
    for (const soil::Wall& w : p.walls) dem_->addWall(w);
    ledger_.particleMass = dem_->totalMass();
    peakParticles_ = dem_->particleCount();
    if (scene_.sim.fidelity == Fidelity::Hybrid)
      hybrid_ = std::make_unique<soil::HybridSoil>(scene_.soil, p.hybrid, grid_.dx());
  }
  ledger_.initialMass = grid_.totalMass() + ledger_.particleMass;
  if (scene_.dozer) dozer_ = std::make_unique<vehicle::Dozer>(*scene_.dozer, scene_.soil, grid_);
}

Simulation::~Simulation() = default;

void Simulation::step() {
  profile_.beginStep();
  const double h = scene_.sim.step;
  const double t = time();
  report_ = StepReport{};
  std::vector<soil::ToolShape> tools;  // the blade, when there is a dozer
  if (dozer_) {
    {
      StageTimer timer(profile_, Stage::Controls);
      vehicle::updateControls(controls_, replay_.stateAt(t), *scene_.dozer, h);
    }
    {
      StageTimer timer(profile_, Stage::Vehicle);
      try {
        dozer_->advance(h, scene_.sim.maxVehicleSubstep, controls_, grid_, ledger_);
      } catch (const std::range_error& e) {  // the substep cap
        throw DivergenceError(steps_, t, "vehicle", e.what());
      }
    }
    if (!dozer_->finite()) throw DivergenceError(steps_, t, "vehicle", "a dozer body went non-finite");
    tools.push_back(dozer_->bladeTool());
    // The hull meets the particles that reach it (a berm spilling over the blade, soil the tracks
    // drive onto); only the blade cuts.
    if (dem_)
      for (const soil::ToolShape& t : dozer_->hullTools()) tools.push_back(t);
    StageTimer timer(profile_, Stage::Excavation);
    if (hybrid_) {
      report_.hybrid = hybrid_->spawn(tools, grid_, *dem_, ledger_, h);
      report_.excavation.cutMass = report_.hybrid.cutMass;
    } else {
      report_.excavation = excavator_.step(tools[0], grid_, ledger_, h);
      report_.bladeLoad = report_.excavation.load;
    }
  }
  if (dem_) {
    StageTimer timer(profile_, Stage::Dem);
    dem_->setTools(tools);
    report_.dem = dem_->step(h, &grid_);
    if (hybrid_ && !tools.empty()) {
      const soil::ToolLoad particles = dem_->toolLoad(0), grid = hybrid_->gridLoad(0);
      report_.bladeLoad.force = particles.force + grid.force;
      report_.bladeLoad.torque = particles.torque + grid.torque;
    }
    if (dozer_) {
      std::vector<soil::ToolLoad> hull;
      for (int k = 1; k < static_cast<int>(tools.size()); ++k) hull.push_back(dem_->toolLoad(k));
      dozer_->setHullLoads(hull);
    }
    if (!std::isfinite(report_.dem.kineticEnergy))
      throw DivergenceError(steps_, t, "dem", "the particles' kinetic energy went non-finite");
  }
  if (hybrid_) {
    StageTimer timer(profile_, Stage::Settle);
    const soil::HybridStats settled = hybrid_->settle(tools, grid_, *dem_, ledger_, h);
    // spawn() merges particles the grid has covered; settle() merges those at rest.
    report_.hybrid.merged += settled.merged;
    report_.hybrid.mergedMass += settled.mergedMass;
    report_.hybrid.removed += settled.removed;
    report_.hybrid.removedMass += settled.removedMass;
    report_.hybrid.alive = settled.alive;
  }
  if (dem_) peakParticles_ = std::max(peakParticles_, dem_->particleCount());
  if (dozer_) {
    const soil::ToolLoad& load = report_.bladeLoad;
    dozer_->setBladeLoad(load);
    // The soil's force on the blade opposes its motion; the blade's work on the soil is -F.v dt.
    bladeWork_ -= (load.force.dot(tools[0].linearVelocity) + load.torque.dot(tools[0].angularVelocity)) * h;
    bladeHorizontalForceSum_ += std::hypot(load.force.x(), load.force.y());
  }
  if (!avalanche_.idle(grid_)) {  // a settled, untouched grid costs nothing, not even the clock
    StageTimer timer(profile_, Stage::Avalanche);
    report_.avalancheCells = avalanche_.relax(grid_, ledger_);
  }
  {
    StageTimer timer(profile_, Stage::Ledger);
    report_.gridMass = grid_.totalMass();  // O(1): the grid keeps its exact sum
    report_.massDrift = ledger_.drift(report_.gridMass);
    if (!std::isfinite(report_.gridMass))
      throw DivergenceError(steps_, t, "ledger", "the soil mass went non-finite");
  }
  ++steps_;
}

double Simulation::terrainVolume() const {
  return grid_.totalVolume() + ledger_.particleMass / scene_.soil.material.looseDensity;
}

std::uint64_t Simulation::stateHash() const {
  std::uint64_t h = grid_.hash();
  const auto mix = [&h](std::uint64_t v) { h = (h ^ v) * 1099511628211ull; };
  if (dozer_) mix(dozer_->stateHash());
  if (dem_) mix(dem_->hash());
  if (hybrid_) mix(hybrid_->hash());
  mix(static_cast<std::uint64_t>(steps_));
  return h;
}

}  // namespace soilbox
