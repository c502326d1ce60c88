#include "src/Simulation.h"

#include <cmath>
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
  if (scene_.sim.fidelity == Fidelity::Hybrid)
    throw InputError(scene_.sourcePath, 0,
                     "fidelity \"hybrid\" needs the DEM particles, which this build does not have "
                     "yet; use \"grid\"");
  ledger_.initialMass = grid_.totalMass();
  if (scene_.dozer) dozer_ = std::make_unique<vehicle::Dozer>(*scene_.dozer, scene_.soil, grid_);
}

Simulation::~Simulation() = default;

void Simulation::step() {
  profile_.beginStep();
  const double h = scene_.sim.step;
  const double t = time();
  report_ = StepReport{};
  if (dozer_) {
    {
      StageTimer timer(profile_, Stage::Controls);
      vehicle::updateControls(controls_, replay_.stateAt(t), *scene_.dozer, h);
    }
    {
      StageTimer timer(profile_, Stage::Vehicle);
      dozer_->advance(h, scene_.sim.maxVehicleSubstep, controls_, grid_, ledger_);
    }
    if (!dozer_->finite()) throw DivergenceError(steps_, t, "vehicle", "a dozer body went non-finite");
    StageTimer timer(profile_, Stage::Excavation);
    const soil::ToolShape blade = dozer_->bladeTool();
    report_.excavation = excavator_.step(blade, grid_, ledger_, h);
    const soil::ToolLoad& load = report_.excavation.load;
    dozer_->setBladeLoad(load);
    // The soil's force on the blade opposes its motion; the blade's work on the soil is -F.v dt.
    bladeWork_ -= load.force.dot(blade.linearVelocity) * h;
    bladeHorizontalForceSum_ += std::hypot(load.force.x(), load.force.y());
  }
  {
    StageTimer timer(profile_, Stage::Avalanche);
    report_.avalancheCells = avalanche_.relax(grid_, ledger_);
  }
  {
    StageTimer timer(profile_, Stage::Ledger);
    report_.gridMass = grid_.totalMass();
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
  mix(static_cast<std::uint64_t>(steps_));
  return h;
}

}  // namespace soilbox
