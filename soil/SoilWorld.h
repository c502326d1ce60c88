#pragma once
// The soil module's front: one object that owns the height grid, the mass ledger, the grid-mode
// excavator, the avalanche and, when a scene uses them, the DEM particles and hybrid mode's spawn
// and merge, and offers the soil's stages of the step over a named tool set.
//
// Design note. A step of the soil is the list of DESIGN's step, each stage one call:
//   excavate(tools)      the tools cut the grid: a berm (grid fidelity) or particles (hybrid);
//   stepParticles(tools) the DEM step with the tools kinematic, and the particles' loads on them
//                        (particles that left the grid's extent leave the model, to the ledger);
//   settle(tools)        particles at rest merge back into the grid (hybrid);
//   relax()              the avalanche;
//   checkLedger()        grid + particles + left-the-domain against the initial mass;
// and loads() gives the soil's load on each tool by role (blade, hull, scene tools by name), which
// the vehicle applies during its next substeps. The vehicle presses the grid through grid() and
// ledger() during its own substeps (the terramechanics). A stage that has nothing to do (no tool in
// the soil, no particles, a settled grid) costs nothing; a scene without particles allocates no
// DEM state.
//
// The tools are worked in the order of soil::ToolSet (blade, hull, scene tools); only tools whose
// shape cuts take soil from the grid. Every step's state lives in the objects owned here and in
// the stage report; save() and restore() carry all of it, and hash() digests what save() writes.
//
// This is the module's one public header: what src/ and vehicle/ use of the soil comes through it
// (the settings, the grid, the particles' state, the tools, the track contact the vehicle drives
// on). Everything in soil/detail/ is the module's own.
//
// Frame and units: world frame, z up; SI units.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "soil/detail/Avalanche.h"
#include "soil/detail/Constants.h"
#include "soil/detail/Excavation.h"
#include "soil/detail/HeightGrid.h"
#include "soil/detail/HybridSoil.h"
#include "soil/detail/MassLedger.h"
#include "soil/detail/SoilSettings.h"
#include "soil/detail/StateArchive.h"
#include "soil/detail/Terramechanics.h"
#include "soil/detail/Tool.h"
#include "soil/detail/dem/DemSettings.h"
#include "soil/detail/dem/DemState.h"
#include "soil/detail/dem/DemWorld.h"
#include "soil/detail/dem/ParticleBlocks.h"
#include "soil/detail/dem/Restitution.h"

namespace soil {

/// How a scene uses the soil module; constant during a run.
struct SoilWorldSettings {
  SoilSettings soil;
  /// Whether the scene has DEM particles at all (blocks, walls or hybrid fidelity).
  bool particles = false;
  /// Hybrid fidelity: the cut becomes particles that settle back into the grid (needs particles).
  bool hybrid = false;
  DemSettings dem;
  HybridSettings hybridSettings;
};

/// What the soil's stages did in the last step, for the metrics row.
struct SoilStepReport {
  ExcavationStep excavation;  ///< grid-mode excavation of the blade (hybrid mode: cut mass only)
  DemStepStats dem;           ///< zeros when the scene has no particles
  HybridStats hybrid;         ///< spawn and settle of this step (hybrid fidelity)
  int avalancheCells = 0;     ///< cells the avalanche changed
  double gridMass = 0.0;      ///< kg
  double massDrift = 0.0;     ///< -, relative to the initial mass
};

class SoilWorld {
 public:
  /// Takes the initial grid. Throws std::invalid_argument when the settings are not usable.
  SoilWorld(HeightGrid grid, const SoilWorldSettings& settings);
  ~SoilWorld();
  SoilWorld(const SoilWorld&) = delete;
  SoilWorld& operator=(const SoilWorld&) = delete;

  // ---- set-up, before the first step --------------------------------------------------------
  /// m, the radius of every particle: HybridSettings::particleRadius, or dx / 2 when that is 0.
  double particleRadius() const;
  /// Fills `region` with particles of particleRadius() (mass from the DEM's density) by the given
  /// packing; returns how many it placed (0: the region holds none).
  enum class Packing { Hcp, Cubic, Random };
  int addParticleBlock(const BlockRegion& region, Packing packing, double jitter, std::uint64_t seed);
  /// Adds spheres at the given centres with the given radii (mass from the DEM's density).
  void addParticles(const std::vector<Eigen::Vector3d>& centres, const std::vector<double>& radii);
  void addWall(const Wall& wall);
  /// Books the grid and the particles as the initial mass; call once, after the set-up.
  void startLedger();

  // ---- the stages of a step (h in s) ----------------------------------------------------------
  void excavate(const ToolSet& tools, double h);
  void stepParticles(const ToolSet& tools, double h);
  void settle(const ToolSet& tools, double h);
  /// True when relax() would find nothing to do: a caller may skip it and its timing.
  bool settled() const { return avalanche_.idle(grid_); }
  void relax();
  void checkLedger();
  /// The soil's load on each tool of the last step, by role (world frame, torque about each box
  /// centre): the grid-mode load or the particles' plus the bank's in hybrid mode.
  const ToolLoads& loads() const { return loads_; }
  const SoilStepReport& lastStep() const { return report_; }
  /// Clears the last step's report (the caller starts a step).
  void beginStep() { report_ = SoilStepReport{}; }

  // ---- state ----------------------------------------------------------------------------------
  const SoilWorldSettings& settings() const { return settings_; }
  HeightGrid& grid() { return grid_; }
  const HeightGrid& grid() const { return grid_; }
  MassLedger& ledger() { return ledger_; }
  const MassLedger& ledger() const { return ledger_; }
  /// The particles; null when the scene has none.
  const DemWorld* dem() const { return dem_.get(); }
  /// Hybrid mode's spawn and merge; null in grid fidelity.
  const HybridSoil* hybrid() const { return hybrid_.get(); }
  bool hasParticles() const { return dem_ != nullptr; }
  bool isHybrid() const { return hybrid_ != nullptr; }
  int particleCount() const { return dem_ ? dem_->particleCount() : 0; }
  /// kg, grid + particles + what left the domain.
  double totalMass() const { return ledger_.total(grid_.totalMass()); }
  /// m^3, grid volume plus the particles' mass at the loose bulk density.
  double terrainVolume() const;

  /// Everything that determines the soil's future: grid, ledger, bank levels, the avalanche's
  /// active region, particles with their warm start, hybrid timers, the pending loads.
  void save(StateWriter& out) const;
  /// Reads what save() wrote for a world built from the same scene. Throws std::runtime_error.
  void restore(StateReader& in);

 private:
  // The tools in the order the DEM and hybrid mode index them: blade, hull, scene tools.
  static std::vector<ToolShape> flatten(const ToolSet& tools);
  // Sorts per-tool loads (same order as flatten) back into roles.
  static ToolLoads byRole(const ToolSet& tools, const std::vector<ToolLoad>& flat);
  // Particles fidelity: the particles whose centre left the grid's extent leave the model.
  void removeParticlesOffTheSite();

  SoilWorldSettings settings_;
  HeightGrid grid_;
  MassLedger ledger_;
  GridExcavator excavator_;
  Avalanche avalanche_;
  std::unique_ptr<DemWorld> dem_;
  std::unique_ptr<HybridSoil> hybrid_;
  ToolLoads loads_;
  SoilStepReport report_;
};

}  // namespace soil
