#include "src/Simulation.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

#include "soil/SoilWorld.h"
#include "src/InputError.h"
#include "src/TerrainBuilder.h"

namespace soilbox {

namespace {
std::string divergenceMessage(long step, double time, const std::string& stage, const std::string& what) {
  std::ostringstream s;
  s << "simulation diverged at step " << step << " (t = " << time << " s) in stage '" << stage
    << "': " << what;
  return s.str();
}
}  // namespace

DivergenceError::DivergenceError(long step, double time, const std::string& stage, const std::string& what)
    : std::runtime_error(divergenceMessage(step, time, stage, what)), step_(step) {}

namespace {
soil::SoilWorldSettings soilWorldSettings(const SceneConfig& scene) {
  soil::SoilWorldSettings s;
  s.soil = scene.soil;
  s.particles = scene.particles.any(scene.sim.fidelity);
  s.hybrid = scene.sim.fidelity == Fidelity::Hybrid;
  s.dem = scene.particles.dem;
  s.hybridSettings = scene.particles.hybrid;
  return s;
}

soil::SoilWorld::Packing packingOf(ParticleBlock::Packing p) {
  switch (p) {
    case ParticleBlock::Packing::Hcp:
      return soil::SoilWorld::Packing::Hcp;
    case ParticleBlock::Packing::Cubic:
      return soil::SoilWorld::Packing::Cubic;
    case ParticleBlock::Packing::Random:
      return soil::SoilWorld::Packing::Random;
  }
  return soil::SoilWorld::Packing::Hcp;
}
}  // namespace

Simulation::Simulation(const SceneConfig& scene, Replay replay)
    : scene_(scene), replay_(std::move(replay)), soil_(buildGrid(scene), soilWorldSettings(scene)) {
  if (soil_.hasParticles()) {
    for (const ParticleBlock& b : scene_.particles.blocks)
      if (soil_.addParticleBlock(b.region, packingOf(b.packing), b.jitter, b.seed) == 0)
        throw InputError(scene_.sourcePath, b.line,
                         "[[particles.block]]: the region holds no sphere of radius " +
                             std::to_string(soil_.particleRadius()) +
                             " m; expected a region larger than a particle");
    for (const ParticleFile& f : scene_.particles.files) soil_.addParticles(f.centres, f.radii);
    for (const soil::Wall& w : scene_.particles.walls) soil_.addWall(w);
  }
  soil_.startLedger();
  const soil::HeightGrid& g = soil_.grid();
  initialSurface_.resize(static_cast<std::size_t>(g.nx()) * g.ny());
  for (int j = 0; j < g.ny(); ++j)
    for (int i = 0; i < g.nx(); ++i)
      initialSurface_[static_cast<std::size_t>(j) * g.nx() + i] = g.height(i, j);
  peakParticles_ = soil_.particleCount();
  if (scene_.dozer) dozer_ = std::make_unique<vehicle::Dozer>(*scene_.dozer, scene_.soil, soil_.grid());
}

Simulation::~Simulation() = default;

Spoil Simulation::spoil() const {
  const soil::HeightGrid& g = soil_.grid();
  Spoil s;
  double sx = 0.0, sy = 0.0;
  for (int j = 0; j < g.ny(); ++j)
    for (int i = 0; i < g.nx(); ++i) {
      const double v =
          std::max(0.0, g.height(i, j) - initialSurface_[static_cast<std::size_t>(j) * g.nx() + i]) *
          g.cellArea();
      const Eigen::Vector2d c = g.cellCenter(i, j);
      s.volume += v;
      sx += v * c.x();
      sy += v * c.y();
    }
  if (s.volume > 0.0) {
    s.centroidX = sx / s.volume;
    s.centroidY = sy / s.volume;
  }
  return s;
}

void Simulation::step() {
  profile_.beginStep();
  const double h = scene_.sim.step;
  const double t = time();
  soil_.beginStep();
  if (dozer_) driveVehicle(h, t);
  // The blade cuts; the hull meets the particles that reach it (a berm spilling over the blade,
  // soil the tracks drive onto).
  soil::ToolSet tools = dozer_ ? dozer_->tools(soil_.hasParticles()) : soil::ToolSet{};
  addSceneTools(t + h, tools);
  if (!tools.empty()) {
    StageTimer timer(profile_, Stage::Excavation);
    soil_.excavate(tools, h);
  }
  if (soil_.hasParticles()) {
    StageTimer timer(profile_, Stage::Dem);
    soil_.stepParticles(tools, h);
    if (!std::isfinite(soil_.lastStep().dem.kineticEnergy))
      throw DivergenceError(steps_ + 1, t + h, "dem", "the particles' kinetic energy went non-finite");
  }
  if (soil_.isHybrid()) {
    StageTimer timer(profile_, Stage::Settle);
    soil_.settle(tools, h);
  }
  if (soil_.hasParticles()) peakParticles_ = std::max(peakParticles_, soil_.particleCount());
  if (dozer_) applySoilLoads(tools, h);
  if (!soil_.settled()) {  // a settled, untouched grid costs nothing, not even the clock
    StageTimer timer(profile_, Stage::Avalanche);
    soil_.relax();
  }
  {
    StageTimer timer(profile_, Stage::Ledger);
    soil_.checkLedger();
    if (!std::isfinite(soil_.lastStep().gridMass))
      throw DivergenceError(steps_ + 1, t + h, "grid", "the soil mass went non-finite (the ledger check)");
  }
  static_cast<soil::SoilStepReport&>(report_) = soil_.lastStep();
  report_.bladeLoad = dozer_ ? soil_.loads().blade : soil::ToolLoad{};
  report_.toolLoads = sceneToolLoads(t + h, tools);
  ++steps_;
}

// Like the dozer's, the tools take their pose at the end of the step (the dozer's is the pose its
// substeps reached) and the velocity of the path they are on.
void Simulation::addSceneTools(double t, soil::ToolSet& tools) const {
  for (soil::NamedTool& named : sceneToolShapes(scene_.tools, t)) tools.scene.push_back(std::move(named));
}

std::vector<soil::ToolLoad> Simulation::sceneToolLoads(double t, const soil::ToolSet& tools) const {
  std::vector<soil::ToolLoad> out(scene_.tools.size());
  const std::vector<soil::ToolLoad>& boxes = soil_.loads().scene;
  std::size_t b = 0;
  for (std::size_t k = 0; k < scene_.tools.size(); ++k) {
    const Eigen::Vector3d origin = sceneToolState(scene_.tools[k], t).frame.translation();
    for (std::size_t n = 0; n < scene_.tools[k].boxes.size() && b < boxes.size(); ++n, ++b) {
      const Eigen::Vector3d arm = tools.scene[b].shape.pose.translation() - origin;
      out[k].force += boxes[b].force;
      out[k].torque += boxes[b].torque + arm.cross(boxes[b].force);
    }
  }
  return out;
}

void Simulation::driveVehicle(double h, double t) {
  {
    StageTimer timer(profile_, Stage::Controls);
    vehicle::updateControls(controls_, operatorInput(t), *scene_.dozer, h);
  }
  {
    StageTimer timer(profile_, Stage::Vehicle);
    try {
      dozer_->advance(h, scene_.sim.maxVehicleSubstep, controls_, soil_.grid(), soil_.ledger());
    } catch (const std::range_error& e) {  // the substep cap
      throw DivergenceError(steps_ + 1, t + h, "vehicle", e.what());
    }
  }
  if (!dozer_->finite()) throw DivergenceError(steps_ + 1, t + h, "vehicle", "a dozer body went non-finite");
}

void Simulation::setInput(const InputOverride& input) {
  const auto check = [](const std::optional<double>& v, const char* name, double bound) {
    if (v && !(std::isfinite(*v) && std::abs(*v) <= bound))
      throw std::invalid_argument(std::string("Simulation::setInput: ") + name + " = " + std::to_string(*v) +
                                  "; expected a finite value in [-" + std::to_string(bound) + ", " +
                                  std::to_string(bound) + "]");
  };
  check(input.throttle, "throttle", 1.0);
  check(input.steer, "steer", 1.0);
  check(input.bladeRate, "bladeRate", 1.0);
  check(input.holdDepth, "holdDepth", 1.0);  // m, as a replay's HOLD
  input_ = input;
}

vehicle::OperatorInput Simulation::operatorInput(double t) const {
  vehicle::OperatorInput in = replay_.inputAt(t);
  if (!input_) return in;
  if (input_->throttle) in.throttle = input_->throttle;
  if (input_->steer) in.steer = input_->steer;
  if (input_->bladeRate || input_->holdDepth) {
    in.bladeRate = input_->bladeRate;
    in.holdDepth = input_->holdDepth;
  }
  return in;
}

void Simulation::applySoilLoads(const soil::ToolSet& tools, double h) {
  const soil::ToolLoads& loads = soil_.loads();
  dozer_->setSoilLoads(loads);
  // The soil's force on the blade opposes its motion; the blade's work on the soil is -F.v dt.
  const soil::ToolShape& blade = *tools.blade;
  bladeWork_ -=
      (loads.blade.force.dot(blade.linearVelocity) + loads.blade.torque.dot(blade.angularVelocity)) * h;
  bladeHorizontalForceSum_ += std::hypot(loads.blade.force.x(), loads.blade.force.y());
}

void Simulation::writeState(soil::StateWriter& out) const {
  out.tag("SIMU");
  out.put(steps_);
  out.put(peakParticles_);
  out.put(bladeWork_);
  out.put(bladeHorizontalForceSum_);
  // Field by field: the struct's padding is no state and must not reach the hash.
  out.put(controls_.throttle);
  out.put(controls_.steer);
  out.put(controls_.bladeLift);
  out.put(static_cast<std::uint8_t>(controls_.brake));
  out.put(static_cast<std::uint8_t>(controls_.hold));
  out.put(controls_.holdDepth);
  soil_.save(out);
  out.put(static_cast<std::uint8_t>(dozer_ ? 1 : 0));
  if (dozer_) dozer_->save(out);
}

std::vector<unsigned char> Simulation::save() const {
  soil::StateWriter out;
  writeState(out);
  return out.bytes();
}

std::uint64_t Simulation::stateHash() const {
  soil::StateWriter out;
  writeState(out);
  return out.digest();
}

void Simulation::restore(const std::vector<unsigned char>& bytes) {
  soil::StateReader in(bytes);
  in.expectTag("SIMU");
  in.get(steps_);
  in.get(peakParticles_);
  in.get(bladeWork_);
  in.get(bladeHorizontalForceSum_);
  in.get(controls_.throttle);
  in.get(controls_.steer);
  in.get(controls_.bladeLift);
  std::uint8_t brake = 0, hold = 0;
  in.get(brake);
  controls_.brake = brake != 0;
  in.get(hold);
  controls_.hold = hold != 0;
  in.get(controls_.holdDepth);
  soil_.restore(in);
  std::uint8_t hasDozer = 0;
  in.get(hasDozer);
  if ((hasDozer != 0) != (dozer_ != nullptr))
    throw std::runtime_error(dozer_ ? "the saved state has no dozer, the scene has one"
                                    : "the saved state has a dozer, the scene has none");
  if (dozer_) dozer_->restore(in);
  if (!in.atEnd()) throw std::runtime_error("the saved state has data past its end");
  report_ = StepReport{};
}

}  // namespace soilbox
