#pragma once
// The fixed-step loop of docs/design.md ("The step"): controls, vehicle substeps, excavation, DEM,
// settle and merge, avalanche, ledger check. Each stage is timed into the profile. The simulation
// owns the world state and does no file I/O; the runner (src/Runner.h) writes the outputs.
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "soil/SoilWorld.h"
#include "src/Profile.h"
#include "src/Replay.h"
#include "src/Scene.h"
#include "vehicle/Dozer.h"

namespace soilbox {

/// The simulation went non-finite or exploded: exit code 3, naming the step and the stage. step
/// counts from 1 and time is the step's end, whether a step's own check or the watchdog after it
/// found the breach.
class DivergenceError : public std::runtime_error {
 public:
  DivergenceError(long step, double time, const std::string& stage, const std::string& what);
  long step() const { return step_; }

 private:
  long step_;
};

/// What happened in the last step, for the metrics row: the soil's stages and the load the blade
/// takes into the next step.
struct StepReport : soil::SoilStepReport {
  soil::ToolLoad bladeLoad;  ///< soil load on the blade applied in the next step
  /// [scene tools] the soil's load on each scene tool (world frame, torque about its frame's
  /// origin), summed over its boxes
  std::vector<soil::ToolLoad> toolLoads;
};

/// Operator inputs a program sets (Simulation::setInput), over the replay's. An axis set here
/// replaces the replay's on that axis (its keys and its inputs); an axis left unset follows the
/// replay. The blade's axis is bladeRate and holdDepth together: setting either takes both, and a
/// hold set here wins over a rate set here, as in a replay.
struct InputOverride {
  std::optional<double> throttle;   ///< -, [-1, 1], + forward
  std::optional<double> steer;      ///< -, [-1, 1], + left
  std::optional<double> bladeRate;  ///< -, [-1, 1], + raises
  std::optional<double> holdDepth;  ///< m, the depth hold's cut below the ground ahead
};

/// The soil above the initial surface (the grid's cells only): where a push left its load.
struct Spoil {
  double volume = 0.0;     ///< m^3, sum over the cells of max(0, height - initial height) dx^2
  double centroidX = 0.0;  ///< m, its centroid (0 when there is none)
  double centroidY = 0.0;  ///< m
};

class Simulation {
 public:
  Simulation(const SceneConfig& scene, Replay replay);
  ~Simulation();

  /// Advances one fixed step h. Throws DivergenceError.
  void step();

  /// Inputs from code, over the replay's, from the next step on (a controller closes its loop by
  /// calling this before each step). Throws std::invalid_argument for a value out of its range
  /// (each in [-1, 1], holdDepth in m). Not part of the saved state.
  void setInput(const InputOverride& input);
  /// Hands every axis back to the replay.
  void clearInput() { input_.reset(); }
  const std::optional<InputOverride>& input() const { return input_; }
  /// What the operator asks for at the step that starts at time t: the replay, under the input set
  /// from code.
  vehicle::OperatorInput operatorInput(double t) const;

  double time() const { return static_cast<double>(steps_) * scene_.sim.step; }
  long steps() const { return steps_; }
  const SceneConfig& scene() const { return scene_; }
  const soil::SoilWorld& soil() const { return soil_; }
  const soil::HeightGrid& grid() const { return soil_.grid(); }
  const soil::MassLedger& ledger() const { return soil_.ledger(); }
  const vehicle::Dozer* dozer() const { return dozer_.get(); }
  /// The DEM particles; null when the scene uses none (no DEM state is allocated then).
  const soil::DemWorld* dem() const { return soil_.dem(); }
  /// Hybrid mode's spawn/merge totals; null in grid fidelity.
  const soil::HybridSoil* hybrid() const { return soil_.hybrid(); }
  int peakParticles() const { return peakParticles_; }
  const vehicle::Controls& controls() const { return controls_; }
  const StepReport& lastStep() const { return report_; }
  const Profile& profile() const { return profile_; }
  Profile& profile() { return profile_; }

  /// Grid volume plus the particles' mass at the loose bulk density (m^3).
  double terrainVolume() const { return soil_.terrainVolume(); }
  double totalSoilMass() const { return soil_.totalMass(); }
  Spoil spoil() const;
  double bladeWork() const { return bladeWork_; }  ///< J, work the blade did on the soil
  /// N, mean over the steps of the horizontal soil force on the blade.
  double meanHorizontalBladeForce() const {
    return steps_ > 0 ? bladeHorizontalForceSum_ / static_cast<double>(steps_) : 0.0;
  }
  /// 64-bit FNV-1a digest of what save() writes: everything that determines the future.
  std::uint64_t stateHash() const;

  /// The whole state: the step count, the controls, the soil (grid, ledger, bank levels, avalanche,
  /// particles, hybrid timers), the dozer (bodies, belts, hydraulics, track memory, pending loads)
  /// and the run's totals (blade work, peak particles). A simulation built from the same scene and
  /// replay that restore()s these bytes continues bit for bit as the one that saved them.
  std::vector<unsigned char> save() const;
  /// Throws std::runtime_error when the bytes are not a state of this scene.
  void restore(const std::vector<unsigned char>& bytes);

 private:
  void writeState(soil::StateWriter& out) const;
  // The dozer's stages: controls and vehicle substeps. Throws DivergenceError.
  void driveVehicle(double h, double t);
  // Hands the soil's loads to the dozer and books the blade's work.
  void applySoilLoads(const soil::ToolSet& tools, double h);
  // The scene's tools at time t, one soil tool per box, in scene order.
  void addSceneTools(double t, soil::ToolSet& tools) const;
  // Sums the boxes' loads of each scene tool about its frame's origin at time t.
  std::vector<soil::ToolLoad> sceneToolLoads(double t, const soil::ToolSet& tools) const;

  SceneConfig scene_;
  Replay replay_;
  std::optional<InputOverride> input_;
  soil::SoilWorld soil_;
  std::unique_ptr<vehicle::Dozer> dozer_;
  vehicle::Controls controls_;
  StepReport report_;
  Profile profile_;
  long steps_ = 0;
  std::vector<double> initialSurface_;  // m, every cell's height after the set-up (for spoil())
  int peakParticles_ = 0;
  double bladeWork_ = 0.0;
  double bladeHorizontalForceSum_ = 0.0;
};

}  // namespace soilbox
