#pragma once
// The fixed-step loop of DESIGN.md ("The step"): controls, vehicle substeps, excavation, DEM,
// settle and merge, avalanche, ledger check. Each stage is timed into the profile. The simulation
// owns the world state and does no file I/O; the runner (src/Runner.h) writes the outputs.
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "soil/Avalanche.h"
#include "soil/Excavation.h"
#include "soil/HeightGrid.h"
#include "soil/HybridSoil.h"
#include "soil/MassLedger.h"
#include "soil/dem/DemWorld.h"
#include "src/Profile.h"
#include "src/Replay.h"
#include "src/Scene.h"
#include "vehicle/Controls.h"
#include "vehicle/Dozer.h"

namespace soilbox {

/// The simulation went non-finite or exploded: exit code 3, naming the step and the stage.
class DivergenceError : public std::runtime_error {
 public:
  DivergenceError(long step, double time, const std::string& stage, const std::string& what);
  long step() const { return step_; }

 private:
  long step_;
};

/// What happened in the last step, for the metrics row.
struct StepReport {
  soil::ExcavationStep excavation;  ///< grid-mode excavation (hybrid mode: cut mass only)
  soil::ToolLoad bladeLoad;         ///< soil load on the blade applied in the next step
  soil::DemStepStats dem;           ///< zeros when the scene has no particles
  soil::HybridStats hybrid;         ///< spawn and settle of this step (hybrid fidelity)
  int avalancheCells = 0;      ///< cells the avalanche changed
  double gridMass = 0.0;       ///< kg
  double massDrift = 0.0;      ///< -, relative to the initial mass
};

class Simulation {
 public:
  Simulation(const SceneConfig& scene, Replay replay);
  ~Simulation();

  /// Advances one fixed step h. Throws DivergenceError.
  void step();

  double time() const { return static_cast<double>(steps_) * scene_.sim.step; }
  long steps() const { return steps_; }
  const SceneConfig& scene() const { return scene_; }
  const soil::HeightGrid& grid() const { return grid_; }
  const soil::MassLedger& ledger() const { return ledger_; }
  const vehicle::Dozer* dozer() const { return dozer_.get(); }
  /// The DEM particles; null when the scene uses none (no DEM state is allocated then).
  const soil::DemWorld* dem() const { return dem_.get(); }
  /// Hybrid mode's spawn/merge totals; null in grid fidelity.
  const soil::HybridSoil* hybrid() const { return hybrid_.get(); }
  int peakParticles() const { return peakParticles_; }
  const vehicle::Controls& controls() const { return controls_; }
  const StepReport& lastStep() const { return report_; }
  const Profile& profile() const { return profile_; }
  Profile& profile() { return profile_; }

  /// Grid volume plus the particles' mass at the loose bulk density (m^3).
  double terrainVolume() const;
  double totalSoilMass() const { return ledger_.total(grid_.totalMass()); }
  double bladeWork() const { return bladeWork_; }  ///< J, work the blade did on the soil
  /// N, mean over the steps of the horizontal soil force on the blade.
  double meanHorizontalBladeForce() const {
    return steps_ > 0 ? bladeHorizontalForceSum_ / static_cast<double>(steps_) : 0.0;
  }
  /// Hash of the whole state: grid, vehicle, controls, step count.
  std::uint64_t stateHash() const;

 private:

  SceneConfig scene_;
  Replay replay_;
  soil::HeightGrid grid_;
  soil::MassLedger ledger_;
  std::unique_ptr<vehicle::Dozer> dozer_;
  std::unique_ptr<soil::DemWorld> dem_;
  std::unique_ptr<soil::HybridSoil> hybrid_;
  soil::GridExcavator excavator_;
  soil::Avalanche avalanche_;
  vehicle::Controls controls_;
  StepReport report_;
  Profile profile_;
  long steps_ = 0;
  int peakParticles_ = 0;
  double bladeWork_ = 0.0;
  double bladeHorizontalForceSum_ = 0.0;
};

}  // namespace soilbox
