#include "soil/SoilWorld.h"

#include <stdexcept>

namespace soil {

SoilWorld::SoilWorld(HeightGrid grid, const SoilWorldSettings& settings)
    : settings_(settings), grid_(std::move(grid)), excavator_(settings.soil), avalanche_(settings.soil) {
  if (settings.hybrid && !settings.particles)
    throw std::invalid_argument("SoilWorld: hybrid fidelity needs particles");
  if (settings.particles) dem_ = std::make_unique<DemWorld>(settings.dem);
  if (settings.hybrid)
    hybrid_ = std::make_unique<HybridSoil>(settings.soil, settings.hybridSettings, grid_.dx());
}

SoilWorld::~SoilWorld() = default;

double SoilWorld::particleRadius() const {
  const double r = settings_.hybridSettings.particleRadius;
  return r > 0.0 ? r : 0.5 * grid_.dx();
}

int SoilWorld::addParticleBlock(const BlockRegion& region, Packing packing, double jitter,
                                std::uint64_t seed) {
  if (!dem_) throw std::logic_error("SoilWorld: particles added to a world built without them");
  const double r = particleRadius();
  const std::vector<Eigen::Vector3d> centres =
      packing == Packing::Random
          ? randomLoosePacking(region, r, seed)
          : latticeBlock(region, r,
                         packing == Packing::Hcp ? Lattice::HexagonalClosePacked : Lattice::SimpleCubic,
                         jitter, seed);
  for (const Eigen::Vector3d& c : centres) dem_->addParticleOfDensity(c, r);
  return static_cast<int>(centres.size());
}

void SoilWorld::addParticles(const std::vector<Eigen::Vector3d>& centres, const std::vector<double>& radii) {
  if (!dem_) throw std::logic_error("SoilWorld: particles added to a world built without them");
  if (radii.size() != centres.size())
    throw std::invalid_argument("SoilWorld::addParticles: one radius per centre");
  for (std::size_t k = 0; k < centres.size(); ++k) dem_->addParticleOfDensity(centres[k], radii[k]);
}

void SoilWorld::addWall(const Wall& wall) {
  if (!dem_) throw std::logic_error("SoilWorld: a wall added to a world built without particles");
  dem_->addWall(wall);
}

void SoilWorld::startLedger() {
  ledger_.particleMass = dem_ ? dem_->totalMass() : 0.0;
  ledger_.initialMass = grid_.totalMass() + ledger_.particleMass;
}

std::vector<ToolShape> SoilWorld::flatten(const ToolSet& tools) {
  std::vector<ToolShape> flat;
  flat.reserve((tools.blade ? 1 : 0) + tools.hull.size() + tools.scene.size());
  if (tools.blade) flat.push_back(*tools.blade);
  flat.insert(flat.end(), tools.hull.begin(), tools.hull.end());
  for (const NamedTool& t : tools.scene) flat.push_back(t.shape);
  return flat;
}

ToolLoads SoilWorld::byRole(const ToolSet& tools, const std::vector<ToolLoad>& flat) {
  ToolLoads loads;
  std::size_t k = 0;
  if (tools.blade) loads.blade = flat[k++];
  for (std::size_t i = 0; i < tools.hull.size(); ++i) loads.hull.push_back(flat[k++]);
  for (std::size_t i = 0; i < tools.scene.size(); ++i) loads.scene.push_back(flat[k++]);
  return loads;
}

void SoilWorld::excavate(const ToolSet& tools, double h) {
  const std::vector<ToolShape> flat = flatten(tools);
  std::vector<ToolLoad> gridLoads(flat.size());
  if (hybrid_) {
    report_.hybrid = hybrid_->spawn(flat, grid_, *dem_, ledger_, h);
    report_.excavation.cutMass = report_.hybrid.cutMass;
    for (std::size_t k = 0; k < flat.size(); ++k) gridLoads[k] = hybrid_->gridLoad(static_cast<int>(k));
  } else {
    bool first = true;  // the report describes the first tool that cuts (the blade, if any)
    for (std::size_t k = 0; k < flat.size(); ++k) {
      if (!flat[k].cuts) continue;
      const ExcavationStep step = excavator_.step(flat[k], grid_, ledger_, h);
      gridLoads[k] = step.load;
      if (first) report_.excavation = step;
      first = false;
    }
  }
  loads_ = byRole(tools, gridLoads);
}

void SoilWorld::stepParticles(const ToolSet& tools, double h) {
  if (!dem_) return;
  dem_->setTools(flatten(tools));
  report_.dem = dem_->step(h, &grid_);
  if (!hybrid_) removeParticlesOffTheSite();  // hybrid mode removes its strays as it settles
  // Each tool feels the particles on top of the grid's load (the berm or the bank term).
  std::size_t k = 0;
  auto add = [this, &k](ToolLoad& load) {
    const ToolLoad particles = dem_->toolLoad(static_cast<int>(k++));
    load.force = particles.force + load.force;
    load.torque = particles.torque + load.torque;
  };
  if (tools.blade) add(loads_.blade);
  for (ToolLoad& l : loads_.hull) add(l);
  for (ToolLoad& l : loads_.scene) add(l);
}

void SoilWorld::removeParticlesOffTheSite() {
  // A particle whose centre has left the grid's extent has left the site: its mass goes to the
  // ledger's leftDomain. Kept, it would meet the surface's edge from beyond it, where the surface
  // extends flat and a particle fallen below the edge counts as under the ground: thrown back up.
  const DemState& s = dem_->state();
  std::vector<int> gone;
  for (std::size_t i = 0; i < s.position.size(); ++i) {
    const Eigen::Vector3d& p = s.position[i];
    int ci = 0, cj = 0;
    if (p.allFinite() && !grid_.cellAt(p.x(), p.y(), ci, cj)) gone.push_back(static_cast<int>(i));
  }
  if (gone.empty()) return;
  const double mass = dem_->removeParticles(std::move(gone));
  ledger_.leftDomain += mass;
  ledger_.particleMass -= mass;
}

void SoilWorld::settle(const ToolSet& tools, double h) {
  if (!hybrid_) return;
  const HybridStats settled = hybrid_->settle(flatten(tools), grid_, *dem_, ledger_, h);
  // spawn() merges particles the grid has covered; settle() merges those at rest.
  report_.hybrid.merged += settled.merged;
  report_.hybrid.mergedMass += settled.mergedMass;
  report_.hybrid.removed += settled.removed;
  report_.hybrid.removedMass += settled.removedMass;
  report_.hybrid.alive = settled.alive;
}

void SoilWorld::relax() { report_.avalancheCells = avalanche_.relax(grid_, ledger_); }

void SoilWorld::checkLedger() {
  report_.gridMass = grid_.totalMass();  // O(1): the grid keeps its exact sum
  report_.massDrift = ledger_.drift(report_.gridMass);
}

double SoilWorld::terrainVolume() const {
  return grid_.totalVolume() + ledger_.particleMass / settings_.soil.material.looseDensity;
}

void SoilWorld::save(StateWriter& out) const {
  out.tag("SOIL");
  grid_.save(out);
  out.put(ledger_);
  excavator_.save(out);
  avalanche_.save(out);
  out.put(static_cast<std::uint8_t>(dem_ ? 1 : 0));
  out.put(static_cast<std::uint8_t>(hybrid_ ? 1 : 0));
  if (dem_) dem_->save(out);
  if (hybrid_) hybrid_->save(out);
}

void SoilWorld::restore(StateReader& in) {
  in.expectTag("SOIL");
  grid_.restore(in);
  in.get(ledger_);
  excavator_.restore(in, grid_);
  avalanche_.restore(in, grid_);
  std::uint8_t hasDem = 0, hasHybrid = 0;
  in.get(hasDem);
  in.get(hasHybrid);
  if ((hasDem != 0) != (dem_ != nullptr) || (hasHybrid != 0) != (hybrid_ != nullptr))
    throw std::runtime_error("the saved soil and the scene differ in particles or fidelity");
  if (dem_) dem_->restore(in);
  if (hybrid_) hybrid_->restore(in, grid_);
}

}  // namespace soil
